"""The playground of a service with API keys, in a real browser (Debian's
Chromium, driven by playwright): the first render is refused (401), the page
asks for a key, renders once it is given, keeps it in sessionStorage (this
tab only: a new tab asks again), and never shows it in "copy as curl".

Usage: playground_keys_test.py BASE_URL API_KEY
"""

import sys
import time
import urllib.request

from playwright.sync_api import sync_playwright

BASE = sys.argv[1].rstrip("/")
KEY = sys.argv[2]


def wait_for_image(page):
    page.wait_for_function(
        "() => { const i = document.getElementById('preview'); return i.src && i.complete && i.naturalWidth > 0; }",
        timeout=15000,
    )


def main():
    for _ in range(100):
        try:
            urllib.request.urlopen(BASE + "/healthz", timeout=1)
            break
        except OSError:
            time.sleep(0.1)
    errors = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=["--no-sandbox"])
        context = browser.new_context()
        page = context.new_page()
        # The refused render is logged by Chromium as a failed resource: expected.
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" and "401" not in m.text else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(BASE + "/")
        page.wait_for_selector("#key-form:not([hidden])", timeout=15000)
        assert "HTTP 401" in page.inner_text("#status"), page.inner_text("#status")
        page.fill("#api-key", KEY)
        page.click("#key-form button[type=submit]")
        wait_for_image(page)
        assert page.is_hidden("#key-form")
        stored = page.evaluate("() => sessionStorage.getItem('swatch-api-key')")
        assert stored == KEY, stored
        page.click("#show-curl")
        curl = page.inner_text("#curl")
        assert KEY not in curl and "$SWATCH_API_KEY" in curl, curl
        # A reload keeps the key (same tab); a new tab asks again.
        page.reload()
        wait_for_image(page)
        assert page.is_hidden("#key-form")
        other = context.new_page()
        other.goto(BASE + "/")
        other.wait_for_selector("#key-form:not([hidden])", timeout=15000)
        browser.close()
    assert not errors, errors
    print("playground with keys: asked once, rendered with the key, kept it in sessionStorage only")


if __name__ == "__main__":
    main()
