#!/usr/bin/env bash
# Schema-driven API testing: schemathesis (from PyPI) generates requests from the document the
# server serves (the checked-in openapi/openapi.json with this server's limits) and runs every
# check, the stateful phase included: no 5xx, documented statuses, content types and headers,
# bodies that match their schemas, schema-valid requests accepted (ST202), schema-violating
# ones refused (ST201), a deleted job answering 404 (ST301). scripts/schemathesis.toml says
# which answers count as accepting valid data.
#
#   bash scripts/schemathesis.sh [EXAMPLES_PER_OPERATION]   (default 30)
set -euo pipefail
cd "$(dirname "$0")/.."
examples=${1:-30}
python3 -m pip install --quiet --disable-pip-version-check schemathesis 2>/dev/null
schemathesis="$(python3 -c 'import sysconfig; print(sysconfig.get_path("scripts"))')/schemathesis"

cargo build --quiet --profile test --bin rotordiag
work=$(mktemp -d)
trap 'kill "$server" 2>/dev/null; rm -rf "$work"' EXIT
# Short jobs, so that generated simulations end quickly.
./target/debug/rotordiag serve --listen 127.0.0.1:8182 --database "$work/jobs.db" \
    --max-simulated-seconds 5 --max-cascade-points 20 >"$work/log" 2>&1 &
server=$!
for _ in $(seq 50); do curl -sf localhost:8182/healthz >/dev/null && break; sleep 0.1; done

"$schemathesis" --config-file scripts/schemathesis.toml run http://127.0.0.1:8182/openapi.json \
    --max-examples "$examples" --seed 20261213 --no-color --checks all
