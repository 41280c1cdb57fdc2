#!/usr/bin/env python3
"""N swatch replicas on loopback ports behind nginx (Debian's nginx-light).

    deploy/local-cluster.py run   SWATCH_BINARY [--replicas 3] [--port 8090]
        starts the replicas and nginx, prints the address, runs until Ctrl-C.
    deploy/local-cluster.py chaos SWATCH_BINARY [--replicas 3] [--seconds 12]
        the same under load (8 clients, renders by POST and by GET), one
        replica killed with SIGKILL a quarter of the way in and restarted at
        half-time; fails unless every client request succeeded and every
        replica served traffic (the restarted one after its restart too).

nginx balances round-robin over the replicas with upstream keepalive, retries
a request on the next replica when one fails to connect, times out, or sheds
load with 503 (`proxy_next_upstream error timeout http_503 non_idempotent`:
a render is a pure function of its request, so retrying a POST is safe), and
caches `GET /v1/render?scene=` answers by URL and Accept (`proxy_cache`).

Each replica serves /healthz, /readyz and /metrics on its own admin port
(`--admin-addr`, the replica's port + 100), which nginx does not proxy: the
public address answers 404 for them (checked at start), and the readiness
wait asks the admin port, as a Kubernetes probe or a Prometheus scrape would.
"""

import argparse
import http.client
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse

NGINX = "/usr/sbin/nginx"
# A replica's admin port is its public port plus this.
ADMIN_OFFSET = 100

CONFIG = """
{user}
worker_processes 1;
pid {dir}/nginx.pid;
error_log {dir}/error.log warn;
events {{ worker_connections 1024; }}
http {{
    log_format upstream '$upstream_addr $status $upstream_cache_status';
    access_log {dir}/access.log upstream;
    client_body_temp_path {dir}/body;
    proxy_temp_path {dir}/proxy;
    proxy_cache_path {dir}/cache keys_zone=previews:10m max_size=256m inactive=1d;
    upstream swatch {{
{servers}
        keepalive 32;
        # Below the replicas' --idle-timeout-ms (60 s): nginx lets an idle
        # upstream connection go before a replica closes it under a request.
        keepalive_timeout 50s;
    }}
    server {{
        listen 127.0.0.1:{port};
        client_max_body_size 64k;
        proxy_http_version 1.1;
        proxy_set_header Connection "";
        proxy_set_header X-Request-Id $request_id;
        proxy_connect_timeout 1s;
        proxy_read_timeout 15s;
        proxy_next_upstream error timeout http_503 non_idempotent;
        proxy_next_upstream_tries 3;
        location / {{
            proxy_pass http://swatch;
        }}
        location = /v1/render {{
            proxy_pass http://swatch;
            proxy_cache previews;
            proxy_cache_methods GET HEAD;
            proxy_cache_key "$request_uri $http_accept";
            proxy_cache_valid 200 1d;
            add_header X-Cache-Status $upstream_cache_status;
        }}
    }}
}}
"""


class Cluster:
    def __init__(self, binary, replicas, port):
        self.binary, self.port = binary, port
        self.dir = tempfile.mkdtemp(prefix="swatch-cluster-")
        self.ports = [port + 1 + i for i in range(replicas)]
        self.replicas = {}
        self.nginx = None

    def start_replica(self, port):
        log = open(os.path.join(self.dir, f"replica-{port}.log"), "ab")
        self.replicas[port] = subprocess.Popen(
            [self.binary, "serve", "--addr", f"127.0.0.1:{port}", "--admin-addr", f"127.0.0.1:{port + ADMIN_OFFSET}"],
            stdout=log, stderr=log,
        )
        wait_for(f"127.0.0.1:{port + ADMIN_OFFSET}", "/readyz")

    def start(self):
        for port in self.ports:
            self.start_replica(port)
        servers = "\n".join(f"        server 127.0.0.1:{p} max_fails=1 fail_timeout=1s;" for p in self.ports)
        conf = os.path.join(self.dir, "nginx.conf")
        with open(conf, "w") as f:
            # Started as root, nginx's workers would become `nobody` and could
            # not write the cache in this private directory: keep them as root.
            user = "user root;" if os.geteuid() == 0 else ""
            f.write(CONFIG.format(user=user, dir=self.dir, servers=servers, port=self.port))
        self.nginx = subprocess.Popen([NGINX, "-c", conf, "-g", "daemon off;"])
        wait_for(f"127.0.0.1:{self.port}", "/v1/geometry")
        for path in ("/healthz", "/readyz", "/metrics"):
            c = http.client.HTTPConnection(f"127.0.0.1:{self.port}", timeout=2)
            c.request("GET", path)
            status = c.getresponse().status
            assert status == 404, f"{path} is reachable through nginx ({status})"

    def stop(self):
        if self.nginx:
            self.nginx.terminate()
            self.nginx.wait()
        for p in self.replicas.values():
            p.terminate()
            p.wait()

    def served(self):
        """Requests answered by each replica, from nginx's access log."""
        counts = {}
        with open(os.path.join(self.dir, "access.log")) as f:
            for line in f:
                # "-" (or nothing): answered from nginx's cache, no upstream.
                for addr in line.split()[0].split(","):
                    addr = addr.strip(" :")
                    addr = addr if addr not in ("", "-") else "(nginx cache)"
                    counts[addr] = counts.get(addr, 0) + 1
        return counts


def wait_for(addr, path, seconds=10):
    deadline = time.time() + seconds
    while time.time() < deadline:
        try:
            c = http.client.HTTPConnection(addr, timeout=1)
            c.request("GET", path)
            if c.getresponse().status == 200:
                return
        except OSError:
            pass
        time.sleep(0.05)
    raise SystemExit(f"{addr} did not answer {path}")


def load(addr, stop, results, index):
    """One client: renders by POST and by GET until `stop`, each answer checked."""
    conn = http.client.HTTPConnection(addr, timeout=20)
    n = 0
    while not stop.is_set():
        n += 1
        scene = {"width": 48 + (n % 7) * 8, "height": 48, "geometry": ["sphere", "cube", "torus"][n % 3],
                 "material": {"ns": 10 + index * 100 + n}}
        try:
            if n % 4 == 0:
                query = urllib.parse.urlencode({"scene": json.dumps(scene)})
                conn.request("GET", "/v1/render?" + query)
            else:
                conn.request("POST", "/v1/render", body=json.dumps(scene),
                             headers={"Content-Type": "application/json"})
            reply = conn.getresponse()
            body = reply.read()
            ok = reply.status == 200 and body[:8] == b"\x89PNG\r\n\x1a\n"
            results.append(("ok" if ok else f"HTTP {reply.status}", time.time()))
        except (OSError, http.client.HTTPException) as e:
            results.append((f"client error {e!r}", time.time()))
            conn.close()
            conn = http.client.HTTPConnection(addr, timeout=20)


def chaos(cluster, seconds, clients=8):
    addr = f"127.0.0.1:{cluster.port}"
    stop, results = threading.Event(), []
    threads = [threading.Thread(target=load, args=(addr, stop, results, i)) for i in range(clients)]
    start = time.time()
    for t in threads:
        t.start()
    victim = cluster.ports[1]
    time.sleep(seconds / 4)
    cluster.replicas[victim].send_signal(signal.SIGKILL)
    cluster.replicas[victim].wait()
    killed = time.time()
    print(f"t={killed - start:.1f}s: replica 127.0.0.1:{victim} killed with SIGKILL")
    time.sleep(seconds / 4)
    before_restart = cluster.served().get(f"127.0.0.1:{victim}", 0)
    cluster.start_replica(victim)
    restarted = time.time()
    print(f"t={restarted - start:.1f}s: replica 127.0.0.1:{victim} restarted")
    time.sleep(seconds / 2)
    stop.set()
    for t in threads:
        t.join()
    failures = [r for r in results if r[0] != "ok"]
    served = cluster.served()
    after_restart = served.get(f"127.0.0.1:{victim}", 0) - before_restart
    print(f"{len(results)} client requests in {time.time() - start:.1f} s, {len(failures)} failed")
    for addr_, count in sorted(served.items()):
        print(f"  {addr_}: {count} upstream answers")
    print(f"  the restarted replica answered {after_restart} after its restart")
    assert not failures, failures[:5]
    assert all(served.get(f"127.0.0.1:{p}", 0) > 0 for p in cluster.ports), served
    assert after_restart > 0, "the restarted replica got no traffic"
    print("chaos: zero failed client requests, every replica served")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=["run", "chaos"])
    parser.add_argument("binary")
    parser.add_argument("--replicas", type=int, default=3)
    parser.add_argument("--port", type=int, default=8090)
    parser.add_argument("--seconds", type=float, default=12)
    args = parser.parse_args()
    if not os.path.exists(NGINX):
        raise SystemExit("nginx is missing: apt-get install -y nginx-light")
    cluster = Cluster(os.path.abspath(args.binary), args.replicas, args.port)
    try:
        cluster.start()
        print(f"swatch x {args.replicas} behind nginx on http://127.0.0.1:{args.port}/ (logs in {cluster.dir})")
        if args.mode == "chaos":
            chaos(cluster, args.seconds)
        else:
            signal.sigwait([signal.SIGINT, signal.SIGTERM])
    finally:
        cluster.stop()


if __name__ == "__main__":
    sys.exit(main())
