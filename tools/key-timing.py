#!/usr/bin/env python3
"""Does a wrong API key's answer time tell how much of it matched? Run by
hand (a report, not a test: loopback timing is noise-bound):

    tools/key-timing.py target/release/swatch [--rounds 20000]

Starts the service with one 32-character key and sends, alternating on one
kept-alive connection, GET /v1/render?scene={} (answered 401 before any
render) with: a wrong key differing only in its last character, one differing in its
first, one of another length, and no key. Prints each class's median and
interquartile range in microseconds, and the medians' largest difference.
"""

import argparse
import http.client
import os
import statistics
import subprocess
import time

KEY = "k" * 31 + "z"
CLASSES = {
    "right length, last byte wrong": "k" * 31 + "y",
    "right length, first byte wrong": "y" + "k" * 30 + "z",
    "shorter (8 bytes)": "k" * 8,
    "no Authorization header": None,
}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("binary")
    parser.add_argument("--rounds", type=int, default=20000)
    parser.add_argument("--port", type=int, default=18197)
    args = parser.parse_args()
    server = subprocess.Popen([os.path.abspath(args.binary), "serve", "--addr", f"127.0.0.1:{args.port}",
                               "--api-key", KEY], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env=dict(os.environ, RUST_LOG="warn"))
    try:
        time.sleep(0.5)
        conn = http.client.HTTPConnection("127.0.0.1", args.port, timeout=5)
        times = {name: [] for name in CLASSES}
        for round_ in range(args.rounds):
            for name, key in CLASSES.items():
                headers = {}
                if key is not None:
                    headers["Authorization"] = "Bearer " + key
                start = time.perf_counter_ns()
                conn.request("GET", "/v1/render?scene=%7B%7D", headers=headers)
                reply = conn.getresponse()
                reply.read()
                elapsed = time.perf_counter_ns() - start
                assert reply.status == 401, reply.status
                if round_ >= args.rounds // 10:  # the first tenth warms up
                    times[name].append(elapsed / 1000)
        medians = {}
        print(f"{'wrong key':<34} {'median µs':>10} {'IQR µs':>14}")
        for name, values in times.items():
            q = statistics.quantiles(values, n=4)
            medians[name] = q[1]
            print(f"{name:<34} {q[1]:>10.1f} {q[0]:>6.1f}-{q[2]:<6.1f}")
        spread = max(medians.values()) - min(medians.values())
        print(f"largest difference of medians: {spread:.1f} µs over {len(values)} requests per class")
    finally:
        server.terminate()
        server.wait()


if __name__ == "__main__":
    main()
