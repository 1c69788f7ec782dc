#!/usr/bin/env bash
# The replicas stack of docker/compose.replicas.yml under podman-compose, on local stand-in
# images (no registry is reachable here): PostgreSQL, two replicas of the image that
# docker/smoke-test.sh built, nginx in front, Prometheus scraping both. Grafana has no Debian
# package to stand in for its image, so it is left out. Checks: a cascade submitted through
# nginx completes and names the replica that ran it; jobs through nginx run on both replicas;
# Prometheus scrapes both.
#
#   bash docker/replicas-smoke-test.sh [IMAGE]     (docker/smoke-test.sh runs it)
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
export CONTAINERS_CONF="$top/docker/containers.conf"
image=${1:-localhost/rotordiag:smoke}
export ROTORDIAG_PORT=${REPLICAS_PORT:-18081} PROMETHEUS_PORT=${REPLICAS_PROMETHEUS_PORT:-19091}
project=rotordiag-replicas-smoke
step() { printf '\n== %s (%s)\n' "$*" "$(date +%T)"; }

python3 -m pip install --quiet --disable-pip-version-check podman-compose 2>/dev/null
compose_bin="$(python3 -c 'import sysconfig; print(sysconfig.get_path("scripts"))')/podman-compose"
compose() {
    "$compose_bin" -p "$project" -f docker/compose.replicas.yml -f docker/local/compose.override.yml "$@"
}
cleanup() { compose down -v >/dev/null 2>&1 || true; }
trap cleanup EXIT
cleanup

step "stand-in images for postgres, nginx and prometheus"
podman tag "$image" localhost/rotordiag:smoke 2>/dev/null || true
for name in postgres nginx prometheus; do
    if podman image exists "localhost/rotordiag-$name:smoke"; then
        echo "localhost/rotordiag-$name:smoke: present"
        continue
    fi
    podman build --format docker -f "docker/local/$name.Containerfile" \
        -t "localhost/rotordiag-$name:smoke" docker/local >/dev/null
    echo "localhost/rotordiag-$name:smoke: made"
done

step "PostgreSQL"
compose up -d postgres >/dev/null 2>&1
for _ in $(seq 150); do
    compose exec postgres pg_isready -U rotordiag -d rotordiag >/dev/null 2>&1 && break
    sleep 0.2
done
compose exec postgres pg_isready -U rotordiag -d rotordiag

step "two replicas, nginx, Prometheus"
compose up -d --no-build rotordiag-1 rotordiag-2 balancer prometheus >/dev/null 2>&1
base="http://127.0.0.1:$ROTORDIAG_PORT"
# Each replica on its own (nginx answers as soon as one does), through its own healthcheck.
for replica in rotordiag-1 rotordiag-2; do
    for _ in $(seq 150); do
        compose exec "$replica" rotordiag healthcheck --timeout 1 >/dev/null 2>&1 && break
        sleep 0.2
    done
    # Outside the loop and on its own, so that a replica that never became healthy stops the
    # script (set -e ignores a failure on the left of &&).
    compose exec "$replica" rotordiag healthcheck --timeout 1
    echo "$replica: healthy"
done
for _ in $(seq 150); do
    curl -sf "$base/readyz" >/dev/null && break
    sleep 0.2
done
echo "GET /readyz through nginx: $(curl -sf "$base/readyz")"

step "a cascade through nginx"
curl -sf -X POST "$base/v1/cascades?wait=60" -H 'content-type: application/json' \
    -d '{"preset": "dual-rotor-rig", "speeds": {"range": {"lp_rpm_start": 1500, "lp_rpm_stop": 2500, "steps": 6, "speed_ratio": 1.58}}, "transient_time": 0.5, "record_time": 0.5, "channels": [{"node": 5, "direction": "y"}]}' \
    | python3 -c '
import json, sys
job = json.load(sys.stdin)
assert job["state"] == "succeeded", job
assert job["replica"].startswith("rotordiag-"), job["replica"]
print("cascade", job["id"], "succeeded on", job["replica"], "-", len(job["result"]["points"]), "speeds")'

step "jobs through nginx run on both replicas"
python3 - "$base" <<'PY'
import collections, json, sys, time, urllib.request
base = sys.argv[1]
body = json.dumps({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160},
                   "transient_time": 1.0, "record_time": 15.0,
                   "channels": [{"node": 7, "direction": "y"}]}).encode()
def call(path, data=None):
    request = urllib.request.Request(base + path, data=data,
                                     headers={"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=60) as response:
        return json.load(response)
# 16 s simulated, a quarter of a second or more each: one replica's two slots would need
# 1.5 s or more for all twelve, while the other hears of them within milliseconds.
ids = [call("/v1/simulations", body)["id"] for _ in range(12)]
deadline = time.time() + 180
jobs = []
for id in ids:
    while True:
        job = call("/v1/jobs/" + id)
        if job["state"] not in ("queued", "running"):
            break
        assert time.time() < deadline, job
        time.sleep(0.2)
    jobs.append(job)
assert all(j["state"] == "succeeded" for j in jobs), [j["state"] for j in jobs]
ran = collections.Counter(j["replica"].rsplit("-", 1)[0] for j in jobs)
print("12 simulations submitted at once, run by:", dict(ran))
assert set(ran) == {"rotordiag-1", "rotordiag-2"}, ran
PY

step "Prometheus scrapes both replicas"
prometheus="http://127.0.0.1:$PROMETHEUS_PORT"
for _ in $(seq 60); do
    up=$(curl -sf "$prometheus/api/v1/query?query=sum(up%7Bjob%3D%22rotordiag%22%7D)" \
        | python3 -c 'import json, sys; r = json.load(sys.stdin)["data"]["result"]; print(r[0]["value"][1] if r else 0)' || echo 0)
    [ "$up" = "2" ] && break
    sleep 1
done
echo "replicas up in Prometheus: $up"
[ "$up" = "2" ]

step "done: removing the stack and its volume"
