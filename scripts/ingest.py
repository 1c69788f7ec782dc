#!/usr/bin/env python3
"""Ingest figures: 1 000 measurements of 10 000 samples each into one machine of a release
server, from 4 concurrent clients.

    cargo build --release && python3 scripts/ingest.py [target/release/rotordiag] [COUNT]

Each measurement is 2 s at 5 kHz of node 7's N1, N2 and two mixed lines with noise, at one
operating point (2000 / 3160 rpm), posted as JSON with its speeds. The first one simulates the
machine's population at that point; the rest reuse it. Prints measurements per second, the
latency's p50 / p99 / max, and the store's size per measurement (raw samples kept). Nothing is
asserted on timing: the figures are for docs/performance.md ("Machines: ingest").
"""

import json
import math
import os
import random
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

BINARY = sys.argv[1] if len(sys.argv) > 1 else "target/release/rotordiag"
COUNT = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
CLIENTS = 4
PORT = 8194
BASE = f"http://127.0.0.1:{PORT}"


def call(method, path, body=None):
    data = json.dumps(body).encode() if body is not None else None
    request = urllib.request.Request(BASE + path, data=data, method=method,
                                     headers={"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=300) as answer:
        return answer.status, json.loads(answer.read() or b"null")


def record(seed):
    rng = random.Random(seed)
    n1, n2 = 2000 / 60, 3160 / 60
    lines = [(n1, 20e-6), (n2, 15e-6), (n2 - n1, 1e-6), (2 * n1 - n2, 0.5e-6)]
    phases = [rng.uniform(0, 2 * math.pi) for _ in lines]
    return [sum(a * math.cos(2 * math.pi * f * k / 5000 + p) for (f, a), p in zip(lines, phases))
            + rng.gauss(0, 0.3e-6) for k in range(10_000)]


def main():
    folder = tempfile.mkdtemp(prefix="rotordiag-ingest-")
    database = os.path.join(folder, "rotordiag.db")
    log = open(os.path.join(folder, "log"), "w")
    server = subprocess.Popen([BINARY, "serve", "--listen", f"127.0.0.1:{PORT}", "--database",
                               database], stdout=log, stderr=log)
    try:
        for _ in range(100):
            try:
                call("GET", "/healthz")
                break
            except OSError:
                time.sleep(0.1)
        _, machine = call("POST", "/v1/machines", {
            "name": "ingest-rig", "preset": "dual-rotor-rig",
            "sensors": [{"name": "7y", "node": 7, "direction": "y", "sample_rate_hz": 5000.0}]})
        path = f"/v1/machines/{machine['id']}/measurements"
        bodies = [{"sensor": "7y", "samples": record(k), "n1_rpm": 2000.0, "n2_rpm": 3160.0}
                  for k in range(min(COUNT, 50))]
        started = time.perf_counter()
        status, first = call("POST", path, bodies[0])
        assert status == 201, first
        first_latency = time.perf_counter() - started
        latencies, lock, counter = [], threading.Lock(), iter(range(1, COUNT))

        def client():
            for k in counter:
                t = time.perf_counter()
                status, answer = call("POST", path, bodies[k % len(bodies)])
                assert status == 201, answer
                with lock:
                    latencies.append(time.perf_counter() - t)

        started = time.perf_counter()
        threads = [threading.Thread(target=client) for _ in range(CLIENTS)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        elapsed = time.perf_counter() - started
        assert len(latencies) == COUNT - 1, len(latencies)
        latencies.sort()
        p99 = latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))]
        print(f"first measurement (simulates the population): {first_latency:.2f} s")
        print(f"{COUNT - 1} more from {CLIENTS} clients in {elapsed:.1f} s: "
              f"{(COUNT - 1) / elapsed:.1f} measurements/s, latency p50 "
              f"{1000 * statistics.median(latencies):.0f} ms, p99 {1000 * p99:.0f} ms, "
              f"max {1000 * latencies[-1]:.0f} ms")
    finally:
        server.terminate()
        server.wait(timeout=30)
    size = sum(os.path.getsize(os.path.join(folder, f)) for f in os.listdir(folder)
               if f.startswith("rotordiag.db"))
    print(f"store: {size / 1e6:.1f} MB for {COUNT} measurements, {size / COUNT / 1e3:.0f} kB each "
          f"(10 000 samples as 80 kB of f64, the report as JSON)")


if __name__ == "__main__":
    main()
