#!/usr/bin/env python3
"""A bounded soak of one replica, run by hand (not in CI):

    deploy/soak.py SWATCH_BINARY [--minutes 10] [--clients 6]

Mixed sizes and formats (64² to 1024² PNG and EXR, auto sampling, layers,
shadows) with a few bad requests mixed in, from `--clients` closed-loop
clients (6 on 2 cores is about 80 % of the measured capacity at these sizes:
the server stays busy without a queue). Reports per minute; fails on any 5xx
other than a deliberate 503, or if the RSS after the run is more than 10 %
above the RSS after the first minute. The server runs with MALLOC_ARENA_MAX=2
as the image sets it (override it in the environment to measure glibc's
default: 74 -> 90 MiB, +21 %, over 10 minutes here).
"""

import argparse
import http.client
import json
import os
import random
import subprocess
import threading
import time


def rss(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


REQUESTS = [
    ({"width": 64, "height": 64}, "image/png", 200),
    ({"width": 256, "height": 256, "floor": True, "shadows": True}, "image/png", 200),
    ({"width": 512, "height": 384, "geometry": "torus", "samples": "auto"}, "image/png", 200),
    ({"width": 512, "height": 512, "output": {"format": "exr", "precision": "half", "compression": "zip"}}, "image/x-exr", 200),
    ({"width": 1024, "height": 768, "floor": True}, "image/png", 200),
    ({"width": 256, "height": 256, "output": {"format": "exr", "layers": ["diffuse", "normal", "depth"]}}, "image/x-exr", 200),
    ({"width": 0}, None, 422),
    ({"lights": [{"kind": "spot", "cutoff_deg": 120}]}, None, 422),
]


def client(addr, stop, tally, lock, seed):
    rng = random.Random(seed)
    conn = http.client.HTTPConnection(addr, timeout=30)
    while not stop.is_set():
        scene, accept, expected = rng.choice(REQUESTS)
        body = json.dumps(scene)
        if rng.random() < 0.02:
            body, expected = body[:-3], 400  # truncated JSON
        try:
            conn.request("POST", "/v1/render", body=body, headers={"Content-Type": "application/json", "Accept": accept or "*/*"})
            reply = conn.getresponse()
            reply.read()
            status = reply.status
        except (OSError, http.client.HTTPException):
            status = "client error"
            conn.close()
            conn = http.client.HTTPConnection(addr, timeout=30)
        with lock:
            key = "ok" if status == expected else ("shed" if status == 503 else f"{status} (expected {expected})")
            tally[key] = tally.get(key, 0) + 1


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("binary")
    parser.add_argument("--minutes", type=float, default=10)
    parser.add_argument("--clients", type=int, default=6)
    parser.add_argument("--port", type=int, default=18500)
    args = parser.parse_args()
    addr = f"127.0.0.1:{args.port}"
    # As the image runs it (Dockerfile): two glibc heaps, unless told otherwise.
    env = {**os.environ, "MALLOC_ARENA_MAX": os.environ.get("MALLOC_ARENA_MAX", "2")}
    server = subprocess.Popen([args.binary, "serve", "--addr", addr], stderr=subprocess.DEVNULL, env=env)
    time.sleep(0.5)
    stop, tally, lock = threading.Event(), {}, threading.Lock()
    threads = [threading.Thread(target=client, args=(addr, stop, tally, lock, i)) for i in range(args.clients)]
    for t in threads:
        t.start()
    start, first_minute_rss = time.time(), None
    try:
        while time.time() - start < args.minutes * 60:
            time.sleep(60 if args.minutes >= 1 else args.minutes * 60)
            minute = round((time.time() - start) / 60)
            current = rss(server.pid)
            first_minute_rss = first_minute_rss or current
            with lock:
                print(f"minute {minute}: RSS {current / 2**20:.0f} MiB, {dict(tally)}", flush=True)
    finally:
        stop.set()
        for t in threads:
            t.join()
        final = rss(server.pid)
        server.terminate()
        server.wait()
    bad = {k: v for k, v in tally.items() if k not in ("ok", "shed")}
    growth = final / first_minute_rss - 1
    print(f"total: {sum(tally.values())} requests, {tally.get('ok', 0)} as expected, "
          f"{tally.get('shed', 0)} shed (503), unexpected {bad}; RSS after minute 1 "
          f"{first_minute_rss / 2**20:.0f} MiB, at the end {final / 2**20:.0f} MiB ({growth:+.1%})")
    assert not bad, bad
    assert growth <= 0.10, f"RSS grew {growth:.1%}"


if __name__ == "__main__":
    main()
