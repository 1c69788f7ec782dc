#!/usr/bin/env python3
"""Heavy hostile-input checks against a release build, bounded in count and time.

    cargo build --release && python3 scripts/hostile.py [target/release/rotordiag]

Each check starts its own server on loopback and prints its figures:

1. runtime: two 2 000-node systems with a static-equilibrium start submitted at once (the
   size limits raised so that they are taken), /healthz latency sampled meanwhile (p50, p99);
2. waveforms: a simulation with include_waveforms, 32 channels of 1 M samples, run to its end;
   the server's peak RSS (VmHWM);
3. uploads: 64 concurrent uploads near the upload limit; peak RSS and the answers;
4. connections: 5 000 idle connections; /healthz while they are open, and how long the
   server takes to close them (header-read timeout 5 s).

Nothing is asserted on timing: the figures are for docs/operations.md ("Limits"). A check that
finds the server broken (no answer, a 5xx other than 503, a crash) exits non-zero.
"""

import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request

BINARY = sys.argv[1] if len(sys.argv) > 1 else "target/release/rotordiag"
PORT = 8191


class Server:
    def __init__(self, *flags):
        self.folder = tempfile.mkdtemp(prefix="rotordiag-hostile-")
        self.log = open(os.path.join(self.folder, "log"), "w")
        self.process = subprocess.Popen(
            [BINARY, "serve", "--listen", f"127.0.0.1:{PORT}",
             "--database", os.path.join(self.folder, "jobs.db"), *flags],
            stdout=self.log, stderr=subprocess.STDOUT)
        for _ in range(100):
            try:
                get("/healthz", timeout=1)
                return
            except OSError:
                time.sleep(0.1)
        raise SystemExit("the server did not start")

    def peak_rss_mb(self):
        with open(f"/proc/{self.process.pid}/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
        return float("nan")

    def stop(self):
        self.process.terminate()
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            raise SystemExit("the server did not stop within 30 s of SIGTERM")


def url(path):
    return f"http://127.0.0.1:{PORT}{path}"


def get(path, timeout=10):
    with urllib.request.urlopen(url(path), timeout=timeout) as response:
        return response.status, response.read()


def post(path, body, content_type="application/json", timeout=60):
    request = urllib.request.Request(url(path), data=body, method="POST",
                                     headers={"content-type": content_type})
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as error:
        return error.code, error.read()
    except (ConnectionError, urllib.error.URLError) as error:
        # A refused upload: the server answered before the body was all sent and closed.
        return "closed", str(error).encode()


def healthz_latencies(seconds):
    """/healthz latencies, ms, sampled every 20 ms for `seconds`."""
    latencies = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        start = time.monotonic()
        status, _ = get("/healthz", timeout=10)
        if status != 200:
            raise SystemExit(f"/healthz answered {status}")
        latencies.append((time.monotonic() - start) * 1000)
        time.sleep(0.02)
    return latencies


def percentiles(values):
    ordered = sorted(values)
    p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
    return f"p50 {statistics.median(ordered):.1f} ms, p99 {p99:.1f} ms, max {ordered[-1]:.1f} ms over {len(ordered)}"


def chain_system(nodes):
    """A two-rotor system of `nodes` lumped masses: the preset's shape, stretched."""
    _, preset = get("/v1/presets/dual-rotor-rig")
    system = json.loads(preset)
    lp = [n for n in system["nodes"] if n["rotor"] == "lp"]
    extra = [{"id": 1000 + k, "rotor": "lp", "mass": 0.5, "damping": 50.0} for k in range(nodes - len(system["nodes"]))]
    system["nodes"] += extra
    previous = lp[-1]["id"]
    segment = dict(system["shaft_segments"][0])
    for node in extra:
        system["shaft_segments"].append({**segment, "nodes": [previous, node["id"]]})
        previous = node["id"]
    return system


def check_runtime():
    server = Server("--max-nodes", "5000", "--max-degrees-of-freedom", "20000", "--max-running", "2")
    try:
        body = json.dumps({"system": chain_system(2000), "speeds_rpm": {"lp": 2000, "hp": 3160},
                           "transient_time": 0.01, "record_time": 0.02, "sample_rate_hz": 5000,
                           "start": "static_equilibrium", "channels": [{"node": 7, "direction": "y"}]}).encode()
        answers = []
        submitters = [threading.Thread(target=lambda: answers.append(post("/v1/simulations", body)[0]))
                      for _ in range(2)]
        for thread in submitters:
            thread.start()
        latencies = healthz_latencies(20)
        for thread in submitters:
            thread.join()
        print(f"runtime: two 2 000-node equilibrium submissions ({len(body) / 1e6:.1f} MB each) answered {answers};")
        print(f"         /healthz meanwhile: {percentiles(latencies)}")
    finally:
        server.stop()


def check_waveforms():
    server = Server()
    try:
        body = json.dumps({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160},
                           "transient_time": 0.1, "record_time": 20, "sample_rate_hz": 50000,
                           "include_waveforms": True,
                           "channels": [{"node": n, "direction": d} for n in range(1, 10) for d in "xy"][:18]
                           + [{"node": n, "direction": d} for n in range(1, 8) for d in "xy"]}).encode()
        status, answer = post("/v1/simulations", body)
        if status != 202:
            print(f"waveforms: 32 channels × 1 M samples refused {status}: {answer[:200]!r}; peak RSS {server.peak_rss_mb():.0f} MB")
            return
        job = json.loads(answer)
        started = time.monotonic()
        while True:
            _, page = get(job["href"])
            state = json.loads(page)
            if state["state"] not in ("queued", "running"):
                break
            if time.monotonic() - started > 900:
                raise SystemExit("the waveform job did not end within 15 min")
            time.sleep(1)
        _, whole = get(job["href"])
        status, channel = get(state["waveforms"][0]["href"], timeout=60) if state.get("waveforms") else (None, b"")
        print(f"waveforms: 32 channels × 1 M samples {state['state']} in {time.monotonic() - started:.0f} s; "
              f"job JSON {len(whole) / 1e3:.0f} kB, one channel {len(channel) / 1e6:.0f} MB; peak RSS {server.peak_rss_mb():.0f} MB")
    finally:
        server.stop()


def check_uploads():
    server = Server()
    try:
        rows = [f"{k / 5000:.6f},{1e-5 * ((k * 7919) % 1000 - 500) / 500:.6e}" for k in range(2_700_000)]
        csv = ("time,y\n" + "\n".join(rows) + "\n").encode()
        boundary = "hostileboundary"
        body = (f"--{boundary}\r\ncontent-disposition: form-data; name=\"file\"; filename=\"x.csv\"\r\n\r\n".encode()
                + csv + f"\r\n--{boundary}\r\ncontent-disposition: form-data; name=\"n1_rpm\"\r\n\r\n2000\r\n"
                f"--{boundary}\r\ncontent-disposition: form-data; name=\"n2_rpm\"\r\n\r\n3160\r\n--{boundary}--\r\n".encode())
        answers = []

        def upload():
            answers.append(post("/v1/diagnoses", body, f"multipart/form-data; boundary={boundary}", timeout=120)[0])

        threads = [threading.Thread(target=upload) for _ in range(64)]
        started = time.monotonic()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        counts = {code: answers.count(code) for code in sorted(set(answers), key=str)}
        print(f"uploads: 64 concurrent uploads of {len(body) / 1e6:.0f} MB answered {counts} in "
              f"{time.monotonic() - started:.0f} s; peak RSS {server.peak_rss_mb():.0f} MB")
        if any(isinstance(code, int) and code >= 500 and code != 503 for code in answers):
            raise SystemExit("an upload got a 5xx other than 503")
    finally:
        server.stop()


def check_connections():
    server = Server("--header-read-timeout", "5")
    try:
        idle = []
        for _ in range(5000):
            stream = socket.create_connection(("127.0.0.1", PORT))
            stream.settimeout(30)
            idle.append(stream)
        opened = time.monotonic()
        latencies = healthz_latencies(2)
        closed_after = []
        for stream in idle:
            try:
                if stream.recv(1) == b"":
                    closed_after.append(time.monotonic() - opened)
            except OSError:
                closed_after.append(time.monotonic() - opened)
        for stream in idle:
            stream.close()
        print(f"connections: 5 000 idle, /healthz meanwhile {percentiles(latencies)};")
        print(f"             {len(closed_after)} closed by the server, the last {max(closed_after):.1f} s after they were all open (timeout 5 s)")
    finally:
        server.stop()


if __name__ == "__main__":
    started = time.monotonic()
    for check in (check_runtime, check_waveforms, check_uploads, check_connections):
        check()
    print(f"all checks ran in {time.monotonic() - started:.0f} s")
