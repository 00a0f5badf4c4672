"""Opens tether's served web viewer in headless Chromium (software WebGL) and screenshots it
until the view is drawn: the vehicle's hull in the 3D view and a time-series panel with lines.

    web_screenshot.py URL OUT.png [--timeout S] [--settle S] [--hold S] [--chromium PATH]
                      [--check camera]

--check camera: the pilot tab instead (a recording with a camera opens on it): the camera
panel must show a decoded picture, not the viewer's empty dark grey: a share of its pixels
away from the background and a spread of brightness (JSON adds "camera_share", "camera_std").

--settle waits that long after the view was first drawn (the history still streaming in) and
takes the screenshot again, which must pass the same checks.

--hold keeps the page open (and streaming) that long after it was drawn: a browser watching
beside `tether bench pilot --rerun web`.

Drives Chromium over its DevTools protocol (websocket-client). Chromium runs in its own fresh
profile and is stopped (SIGTERM, then SIGKILL) before the script exits, also on failure. Prints
JSON: {"ok", "seconds", "hull_share", "series_share", "shots", "url"}; exit 1 if the view was
not drawn before the timeout (the last screenshot is saved either way)."""

import argparse
import base64
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

import numpy as np
import websocket
from PIL import Image

# The default blueprint's panels as fractions of the page (x0, y0, x1, y1): the 3D view on the
# left, the first time-series tab ("pose & goal") in the middle, left of the selection panel.
VIEW_3D = (0.13, 0.06, 0.46, 0.71)
SERIES = (0.49, 0.10, 0.80, 0.58)
HULL_LOW, HULL_HIGH = 0.001, 0.10
SERIES_LOW = 0.0005
# The pilot tab: the camera in the left three quarters of the content, below the tab bar.
CAMERA = (0.16, 0.12, 0.56, 0.62)
CAMERA_SHARE_LOW, CAMERA_STD_LOW = 0.4, 4.0


def picture_mask(px: np.ndarray) -> np.ndarray:
    """Coloured, unlit pixels: the picture's water and sand (the viewer's chrome, an empty view
    and a panel that failed to decode are white, grey or black, in either theme; the HUD's
    bright green is left out)."""
    return ((px.max(axis=-1) - px.min(axis=-1)) > 20) & (px.max(axis=-1) < 170)


def camera_share(img: Image.Image) -> float:
    """Share of the camera panel covered by the picture's colours."""
    return float(picture_mask(crop(img, CAMERA)).mean())


def camera_std(img: Image.Image) -> float:
    """Spread of brightness over the picture's pixels: the seabed's texture and its light
    falling off (a flat fill has none)."""
    px = crop(img, CAMERA)
    m = picture_mask(px)
    return float(px.mean(axis=-1)[m].std()) if m.any() else 0.0


def hull_share(img: Image.Image) -> float:
    """Share of the 3D view that is the hull's yellow (240, 200, 40), any shade."""
    px = crop(img, VIEW_3D)
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return float(((r > 110) & (g > 80) & (b < 0.55 * g) & (r - b > 70)).mean())


def series_share(img: Image.Image) -> float:
    """Share of the series panel drawn in a saturated colour: plot lines and their legend (the
    viewer's chrome and an empty plot are grey)."""
    px = crop(img, SERIES)
    hi, lo = px.max(axis=-1), px.min(axis=-1)
    return float(((hi - lo) > 80).mean())


def crop(img: Image.Image, frac) -> np.ndarray:
    w, h = img.size
    box = tuple(int(f * s) for f, s in zip(frac, (w, h, w, h)))
    return np.asarray(img.crop(box), dtype=float)


class Cdp:
    def __init__(self, ws_url: str):
        self.ws = websocket.create_connection(ws_url, timeout=60, suppress_origin=True)
        self.next_id = 0

    def call(self, method: str, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})


def start_chromium(binary: str, profile: str, size: str) -> subprocess.Popen:
    args = [
        binary,
        "--headless",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-quic",
        "--no-first-run",
        "--remote-debugging-address=127.0.0.1",
        "--remote-debugging-port=0",
        f"--user-data-dir={profile}",
        f"--window-size={size}",
        "about:blank",
    ]
    return subprocess.Popen(
        args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )


def devtools_port(profile: str, proc: subprocess.Popen, deadline: float) -> int:
    path = os.path.join(profile, "DevToolsActivePort")
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"chromium exited with {proc.returncode}")
        try:
            with open(path) as f:
                return int(f.readline())
        except (FileNotFoundError, ValueError):
            time.sleep(0.1)
    raise RuntimeError("chromium did not open its DevTools port")


def stop(proc: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 5)):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            pass


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("url")
    ap.add_argument("out")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    ap.add_argument("--size", default="1600,1000")
    ap.add_argument("--hold", type=float, default=0.0)
    ap.add_argument("--settle", type=float, default=0.0)
    ap.add_argument("--check", choices=["telemetry", "camera"], default="telemetry")
    a = ap.parse_args()
    t0 = time.monotonic()
    deadline = t0 + a.timeout
    profile = tempfile.mkdtemp(prefix="tether-chromium-")
    proc = start_chromium(a.chromium, profile, a.size)
    result = {"ok": False, "url": a.url, "shots": 0}
    try:
        port = devtools_port(profile, proc, deadline)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            pages = [p for p in json.load(r) if p.get("type") == "page"]
        cdp = Cdp(pages[0]["webSocketDebuggerUrl"])
        cdp.call("Page.enable")
        cdp.call("Page.navigate", url=a.url)
        img = None
        def shoot():
            shot = cdp.call("Page.captureScreenshot", format="png")
            img = Image.open(io.BytesIO(base64.b64decode(shot["data"]))).convert("RGB")
            result["shots"] += 1
            if a.check == "camera":
                share, std = camera_share(img), camera_std(img)
                result.update(camera_share=share, camera_std=std)
                return img, share >= CAMERA_SHARE_LOW and std >= CAMERA_STD_LOW
            hull, series = hull_share(img), series_share(img)
            result.update(hull_share=hull, series_share=series)
            return img, HULL_LOW <= hull <= HULL_HIGH and series >= SERIES_LOW

        while time.monotonic() < deadline:
            time.sleep(2.0)
            img, ok = shoot()
            if ok:
                result["ok"] = True
                break
        if result["ok"] and a.settle > 0:
            time.sleep(a.settle)
            img, result["ok"] = shoot()
        result["seconds"] = time.monotonic() - t0
        if img is not None:
            img.save(a.out, optimize=True)
        if result["ok"] and a.hold > 0:
            time.sleep(a.hold)
    finally:
        stop(proc)
        shutil.rmtree(profile, ignore_errors=True)
    print(json.dumps(result))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
