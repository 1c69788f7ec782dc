#!/usr/bin/env bash
# A real Prometheus (Debian's package) scraping a real rotordiag with the compose stack's
# configuration (docker/prometheus.yml, its target and rule path pointed at this machine, its
# intervals shortened) and the alerting rules of docker/alerts.yml: a machine gets one
# measurement simulated from the preset with its rub clearance halved, and the rub alert must
# go pending for that machine and sensor. (It fires after its 5 minutes; promtool's unit
# tests, docker/alerts.test.yml, cover the timing.)
#
#   bash scripts/alerts.sh
set -euo pipefail
cd "$(dirname "$0")/.."
command -v prometheus >/dev/null || { echo "prometheus is not installed (apt-get install prometheus)"; exit 1; }
cargo build --quiet --bin rotordiag
bin=./target/debug/rotordiag
work=$(mktemp -d)
trap 'kill "$server" "$prometheus" 2>/dev/null; rm -rf "$work"' EXIT
$bin serve --listen 127.0.0.1:8185 --database "$work/rotordiag.db" >"$work/service.log" 2>&1 &
server=$!
sed -e 's#rotordiag:8080#127.0.0.1:8185#' -e "s#/etc/prometheus/alerts.yml#$PWD/docker/alerts.yml#" \
    -e 's#_interval: 5s#_interval: 1s#' docker/prometheus.yml >"$work/prometheus.yml"
prometheus --config.file="$work/prometheus.yml" --storage.tsdb.path="$work/data" \
    --web.listen-address=127.0.0.1:9093 >"$work/prometheus.log" 2>&1 &
prometheus=$!
for _ in $(seq 100); do curl -sf localhost:8185/healthz >/dev/null && curl -sf localhost:9093/-/ready >/dev/null && break; sleep 0.2; done

# The preset with its rub clearance halved, simulated at 2000 / 3160 rpm: node 7's record.
$bin preset dual-rotor-rig | python3 -c '
import json, sys
system = json.load(sys.stdin)
system["rubs"][0]["clearance"] *= 0.5
json.dump(system, sys.stdout)' >"$work/worn.json"
$bin simulate --system "$work/worn.json" --speed lp=2000 --speed hp=3160 --channel 7y \
    --transient 2 --record 2 --sample-rate 5000 --waveform >"$work/record.json"
machine=$(curl -sf localhost:8185/v1/machines -H 'content-type: application/json' -d '{
    "name": "alert-rig", "preset": "dual-rotor-rig",
    "sensors": [{"name": "7y", "node": 7, "direction": "y"}]}' | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
python3 - "$work/record.json" >"$work/measurement.json" <<'EOF'
import json, sys
result = json.load(open(sys.argv[1]))
print(json.dumps({"sensor": "7y", "samples": result["channels"][0]["samples"],
                  "sample_rate_hz": result["sample_rate_hz"], "n1_rpm": 2000, "n2_rpm": 3160}))
EOF
curl -sf "localhost:8185/v1/machines/$machine/measurements" -H 'content-type: application/json' \
    --data-binary @"$work/measurement.json" \
    | python3 -c 'import json,sys; v=json.load(sys.stdin)["report"]["verdict"]; print("measurement:", v["reading"], "probability", v.get("probability"))'

# The rule loaded, and the alert pending for this machine and sensor.
curl -sf localhost:9093/api/v1/rules | python3 -c '
import json, sys
names = [r["name"] for g in json.load(sys.stdin)["data"]["groups"] for r in g["rules"]]
assert "MachineRubEvidence" in names, names
print("rules loaded:", ", ".join(names))'
for _ in $(seq 60); do
    alerts=$(curl -sf localhost:9093/api/v1/alerts)
    if echo "$alerts" | python3 -c '
import json, sys
alerts = json.load(sys.stdin)["data"]["alerts"]
hits = [a for a in alerts if a["labels"].get("alertname") == "MachineRubEvidence"
        and a["labels"].get("machine") == "alert-rig" and a["labels"].get("sensor") == "7y"]
sys.exit(0 if hits else 1)'; then
        echo "Prometheus: MachineRubEvidence is $(echo "$alerts" | python3 -c 'import json,sys; print(json.load(sys.stdin)["data"]["alerts"][0]["state"])') for alert-rig 7y"
        exit 0
    fi
    sleep 1
done
echo "the alert never went pending; Prometheus saw: $alerts"
tail -5 "$work/prometheus.log"
exit 1
