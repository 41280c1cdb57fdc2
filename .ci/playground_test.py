"""The playground in a real browser: Debian's Chromium, driven by playwright.

Usage: playground_test.py BASE_URL [SCREENSHOT.png]

Checks what a person relies on and what outside tools hook into: the page
loads with no console error and no request to any other host; the preview is
exactly the POST of #request's JSON; moving material.ns changes the image;
editing #request re-renders; a lighting rig by name renders as its lights
written out; an invalid value shows its path in #error and
next to its control; the page fits 360 px without horizontal scrolling; the
keyboard orbits the camera; a turntable is the POST of the request with
frames and the browser plays it (screenshots of its <img> over a second
differ); #curl holds a command for the same request.
"""

import base64
import json
import sys
import urllib.parse
import urllib.request

from playwright.sync_api import sync_playwright

BASE = sys.argv[1].rstrip("/")
SCREENSHOT = sys.argv[2] if len(sys.argv) > 2 else None
HOST = urllib.parse.urlsplit(BASE).netloc


def post(body: str) -> bytes:
    request = urllib.request.Request(
        BASE + "/v1/render",
        data=body.encode(),
        headers={"Content-Type": "application/json", "Accept": "image/png"},
    )
    with urllib.request.urlopen(request, timeout=30) as reply:
        return reply.read()


def shown_image(page) -> tuple[bytes, str]:
    """The bytes the preview shows, and the request body they were rendered from."""
    data = page.evaluate(
        """async () => {
            const img = document.getElementById('preview');
            const buf = await (await fetch(img.src)).arrayBuffer();
            let s = ''; for (const b of new Uint8Array(buf)) s += String.fromCharCode(b);
            return [btoa(s), img.dataset.body];
        }"""
    )
    return base64.b64decode(data[0]), data[1]


def wait_for_new_image(page, old_src):
    page.wait_for_function(
        "old => { const i = document.getElementById('preview'); return i.src && i.src !== old && i.complete && i.naturalWidth > 0; }",
        arg=old_src,
        timeout=15000,
    )
    return page.eval_on_selector("#preview", "i => i.src")


def main():
    errors, foreign = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path="/usr/bin/chromium", headless=True, args=["--no-sandbox"]
        )
        page = browser.new_page(viewport={"width": 1100, "height": 780})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))

        def check_host(request):
            url = urllib.parse.urlsplit(request.url)
            if url.scheme in ("http", "https") and url.netloc != HOST:
                foreign.append(request.url)

        page.on("request", check_host)
        page.goto(BASE + "/")
        src = wait_for_new_image(page, "")

        # The preview is the POST of the request shown.
        shown, body = shown_image(page)
        request_json = json.loads(page.input_value("#request"))
        assert json.loads(body) == request_json, "the preview is not of #request"
        assert shown == post(json.dumps(request_json)), "preview bytes differ from the POST"
        print("preview = POST of #request:", len(shown), "bytes")

        # Moving material.ns re-renders, to another image.
        page.fill('[name="material.ns"]', "900")
        src = wait_for_new_image(page, src)
        after, body = shown_image(page)
        assert after != shown, "moving material.ns did not change the image"
        assert json.loads(page.input_value("#request"))["material"]["ns"] > 1000
        assert after == post(body)
        print("material.ns moved: a new image, still the POST of #request")

        # "Compare with the last render": the heat map of the previous request
        # against this one is POST /v1/compare's, its summary line under it.
        page.check("#compare-last")
        page.fill('[name="material.ns"]', "12")
        src = wait_for_new_image(page, src)
        page.wait_for_function(
            "() => { const i = document.getElementById('heat-map'); return i.src && i.complete && i.naturalWidth > 0; }",
            timeout=15000,
        )
        previous = page.eval_on_selector("#heat-map", "i => i.dataset.a")
        current = page.eval_on_selector("#heat-map", "i => i.dataset.b")
        assert current == shown_image(page)[1], "the heat map is not of the shown preview"
        heat = base64.b64decode(page.evaluate(
            """async () => {
                const buf = await (await fetch(document.getElementById('heat-map').src)).arrayBuffer();
                let s = ''; for (const b of new Uint8Array(buf)) s += String.fromCharCode(b);
                return btoa(s);
            }"""))
        request = urllib.request.Request(
            BASE + "/v1/compare",
            data=('{"a":' + previous + ',"b":' + current + '}').encode(),
            headers={"Content-Type": "application/json", "Accept": "image/png"},
        )
        with urllib.request.urlopen(request, timeout=30) as reply:
            assert heat == reply.read(), "the heat map is not POST /v1/compare's"
            header = reply.headers["Delta-E"]
        summary = page.text_content("#compare-summary")
        assert summary == header.replace("; ", ", ") and "metric=ciede2000" in summary, summary
        assert page.is_visible("#heat-map")
        page.uncheck("#compare-last")
        assert not page.is_visible("#compare-box")
        print("compare with the last render:", summary)

        # Keyboard: the focused preview orbits the camera.
        before = json.loads(page.input_value("#request"))["camera"]["position"]
        page.focus("#preview")
        page.keyboard.press("ArrowLeft")
        src = wait_for_new_image(page, src)
        moved = json.loads(page.input_value("#request"))["camera"]["position"]
        assert moved != before, "the arrow key did not orbit the camera"
        print("keyboard orbit:", before, "->", moved)

        # Editing the textarea re-renders.
        edited = json.loads(page.input_value("#request"))
        edited["geometry"] = "torus"
        page.fill("#request", json.dumps(edited))
        src = wait_for_new_image(page, src)
        assert page.input_value('[name="geometry"]') == "torus"
        torus, body = shown_image(page)
        assert torus == post(body)
        print("edited #request: re-rendered, controls follow")

        # Up to here nothing may have logged an error; the invalid value below
        # makes the browser log its 422, which is the point.
        assert not errors, f"console errors: {errors}"
        # An invalid value: the server's message with its path, at the control.
        edited["material"]["ks"] = 2
        page.fill("#request", json.dumps(edited))
        page.wait_for_function(
            "() => document.getElementById('error').textContent.includes('material.ks')",
            timeout=15000,
        )
        assert page.get_attribute('[name="material.ks"]', "aria-invalid") == "true"
        print("invalid value:", page.text_content("#error"))
        edited["material"]["ks"] = 0.5
        page.fill("#request", json.dumps(edited))
        src = wait_for_new_image(page, src)
        assert page.text_content("#error") == "", "the error stayed after a fix"
        expected = [e for e in errors if "422" in e]
        assert errors == expected and len(expected) == 1, f"console errors: {errors}"
        errors.clear()

        # Lights: add one, it is in the request and re-renders.
        count = len(json.loads(page.input_value("#request"))["lights"])
        page.click("#add-light")
        src = wait_for_new_image(page, src)
        assert len(json.loads(page.input_value("#request"))["lights"]) == count + 1
        page.select_option(f'[name="lights[{count}].kind"]', "spot")
        src = wait_for_new_image(page, src)
        assert page.locator(f'[name="lights[{count}].cutoff_deg"]').count() == 1
        print("light added, made a spot with a cone control")

        # A rig by name, then "custom": its lights written out, the same image.
        page.wait_for_selector('#c-rig option[value="studio"]', state="attached", timeout=15000)
        page.select_option("#c-rig", "studio")
        src = wait_for_new_image(page, src)
        assert json.loads(page.input_value("#request"))["lights"] == "studio"
        by_name, body = shown_image(page)
        assert by_name == post(body), "the rig's preview is not the POST of #request"
        page.select_option("#c-rig", "")
        src = wait_for_new_image(page, src)
        written = json.loads(page.input_value("#request"))["lights"]
        assert isinstance(written, list) and len(written) == 3, written
        assert shown_image(page)[0] == by_name, "studio written out renders differently"
        print("rig selector: studio by name and written out, the same image")

        # Display views (contract 7.1): the selector writes output.view, the
        # preview is the POST of the request, and a view changes the picture;
        # a P3 and a PQ answer are still shown (they decode in the <img>).
        standard_image, _ = shown_image(page)
        for view in ["aces-2.0", "pbr-neutral"]:
            page.select_option("#c-view", view)
            src = wait_for_new_image(page, src)
            assert json.loads(page.input_value("#request"))["output"]["view"] == view
            shown, body = shown_image(page)
            assert shown == post(body), f"the {view} preview is not the POST of #request"
            assert shown != standard_image, f"{view} looks like standard"
        for space in ["display-p3", "rec2100-pq"]:
            page.select_option("#c-space", space)
            src = wait_for_new_image(page, src)
            page.wait_for_function("() => { const i = document.getElementById('preview'); return i.complete && i.naturalWidth > 0; }", timeout=15000)
            assert json.loads(page.input_value("#request"))["output"]["space"] == space
        page.select_option("#c-space", "srgb")
        src = wait_for_new_image(page, src)
        page.select_option("#c-view", "standard")
        src = wait_for_new_image(page, src)
        assert "output" not in json.loads(page.input_value("#request")), "the defaults stayed in the request"
        assert shown_image(page)[0] == standard_image, "back to standard renders differently"
        print("view selector: aces-2.0 and pbr-neutral are their POSTs and differ from standard; P3 and PQ shown")

        # A turntable: the POST of the request with frames, and the browser
        # plays it (two snapshots of the <img> drawn to a canvas differ).
        page.click("#make-turntable")
        page.wait_for_function(
            "() => { const i = document.getElementById('turntable'); return i.src && i.complete && i.naturalWidth > 0; }",
            timeout=30000,
        )
        data = page.evaluate(
            """async () => {
                const img = document.getElementById('turntable');
                const buf = await (await fetch(img.src)).arrayBuffer();
                let s = ''; for (const b of new Uint8Array(buf)) s += String.fromCharCode(b);
                return [btoa(s), img.dataset.body];
            }"""
        )
        apng, body = base64.b64decode(data[0]), data[1]
        # Screenshots of the <img> as the browser paints it, apart in time.
        turntable_img = page.locator("#turntable")
        turntable_img.scroll_into_view_if_needed()
        shots = []
        for _ in range(4):
            shots.append(turntable_img.screenshot())
            page.wait_for_timeout(300)
        differ = len(set(shots))
        assert json.loads(body)["output"]["frames"] == 36
        assert apng == post(body), "the turntable is not the POST of its request"
        assert b"acTL" in apng, "the turntable is not an animated PNG"
        assert differ > 1, "the browser did not play the turntable"
        print(f"turntable: the POST of #request with 36 frames, played ({differ} different paints in 4 screenshots)")

        # curl: the same request.
        page.click("#show-curl")
        curl = page.text_content("#curl")
        assert "--data-binary" in curl and "/v1/render" in curl
        body = curl.split("--data-binary '", 1)[1].rsplit("' ", 1)[0].replace("'\\''", "'")
        assert post(body) == shown_image(page)[0], "the curl command renders other bytes"
        print("#curl renders the same bytes")

        if SCREENSHOT:
            # A fresh page with shadows on and the studio rig, for the README.
            shot = browser.new_page(viewport={"width": 1100, "height": 700})
            shot.goto(BASE + "/")
            first = wait_for_new_image(shot, "")
            shot.check('[name="shadows"]')
            second = wait_for_new_image(shot, first)
            shot.wait_for_selector('#c-rig option[value="studio"]', state="attached", timeout=15000)
            shot.select_option("#c-rig", "studio")
            wait_for_new_image(shot, second)
            shot.screenshot(path=SCREENSHOT)

        # 360 px wide: no horizontal scrolling, every control reachable.
        narrow = browser.new_page(viewport={"width": 360, "height": 740})
        narrow.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        narrow.goto(BASE + "/")
        wait_for_new_image(narrow, "")
        width = narrow.evaluate("document.documentElement.scrollWidth")
        assert width <= 360, f"the page is {width} px wide at 360"
        print("360 px: scroll width", width)
        browser.close()

    assert not errors, f"console errors: {errors}"
    assert not foreign, f"requests to other hosts: {foreign}"
    print("playground: no console error, no request to another host")


if __name__ == "__main__":
    main()
