#!/usr/bin/env bash
# Load figure: requests per second and latency of POST /v1/diagnoses with a 10 000-sample JSON
# body, and of GET /healthz, against a release build of the service on this machine.
#
#   cargo install oha --locked     # once: the load generator, from crates.io
#   bash scripts/load.sh           # builds, starts the service on a scratch database, measures
set -euo pipefail
cd "$(dirname "$0")/.."
command -v oha >/dev/null || { echo "oha is not installed: cargo install oha --locked" >&2; exit 1; }

cargo build --release --quiet
work=$(mktemp -d)
trap 'kill "$server" 2>/dev/null; rm -rf "$work"' EXIT
./target/release/rotordiag serve --listen 127.0.0.1:8181 --database "$work/jobs.db" >"$work/log" 2>&1 &
server=$!
for _ in $(seq 50); do curl -sf localhost:8181/healthz >/dev/null && break; sleep 0.1; done

# Table 2's lines (docs/model.md §6), 2 s at 5 kHz: 10 000 samples.
python3 - "$work/body.json" <<'PY'
import json, math, sys
lines = [(15.94, .05), (18, .15), (33.89, 1), (51.89, .7), (67.78, .15), (85.72, .05)]
x = [sum(a * math.cos(2 * math.pi * f * n / 5000) for f, a in lines) * 1e-5 for n in range(10000)]
json.dump({"samples": x, "sample_rate_hz": 5000}, open(sys.argv[1], "w"))
PY

echo "== POST /v1/diagnoses, 10 000-sample JSON body ($(wc -c <"$work/body.json") bytes), 2 000 requests, 8 connections"
oha --no-tui -n 2000 -c 8 -m POST -H 'content-type: application/json' -D "$work/body.json" \
    http://127.0.0.1:8181/v1/diagnoses
echo "== GET /healthz, 50 000 requests, 32 connections"
oha --no-tui -n 50000 -c 32 http://127.0.0.1:8181/healthz
