#!/usr/bin/env bash
# Bounded stalled-body attack (issue 31, part 5): an attacker on 127.0.0.2 keeps 4, then 64,
# chunked POSTs open that never send a byte (each reopened as soon as the service closes it),
# while a well-behaved client on 127.0.0.1 keeps posting small diagnoses, one at a time, for
# 15 s per phase. Prints the share of the client's requests that were served (2xx or 422,
# anything but 408, 503 or a connection error) and how the attacker's bodies were answered.
# A third phase puts 64 stalled bodies on the client's own address: one address is one client.
#
#   bash scripts/stall.sh            # uses target/debug/rotordiag, built if missing
#   PHASE_SECONDS=30 bash scripts/stall.sh
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x target/debug/rotordiag ] || cargo build --quiet
work=$(mktemp -d)
trap 'kill "$server" 2>/dev/null; rm -rf "$work"' EXIT
port=${PORT:-8187}
./target/debug/rotordiag serve --listen 127.0.0.1:$port --database "$work/jobs.db" \
    --body-read-timeout 10 >"$work/log" 2>&1 &
server=$!
for _ in $(seq 100); do curl -sf localhost:$port/healthz >/dev/null && break; sleep 0.1; done
PORT=$port PHASE_SECONDS=${PHASE_SECONDS:-15} python3 - <<'PY'
import json, math, os, socket, threading, time, urllib.request, urllib.error

port = int(os.environ["PORT"])
seconds = float(os.environ["PHASE_SECONDS"])
rate = 1000.0
samples = [math.sin(2 * math.pi * 33.3 * k / rate) + 0.5 * math.sin(2 * math.pi * 52.7 * k / rate)
           for k in range(4096)]
body = json.dumps({"samples": samples, "sample_rate_hz": rate}).encode()

def attacker(source, stop, answers):
    """Keeps one stalled chunked POST open from `source`, reopening it when it is answered."""
    while not stop.is_set():
        try:
            s = socket.create_connection(("127.0.0.1", port), timeout=30, source_address=(source, 0))
            s.sendall(b"POST /v1/diagnoses HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\n"
                      b"transfer-encoding: chunked\r\n\r\n")
            s.settimeout(1.0)
            answer = b""
            while not stop.is_set():
                try:
                    chunk = s.recv(256)
                except socket.timeout:
                    continue
                answer += chunk
                if not chunk or b"\r\n" in answer:
                    break
            status = answer.split(b" ")[1].decode() if answer.startswith(b"HTTP/") else "closed"
            if not stop.is_set():
                answers[status] = answers.get(status, 0) + 1
            s.close()
        except OSError as e:
            answers[type(e).__name__] = answers.get(type(e).__name__, 0) + 1
            time.sleep(0.05)

def phase(count, source):
    stop, answers = threading.Event(), {}
    threads = [threading.Thread(target=attacker, args=(source, stop, answers), daemon=True)
               for _ in range(count)]
    for t in threads:
        t.start()
    time.sleep(1.0)
    served = total = 0
    latencies = []
    end = time.time() + seconds
    while time.time() < end:
        request = urllib.request.Request(f"http://127.0.0.1:{port}/v1/diagnoses", data=body,
                                         headers={"content-type": "application/json"})
        started = time.time()
        try:
            with urllib.request.urlopen(request, timeout=30) as r:
                status = r.status
        except urllib.error.HTTPError as e:
            status = e.code
        except OSError:
            status = 0
        total += 1
        if status not in (0, 408, 503):
            served += 1
            latencies.append(time.time() - started)
    stop.set()
    latencies.sort()
    median = latencies[len(latencies) // 2] * 1000 if latencies else float("nan")
    where = "another address" if source != "127.0.0.1" else "the client's own address"
    print(f"{count:3d} stalled bodies from {where}: {served}/{total} of the client's POSTs served "
          f"({100.0 * served / max(total, 1):.1f} %), median {median:.0f} ms; attacker's answers {answers}")

phase(4, "127.0.0.2")
phase(64, "127.0.0.2")
phase(64, "127.0.0.1")
PY
