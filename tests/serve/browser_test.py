#!/usr/bin/env python3
"""voxlens serve in a real browser: Debian's Chromium, headless, driven over the DevTools
protocol on loopback. The page is loaded with its token (and refused without it); a drag turns
the view, a double-click selects an object and Ctrl+Z undoes it, the lens tool opens the lens;
the page's canvas, as Chromium draws it, is then compared with `voxlens render` of the same
camera and lens, within 2/255 per channel.

Usage: browser_test.py OUTPUT_FOLDER (the screenshots are kept there, to be looked at).
Environment: VOXLENS_BIN, the CLI.
"""
import base64
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
import zlib

import websocket  # Debian's python3-websocket

VOXLENS = os.environ["VOXLENS_BIN"]
WIDTH, HEIGHT = 480, 270
# The page has drawn the lossless frame of the last state it was sent.
SHOWN_AT_REST = "window.voxlens.frame && window.voxlens.frame.full && window.voxlens.frame.serial >= window.voxlens.stateFrame"


def fail(message):
    print("FAIL: " + message, file=sys.stderr)
    sys.exit(1)


def read_png(data):
    """8-bit RGB or RGBA, not interlaced (what Chromium and voxlens write): rows of (r, g, b)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        fail("not a PNG")
    at, idat = 8, b""
    while at < len(data):
        length, kind = struct.unpack(">I4s", data[at:at + 8])
        body = data[at + 8:at + 8 + length]
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or colour not in (2, 6) or interlace:
                fail(f"a PNG this reader does not take (depth {depth}, colour {colour}, interlace {interlace})")
        elif kind == b"IDAT":
            idat += body
        at += 12 + length
    channels = 3 if colour == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, previous = [], bytearray(stride)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            left = line[i - channels] if i >= channels else 0
            up = previous[i]
            corner = previous[i - channels] if i >= channels else 0
            if kind == 1:
                line[i] = (line[i] + left) & 255
            elif kind == 2:
                line[i] = (line[i] + up) & 255
            elif kind == 3:
                line[i] = (line[i] + (left + up) // 2) & 255
            elif kind == 4:
                p = left + up - corner
                pa, pb, pc = abs(p - left), abs(p - up), abs(p - corner)
                line[i] = (line[i] + (left if pa <= pb and pa <= pc else up if pb <= pc else corner)) & 255
        rows.append([tuple(line[x * channels:x * channels + 3]) for x in range(width)])
        previous = line
    return rows


class DevTools:
    """One page target of Chromium's DevTools protocol: commands answered by id."""

    def __init__(self, url):
        self.socket = websocket.create_connection(url, timeout=30, suppress_origin=True)
        self.next_id = 0

    def __call__(self, method, **params):
        self.next_id += 1
        self.socket.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads(self.socket.recv())
            if message.get("id") == self.next_id:
                if "error" in message:
                    fail(f"{method}: {message['error']}")
                return message["result"]

    def evaluate(self, expression):
        result = self("Runtime.evaluate", expression=expression, awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in result:
            fail(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression, what, seconds=30):
        end = time.time() + seconds
        while time.time() < end:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(0.05)
        fail(f"waited {seconds} s for {what}; the page's errors: {self.evaluate('JSON.stringify(window.voxlens && window.voxlens.errors)')}")

    def mouse(self, kind, x, y, button="left", clicks=1, modifiers=0):
        buttons = {"none": 0, "left": 1, "right": 2, "middle": 4}[button]
        self("Input.dispatchMouseEvent", type=kind, x=x, y=y, button=button, buttons=buttons if kind != "mouseReleased" else 0,
             clickCount=clicks, modifiers=modifiers)

    def click(self, x, y, clicks=1):
        for count in range(1, clicks + 1):
            self.mouse("mousePressed", x, y, clicks=count)
            self.mouse("mouseReleased", x, y, clicks=count)


def main():
    if len(sys.argv) != 2:
        fail("usage: browser_test.py OUTPUT_FOLDER")
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    chromium = shutil.which("chromium")
    if not chromium:
        fail("chromium is not installed (tools/setup-debian.sh installs it)")
    work = tempfile.mkdtemp(prefix="voxlens-browser-")
    server = browser = None
    try:
        bag = os.path.join(work, "bag.vdb")
        chest = os.path.join(work, "chest.vdb")
        subprocess.run([VOXLENS, "synth", "baggage", "--size", "128", "-o", bag], check=True, stdout=subprocess.DEVNULL)
        subprocess.run([VOXLENS, "synth", "chest", "--size", "128", "-o", chest], check=True, stdout=subprocess.DEVNULL)
        server = subprocess.Popen([VOXLENS, "serve", bag, chest, "--port", "0"], stdout=subprocess.PIPE, text=True)
        line = server.stdout.readline()
        if "http://" not in line:
            fail(f"voxlens serve printed no URL: {line!r}")
        url = line[line.index("http://"):].strip()
        base = url.split("?")[0]
        try:
            urllib.request.urlopen(base, timeout=10)
            fail("the page was served without its token")
        except urllib.error.HTTPError as e:
            if e.code != 401:
                fail(f"without the token: HTTP {e.code}, not 401")

        profile = os.path.join(work, "profile")
        browser = subprocess.Popen([chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
                                    "--remote-debugging-port=0", f"--user-data-dir={profile}", "--window-size=1200,800",
                                    "--force-device-scale-factor=1", "--force-color-profile=srgb", "about:blank"],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = os.path.join(profile, "DevToolsActivePort")
        for _ in range(300):
            if os.path.exists(port_file) and open(port_file).read().strip():
                break
            time.sleep(0.1)
        port = open(port_file).read().split()[0]
        targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10))
        page = DevTools(next(t for t in targets if t["type"] == "page")["webSocketDebuggerUrl"])

        # Without the token, the browser gets the 401 page too.
        page("Page.navigate", url=base)
        page.wait_for("document.readyState === 'complete' && document.body.innerText.includes('needs its access token')",
                      "the 401 page")
        page("Page.navigate", url=f"{url}&width={WIDTH}&height={HEIGHT}")
        page.wait_for("window.voxlens && window.voxlens.frame && window.voxlens.frame.full", "the first full frame")
        if page.evaluate("fetch('/').then(r => r.status)") != 401:
            fail("a request without the token from the page was not refused")
        box = page.evaluate("JSON.stringify(document.getElementById('view').getBoundingClientRect())")
        box = json.loads(box)
        left, top = box["left"], box["top"]

        def state():
            return json.loads(page.evaluate("JSON.stringify(window.voxlens.state)"))

        # Drag to rotate.
        opening = state()["camera"]
        page.mouse("mousePressed", left + 200, top + 135)
        for step in range(1, 9):
            page.mouse("mouseMoved", left + 200 + 10 * step, top + 135 + 2 * step)
            time.sleep(0.03)
        page.mouse("mouseReleased", left + 280, top + 151)
        page.wait_for(f"JSON.stringify(window.voxlens.state.camera) !== {json.dumps(json.dumps(opening))}", "the drag to turn the view")
        page.wait_for(SHOWN_AT_REST, "the frame at rest after the drag")

        def brightest():
            """The canvas pixel with the most light: on an object."""
            return json.loads(page.evaluate("""(() => {
              const c = document.getElementById('view'), d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
              let best = 0, at = 0;
              for (let i = 0; i < d.length; i += 4) { const v = d[i] + d[i + 1] + d[i + 2]; if (v > best) { best = v; at = i / 4; } }
              return JSON.stringify([at % c.width, Math.floor(at / c.width)]);
            })()"""))

        def tool(name):
            b = json.loads(page.evaluate(f"JSON.stringify(document.querySelector('[data-tool=\"{name}\"]').getBoundingClientRect())"))
            page.click(b["left"] + b["width"] / 2, b["top"] + b["height"] / 2)
            page.wait_for(f"window.voxlens.state.tool === '{name}'", f"the {name} tool")

        # Select the object under the brightest pixel, then undo it (Ctrl+Z).
        tool("select")
        x, y = brightest()
        page.click(left + x, top + y, clicks=2)
        page.wait_for("window.voxlens.state.selections.length === 1", "a selection from the double-click")
        page("Input.dispatchKeyEvent", type="keyDown", key="z", code="KeyZ", modifiers=2, windowsVirtualKeyCode=90)
        page("Input.dispatchKeyEvent", type="keyUp", key="z", code="KeyZ", modifiers=2, windowsVirtualKeyCode=90)
        page.wait_for("window.voxlens.state.selections.length === 0", "the undo of the selection")

        # Open the lens there, and wait for its frame at rest.
        tool("lens")
        page.click(left + x, top + y, clicks=2)
        page.wait_for("window.voxlens.state.lens", "the lens")
        time.sleep(1.0)  # past the lens' opening animation
        page.wait_for(SHOWN_AT_REST, "the lens frame at rest")
        final = state()
        shot = page("Page.captureScreenshot", format="png",
                    clip={"x": left, "y": top, "width": WIDTH, "height": HEIGHT, "scale": 1})
        screenshot = base64.b64decode(shot["data"])
        with open(os.path.join(out, "serve-browser-lens.png"), "wb") as f:
            f.write(screenshot)
        whole = page("Page.captureScreenshot", format="png")
        with open(os.path.join(out, "serve-browser-page.png"), "wb") as f:
            f.write(base64.b64decode(whole["data"]))

        camera = os.path.join(work, "camera.json")
        with open(camera, "w") as f:
            json.dump(final["camera"], f)
        lens = final["lens"]
        reference = os.path.join(out, "serve-browser-render.png")
        subprocess.run([VOXLENS, "render", bag, "--camera", camera, "--preset", str(int(final["preset"])),
                        "--size", f"{WIDTH}x{HEIGHT}", "--lens", repr(lens["center"][0]), repr(lens["center"][1]),
                        "--radius", repr(lens["radius"]), "--alpha", repr(lens["alpha"]), "--beta", repr(lens["beta"]),
                        "--tmin", repr(lens["t_min"]), "--lens-blend", repr(lens["blend_power"]),
                        "--lens-rotation", *map(repr, lens["axis_rotation"]),
                        *(["--lens-gap", *map(repr, lens["gap"])] if "gap" in lens else []),
                        *(["--lens-pulse", repr(lens["pulse"]["mean"]), repr(lens["pulse"]["sigma"])] if "pulse" in lens else []),
                        "-o", reference], check=True, stdout=subprocess.DEVNULL)
        ours, theirs = read_png(screenshot), read_png(open(reference, "rb").read())
        if len(ours) != len(theirs) or len(ours[0]) != len(theirs[0]):
            fail(f"the canvas is {len(ours[0])}x{len(ours)}, the render {len(theirs[0])}x{len(theirs)}")
        worst = max(abs(a - b) for row_a, row_b in zip(ours, theirs) for pa, pb in zip(row_a, row_b) for a, b in zip(pa, pb))
        lit = sum(1 for row in theirs for p in row if sum(p) > 30)
        print(f"browser canvas against voxlens render: largest difference {worst}/255, {lit} lit pixels")
        if lit < 1000:
            fail("the reference frame is nearly empty")
        if worst > 2:
            fail(f"the browser's frame differs from voxlens render by up to {worst}/255")

        # The panels: close the lens, erase the object, show the erased voxels in the second
        # view, and double-click it there to move it back; the slice view, a snapshot's
        # thumbnail, the transfer-function plot and the help.
        def key(name, code, vk, modifiers=0):
            page("Input.dispatchKeyEvent", type="keyDown", key=name, code=code, modifiers=modifiers, windowsVirtualKeyCode=vk)
            page("Input.dispatchKeyEvent", type="keyUp", key=name, code=code, modifiers=modifiers, windowsVirtualKeyCode=vk)

        key("Escape", "Escape", 27)
        page.wait_for("!window.voxlens.state.lens", "the lens to close")
        tool("eraser")
        x, y = brightest()
        page.click(left + x, top + y, clicks=2)
        page.wait_for("window.voxlens.state.erased_voxels > 0", "the eraser's double-click")
        erased = state()["erased_voxels"]
        page.evaluate("(() => { const s = document.getElementById('secondView'); s.value = 'erased';"
                      " s.dispatchEvent(new Event('change')); })()")
        page.wait_for("window.voxlens.state.second_view === 'erased' && window.voxlens.views.second"
                      " && window.voxlens.views.second.full", "the second view of the erased voxels")
        second = json.loads(page.evaluate("""(() => {
          const c = document.getElementById('second'), d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
          let best = 0, at = 0;
          for (let i = 0; i < d.length; i += 4) { const v = d[i] + d[i + 1] + d[i + 2]; if (v > best) { best = v; at = i / 4; } }
          const box = c.getBoundingClientRect();
          return JSON.stringify({x: box.left + (at % c.width) * box.width / c.width, y: box.top + Math.floor(at / c.width) * box.height / c.height, best});
        })()"""))
        if second["best"] < 60:
            fail(f"the second view shows nothing of the erased voxels (brightest {second['best']})")
        page.click(second["x"], second["y"], clicks=2)
        page.wait_for(f"window.voxlens.state.erased_voxels < {erased}", "the double-click in the second view to move it back")
        key("s", "KeyS", 83)
        page.wait_for("window.voxlens.state.slice_view && window.voxlens.views.slice", "the slice view")
        key(" ", "Space", 32)
        page.wait_for("document.querySelectorAll('#snapshots img').length === 1"
                      " && document.querySelector('#snapshots img').naturalWidth > 0", "the snapshot's thumbnail")
        lit = page.evaluate("""(() => {
          const c = document.getElementById('transfer'), d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
          let n = 0;
          for (let i = 0; i < d.length; i += 4) n += d[i] + d[i + 1] + d[i + 2] > 60;
          return n;
        })()""")
        if lit < 500:
            fail(f"the transfer-function plot is nearly empty ({lit} lit pixels)")
        with open(os.path.join(out, "serve-browser-panels.png"), "wb") as f:
            f.write(base64.b64decode(page("Page.captureScreenshot", format="png")["data"]))
        key("F1", "F1", 112)
        page.wait_for("getComputedStyle(document.getElementById('help')).display === 'block'"
                      " && document.getElementById('help').innerText.includes('ctrl+z')", "the help")
        with open(os.path.join(out, "serve-browser-help.png"), "wb") as f:
            f.write(base64.b64decode(page("Page.captureScreenshot", format="png")["data"]))
        print("browser panels: the second view moved the erased object back, the slice, a snapshot thumbnail and the help show")

        # The other file: its frames (their serials start again) replace the bag's.
        key("F1", "F1", 112)
        checksum = "(() => { const d = document.getElementById('view').getContext('2d').getImageData(0, 0, %d, %d).data;" \
                   " let s = 0; for (let i = 0; i < d.length; i += 7) s = (s * 31 + d[i]) %% 1000000007; return s; })()" % (WIDTH, HEIGHT)
        before = page.evaluate(checksum)
        page.evaluate("(() => { const f = document.getElementById('file'); f.value = '1'; f.dispatchEvent(new Event('change')); })()")
        page.wait_for(f"window.voxlens.volume.file === 1 && window.voxlens.frame && window.voxlens.frame.full && {checksum} !== {before}",
                      "the chest's frame after opening the other file")
        presets = json.loads(page.evaluate("JSON.stringify([...document.querySelectorAll('#presets button')].map(b => b.textContent))"))
        if presets != json.loads(page.evaluate("JSON.stringify(window.voxlens.volume.presets)")) or \
                presets == json.loads(page.evaluate("JSON.stringify(window.voxlens.welcome.presets)")):
            fail(f"the preset strip shows {presets}, not the chest's presets")
        if page.evaluate("document.getElementById('before').hasAttribute('src')"):
            fail("the bag's before/after thumbnails are still shown for the chest")
        with open(os.path.join(out, "serve-browser-chest.png"), "wb") as f:
            f.write(base64.b64decode(page("Page.captureScreenshot", format="png")["data"]))
        print("browser: the other file's frames replaced the first's")
    finally:
        if browser:
            browser.kill()
            browser.wait()
        if server:
            server.terminate()
            server.wait(timeout=30)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
