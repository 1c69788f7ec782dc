#!/usr/bin/env bash
# Builds and runs the image here, with podman and local base images (no registry is reachable
# and there is no Docker engine), then checks /healthz, one simulation job, one cascade and its
# plot, and one diagnosis through the published port; then the replicas stack of
# docker/compose.replicas.yml on the same image (docker/replicas-smoke-test.sh); and removes
# what it started.
#
#   bash docker/smoke-test.sh          # build the image, then run the checks on it
#   bash docker/smoke-test.sh build    # build it only, and keep it
#   bash docker/smoke-test.sh run      # the checks on the image the build phase kept
#
# (.ci/run builds in the background while its other checks run, and runs the checks later.)
# Needs root, and Debian's podman, runc and debootstrap (installed when missing). The base
# images are made once (debootstrap, ~2 minutes each) and kept as localhost/* images; the
# image build compiles the service in release (~5 minutes on 2 cores).
set -euo pipefail
phase=${1:-all}
case "$phase" in
    all | build | run) ;;
    *) echo "usage: $0 [build | run]" >&2; exit 2 ;;
esac
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
export CONTAINERS_CONF="$top/docker/containers.conf"
port=${SMOKE_PORT:-18080}
image=localhost/rotordiag:smoke
container=rotordiag-smoke
volume=rotordiag-smoke-data
cache=${SMOKE_CACHE:-/var/cache/rotordiag-smoke}
mirror=${DEBIAN_MIRROR:-http://deb.debian.org/debian}

step() { printf '\n== %s (%s)\n' "$*" "$(date +%T)"; }

if ! command -v podman >/dev/null || ! command -v runc >/dev/null || ! command -v debootstrap >/dev/null; then
    step "installing podman, runc, debootstrap"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq podman runc debootstrap >/dev/null
fi

# The base images (made once), then the image from this tree.
build_image() {
    step "base images"
    base_image localhost/debian:bookworm-slim ""
    IMPORT_CHANGES="--change ENV=PATH=/usr/local/rust/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin --change ENV=CARGO_HOME=/usr/local/cargo" \
        base_image localhost/rust:1.95-slim-bookworm "gcc,libc6-dev,ca-certificates" add_rust

    step "building $image"
    # Docker format: OCI images have no HEALTHCHECK.
    if ! podman build --format docker \
        --build-arg BUILDER_IMAGE=localhost/rust:1.95-slim-bookworm \
        --build-arg RUNTIME_IMAGE=localhost/debian:bookworm-slim \
        -t "$image" . >"$cache/build.log" 2>&1; then
        tail -n 40 "$cache/build.log"
        exit 1
    fi
    grep -E 'Finished|STEP' "$cache/build.log" | sed 's/^/  /'
    podman image inspect "$image" --format 'size: {{.Size}} bytes, user: {{.Config.User}}, exposed: {{.Config.ExposedPorts}}, healthcheck: {{.Config.Healthcheck.Test}}'
}

# A Debian bookworm root of the given packages, imported as an image, unless it exists.
base_image() {
    local name=$1 include=$2 change=${3:-}
    if podman image exists "$name"; then
        echo "$name: present"
        return
    fi
    local root="$cache/$(echo "$name" | tr '/:' '__')"
    rm -rf "$root"
    mkdir -p "$root"
    debootstrap --variant=minbase ${include:+--include="$include"} bookworm "$root" "$mirror" >/dev/null
    if [ -n "$change" ]; then "$change" "$root"; fi
    rm -rf "$root"/var/cache/apt/archives/*.deb
    tar -C "$root" -c . | podman import ${IMPORT_CHANGES:-} - "$name" >/dev/null
    rm -rf "$root"
    echo "$name: made"
}

# The builder gets this machine's Rust toolchain (the project's, 1.95): nothing can fetch one.
# It also trusts what this machine trusts, so that cargo reaches crates.io through a
# TLS-inspecting proxy when there is one.
add_rust() {
    local root=$1 sysroot
    sysroot=$(rustc --print sysroot)
    mkdir -p "$root/usr/local/rust"
    cp -a "$sysroot/." "$root/usr/local/rust/"
    cp "${SSL_CERT_FILE:-/etc/ssl/certs/ca-certificates.crt}" "$root/etc/ssl/certs/ca-certificates.crt"
}

remove_container() {
    podman rm -f "$container" >/dev/null 2>&1 || true
    podman volume rm -f "$volume" >/dev/null 2>&1 || true
}
# The build phase keeps the image for the run phase; the run phase and a whole run remove it.
cleanup() {
    remove_container
    if [ "$phase" != build ]; then podman rmi -f "$image" >/dev/null 2>&1 || true; fi
}
trap cleanup EXIT
mkdir -p "$cache"
remove_container
if [ "$phase" = run ]; then
    podman image exists "$image" || { echo "no $image: run '$0 build' first" >&2; exit 1; }
else
    podman rmi -f "$image" >/dev/null 2>&1 || true
    build_image
    if [ "$phase" = build ]; then exit 0; fi
fi

step "running it on port $port"
podman volume create "$volume" >/dev/null
# No systemd here to time podman's periodic health checks: they are run by hand below.
# (podman still complains of the missing systemd; its messages go to run.log.)
podman run -d --name "$container" --health-interval disable -p "127.0.0.1:$port:8080" \
    -v "$volume:/var/lib/rotordiag" "$image" >/dev/null 2>"$cache/run.log" \
    || { cat "$cache/run.log"; exit 1; }
for _ in $(seq 100); do
    curl -sf "localhost:$port/healthz" >/dev/null && break
    sleep 0.2
done
echo "GET /healthz: $(curl -sf "localhost:$port/healthz")"
podman exec "$container" rotordiag healthcheck && echo "rotordiag healthcheck inside the container: ok"
podman healthcheck run "$container" && echo "podman healthcheck run (the image's HEALTHCHECK): healthy"

step "one simulation job"
job=$(curl -sf -X POST "localhost:$port/v1/simulations?wait=60" -H 'content-type: application/json' \
    -d '{"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160}, "channels": [{"node": 7, "direction": "y"}]}')
echo "$job" | python3 -c '
import json, sys
job = json.load(sys.stdin)
assert job["state"] == "succeeded", job
channel = job["result"]["channels"][0]
labels = [p["label"] for p in channel["spectrum"]["peaks"] if p["kind"] == "mixed"][:6]
print("job", job["id"], job["state"], "- mixed lines at node 7 y:", labels, "- rub verdict:", channel["verdict"]["rub_impact"])'

step "one cascade and its plot"
cascade=$(curl -sf -X POST "localhost:$port/v1/cascades?wait=60" -H 'content-type: application/json' \
    -d '{"preset": "dual-rotor-rig", "speeds": {"range": {"lp_rpm_start": 1000, "lp_rpm_stop": 3200, "steps": 12, "speed_ratio": 1.58}}, "transient_time": 1, "record_time": 1, "channels": [{"node": 5, "direction": "y"}]}')
summary=$(echo "$cascade" | python3 -c '
import json, sys
job = json.load(sys.stdin)
assert job["state"] == "succeeded", job
result = job["result"]
tracked = [t["label"] for t in result["components"]][:6]
print(job["id"])
print("cascade", job["id"], "-", len(result["points"]), "speeds on", result["threads"], "threads - tracked at node 5 y:", tracked)')
cascade_id=${summary%%$'\n'*}
echo "${summary#*$'\n'}"
plot=$(mktemp --suffix=.svg)
curl -sf "localhost:$port/v1/jobs/$cascade_id/plots/cascade.svg" -o "$plot" \
    -w 'cascade.svg: %{http_code} %{content_type}, %{size_download} bytes\n'
python3 -c '
import sys, xml.etree.ElementTree as tree
root = tree.parse(sys.argv[1]).getroot()
texts = [t.text.strip() for t in root.iter("{http://www.w3.org/2000/svg}text") if t.text]
assert any(t.startswith("Frequency (Hz)") for t in texts), texts
print("it parses as XML, titled", repr(texts[0]))' "$plot"
rm -f "$plot"

step "one diagnosis"
curl -sf -X POST "localhost:$port/v1/diagnoses" -F file=@docs/examples/rig-node7y.csv -F n1_rpm=2000 -F n2_rpm=3160 \
    | python3 -c '
import json, sys
report = json.load(sys.stdin)
speeds = report["speeds"]
print("speeds N1 %.2f Hz, N2 %.2f Hz; %d peaks; rub verdict: %s" % (speeds["n1_hz"], speeds["n2_hz"], len(report["peaks"]), report["verdict"]["rub_impact"]))'

step "the job survives in the volume"
podman restart "$container" >/dev/null 2>>"$cache/run.log" || { cat "$cache/run.log"; exit 1; }
for _ in $(seq 100); do curl -sf "localhost:$port/healthz" >/dev/null && break; sleep 0.2; done
curl -sf "localhost:$port/v1/jobs" | python3 -c 'import json, sys; print("jobs after a restart:", json.load(sys.stdin)["total"])'

step "the replicas stack on this image (docker/replicas-smoke-test.sh)"
podman stop "$container" >/dev/null 2>&1 || true
bash docker/replicas-smoke-test.sh "$image"

step "done: removing the container, its volume and the image"
