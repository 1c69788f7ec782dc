#!/usr/bin/env bash
# A client generated from the checked-in OpenAPI document (openapi-python-client, from PyPI),
# driving every operation once against a running server: the document is usable as a
# contract, not only readable.
#
#   bash scripts/client.sh
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check openapi-python-client 2>/dev/null
bin="$(python3 -c 'import sysconfig; print(sysconfig.get_path("scripts"))')"

cargo build --quiet --bin rotordiag
work=$(mktemp -d)
trap 'kill "$server" 2>/dev/null; rm -rf "$work"' EXIT
"$bin/openapi-python-client" generate --path openapi/openapi.json --meta none \
    --output-path "$work/rotordiag_client" >"$work/generate.log" 2>&1 \
    || { cat "$work/generate.log"; exit 1; }
# The generator types a body of several media types `... | Unset` but imports `Unset` only
# when the operation also has an optional parameter (create_measurement has none): add it.
grep -rl '| Unset = UNSET' "$work/rotordiag_client/api" | xargs -r grep -L 'import.*\bUnset\b' \
    | xargs -r sed -i 's/^from \.\.\.types import UNSET, Response$/from ...types import UNSET, Response, Unset/'
./target/debug/rotordiag serve --listen 127.0.0.1:8183 --database "$work/jobs.db" \
    --max-running 1 >"$work/log" 2>&1 &
server=$!
for _ in $(seq 50); do curl -sf localhost:8183/healthz >/dev/null && break; sleep 0.1; done
PYTHONPATH="$work" python3 scripts/client_check.py http://127.0.0.1:8183 \
    || { tail -20 "$work/log"; exit 1; }
