#!/usr/bin/env python3
"""Summarises examples/fixed_point_fleet's output: per sensor, the healthy records (no
contact) that read rub, marginal or unlike_model, and the rubs (at least 2% contact) that read
rub or marginal."""
import sys

rows = [line.rstrip("\n").split("\t") for line in open(sys.argv[1]) if line.strip()]
for sensor in sorted({r[4] for r in rows}, reverse=True):
    healthy = [r for r in rows if r[4] == sensor and float(r[3]) == 0.0]
    rubs = [r for r in rows if r[4] == sensor and float(r[3]) >= 0.02]

    def share(records, reading):
        hits = sum(r[6] == reading for r in records)
        return f"{hits} of {len(records)} ({100 * hits / max(1, len(records)):.1f}%)"

    print(f"{sensor}: false alarms {share(healthy, 'rub')}, healthy read marginal "
          f"{share(healthy, 'marginal')}, unlike_model {share(healthy, 'unlike')}; "
          f"rubs detected {share(rubs, 'rub')}, read marginal {share(rubs, 'marginal')}")
