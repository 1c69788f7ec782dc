#!/usr/bin/env bash
# Bounded overload: many more simulation submissions than the service takes, against a
# release build with 2 jobs running and 8 waiting at most. Every request is answered: accepted
# (202) or shed (503 with Retry-After); none errors or hangs.
#
#   cargo install oha --locked   # once
#   bash scripts/overload.sh
set -euo pipefail
cd "$(dirname "$0")/.."
command -v oha >/dev/null || { echo "oha is not installed: cargo install oha --locked" >&2; exit 1; }
cargo build --release --quiet
work=$(mktemp -d)
trap 'kill "$server" 2>/dev/null; rm -rf "$work"' EXIT
./target/release/rotordiag serve --listen 127.0.0.1:8183 --database "$work/jobs.db" \
    --max-running 2 --queue-capacity 8 >"$work/log" 2>&1 &
server=$!
for _ in $(seq 50); do curl -sf localhost:8183/healthz >/dev/null && break; sleep 0.1; done

echo '{"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160}, "transient_time": 1, "record_time": 1, "channels": [{"node": 7, "direction": "y"}]}' >"$work/body.json"
echo "== 2 000 submissions of a 2 s simulation, 32 connections, 2 running and 8 waiting at most"
oha --no-tui -n 2000 -c 32 -m POST -H 'content-type: application/json' -D "$work/body.json" \
    http://127.0.0.1:8183/v1/simulations
echo "== after the burst"
sleep 2
curl -s localhost:8183/healthz; echo
curl -s 'localhost:8183/v1/jobs?limit=1' | python3 -c 'import json, sys; print("jobs accepted and kept:", json.load(sys.stdin)["total"])'
