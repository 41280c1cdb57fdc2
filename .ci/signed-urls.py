#!/usr/bin/env python3
"""Signed URLs from outside (contract 7.5): the service started with keys,
URLs signed by Python's own `hmac` module with the snippet docs/api.md
shows (and by its Node.js snippet, where `node` is installed), each answered
200; tampered and expired ones 403; `swatch sign` prints the same URL.

    .ci/signed-urls.py SWATCH_BINARY
"""

import http.client
import json
import os
import re
import shutil
import subprocess
import sys
import time
import urllib.parse

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PORT = 18191
KEYS = "py-signing-key-new,py-signing-key-old"
API_KEY = "py-api-key-0123456789abcdef"


def snippet(language):
    """The docs' signing example in `language` (a fenced block after a
    `<!-- signing example -->` marker)."""
    text = open(os.path.join(ROOT, "docs", "api.md"), encoding="utf-8").read()
    pattern = r"<!-- signing example -->\s*```" + language + r"\n(.*?)```"
    found = re.search(pattern, text, re.S)
    assert found, f"docs/api.md has no {language} signing example"
    code = found.group(1)
    lines = [l for l in code.splitlines() if l.strip()]
    assert len(lines) <= 5, f"the {language} example is {len(lines)} lines"
    return code


def get(path, headers=None):
    conn = http.client.HTTPConnection("127.0.0.1", PORT, timeout=20)
    conn.request("GET", path, headers=headers or {})
    reply = conn.getresponse()
    return reply.status, reply.read()


def main():
    binary = os.path.abspath(sys.argv[1])
    env = dict(os.environ, SWATCH_SIGNING_KEYS=KEYS, SWATCH_API_KEYS=API_KEY)
    server = subprocess.Popen([binary, "serve", "--addr", f"127.0.0.1:{PORT}"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            try:
                get("/v1/geometry")
                break
            except OSError:
                time.sleep(0.1)
        namespace = {}
        exec(snippet("python"), namespace)
        sign = namespace["sign"]
        scene = json.dumps({"width": 32, "height": 24, "material": {"kd": [0.2, 0.5, 0.8]}})
        url = "/v1/render?" + urllib.parse.urlencode({"scene": scene, "exp": int(time.time()) + 300})
        rows = []

        def check(name, path, expected, headers=None):
            status, body = get(path, headers)
            rows.append((name, status))
            assert status == expected, f"{name}: {status}, expected {expected}: {body[:200]!r}"
            if expected == 200:
                assert body[:8] == b"\x89PNG\r\n\x1a\n", name

        signed = sign(url, "py-signing-key-new")
        check("signed by Python's hmac, current key", signed, 200)
        check("signed by Python's hmac, previous key", sign(url, "py-signing-key-old"), 200)
        check("unsigned", url, 403)
        check("signed with another key", sign(url, "py-signing-key-retired"), 403)
        check("scene changed after signing", signed.replace("32", "33", 1), 403)
        check("expired", sign(url.replace(str(int(time.time()) + 300), str(int(time.time()) - 5)),
                              "py-signing-key-new"), 403)
        check("bearer key, no signature", url, 200, {"Authorization": "Bearer " + API_KEY})
        check("wrong bearer key", signed, 401, {"Authorization": "Bearer nope"})

        # `swatch sign` signs with the first key of SWATCH_SIGNING_KEYS: the same URL.
        printed = subprocess.run([binary, "sign", url], env=env, capture_output=True, text=True, check=True)
        assert printed.stdout.strip() == signed, (printed.stdout, signed)
        rows.append(("swatch sign prints Python's URL", "same"))
        expiring = subprocess.run([binary, "sign", "--expires-in", "60", "/v1/presets/none"], env=env,
                                  capture_output=True, text=True, check=True).stdout.strip()
        assert re.fullmatch(r"/v1/presets/none\?exp=\d+&sig=[A-Za-z0-9_-]{43}", expiring), expiring

        node = shutil.which("node")
        if node:
            program = snippet("js") + f"\nprocess.stdout.write(sign({json.dumps(url)}, 'py-signing-key-new'));\n"
            by_node = subprocess.run([node, "-e", program], capture_output=True, text=True, check=True).stdout
            assert by_node == signed, (by_node, signed)
            check("signed by the Node.js example", by_node, 200)
        else:
            print("(node is not installed: the JavaScript example was not run)")
        for name, status in rows:
            print(f"  {name:<42} {status}")
        print(f"signed URLs: {len(rows)} cases as expected")
    finally:
        server.terminate()
        server.wait()


if __name__ == "__main__":
    main()
