"""Open a page in headless Chromium and report what a person would see: images loaded, console errors.

Drives Debian's ``chromium-headless-shell`` (or ``chromium``) over the
DevTools protocol on a loopback port (a ``websockets`` client): it loads the
file, waits for the load event, reads every ``<img>``'s ``complete`` and
natural size from the rendered DOM, collects console errors and uncaught
exceptions, and can save a screenshot of the whole page.

    python -m neuroloop_nodes.report.browser_check runs/loop_x/report.html --screenshot docs/report.png
"""

from __future__ import annotations

import argparse
import base64
import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from neuroloop_nodes.loopback import use_loopback_dds

__all__ = ["find_browser", "check_page"]

BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser")
IMAGES_JS = ("JSON.stringify([...document.images].map(i => ({alt: i.alt, complete: i.complete, "
             "width: i.naturalWidth, height: i.naturalHeight, type: i.src.slice(5, i.src.indexOf(';'))})))")


def find_browser() -> str | None:
    for name in BROWSERS:
        path = shutil.which(name) or (f"/usr/lib/chromium/{name}" if Path(f"/usr/lib/chromium/{name}").is_file() else None)
        if path:
            return path
    return None


def check_page(page: str | Path, screenshot: str | Path | None = None, width: int = 1000, timeout_s: float = 60.0,
               browser: str | None = None) -> dict:
    """{"images": [{alt, complete, width, height, type}], "errors": [text], "title": str}."""
    # the DevTools client only for the browser check
    from websockets.sync.client import connect

    browser = browser or find_browser()
    if browser is None:
        raise FileNotFoundError(f"no headless Chromium found ({', '.join(BROWSERS)}): apt-get install chromium-headless-shell")
    url = Path(page).resolve().as_uri()
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.Popen([browser, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                                 "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0",
                                 f"--user-data-dir={profile}", f"--window-size={width},900", "about:blank"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            port_file = Path(profile) / "DevToolsActivePort"
            deadline = time.monotonic() + timeout_s
            while not (port_file.is_file() and len(port_file.read_text().split()) >= 2):
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"{browser} did not start its DevTools endpoint")
                time.sleep(0.05)
            port, path = port_file.read_text().split()[:2]
            with connect(f"ws://127.0.0.1:{port}{path}", max_size=None, open_timeout=timeout_s) as ws:
                return _drive(ws, url, screenshot, width, deadline)
        finally:
            # Debian's launcher is a script whose browser outlives it: end the whole process group
            _signal_group(proc, signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                pass
            _signal_group(proc, signal.SIGKILL)
            proc.wait()


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def _drive(ws, url: str, screenshot, width: int, deadline: float) -> dict:
    ids = itertools.count(1)
    errors: list[str] = []
    events: list[dict] = []

    def recv() -> dict:
        msg = json.loads(ws.recv(timeout=max(0.1, deadline - time.monotonic())))
        if "method" in msg:
            p = msg.get("params", {})
            if msg["method"] == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                errors.append(f"exception: {d.get('exception', {}).get('description') or d.get('text')}")
            elif msg["method"] == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                errors.append("console: " + " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
            elif msg["method"] == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                errors.append(f"log: {p['entry'].get('text')} {p['entry'].get('url', '')}".strip())
            events.append(msg)
        return msg

    def call(method: str, session: str | None = None, **params) -> dict:
        i = next(ids)
        ws.send(json.dumps({"id": i, "method": method, "params": params, **({"sessionId": session} if session else {})}))
        while True:
            msg = recv()
            if msg.get("id") == i:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    target = call("Target.createTarget", url="about:blank")["targetId"]
    s = call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
    for domain in ("Page", "Runtime", "Log"):
        call(f"{domain}.enable", s)
    call("Page.navigate", s, url=url)
    while not any(e.get("method") == "Page.loadEventFired" for e in events):
        if time.monotonic() > deadline:
            raise TimeoutError(f"{url} did not finish loading")
        recv()
    result = call("Runtime.evaluate", s, expression=IMAGES_JS, returnByValue=True)
    images = json.loads(result["result"]["value"])
    title = call("Runtime.evaluate", s, expression="document.title", returnByValue=True)["result"]["value"]
    if screenshot:
        h = call("Runtime.evaluate", s, expression="document.documentElement.scrollHeight", returnByValue=True)
        call("Emulation.setDeviceMetricsOverride", s, width=width, height=int(h["result"]["value"]),
             deviceScaleFactor=1, mobile=False)
        png = call("Page.captureScreenshot", s, format="png", captureBeyondViewport=True)["data"]
        Path(screenshot).parent.mkdir(parents=True, exist_ok=True)
        Path(screenshot).write_bytes(base64.b64decode(png))
    return {"images": images, "errors": errors, "title": title}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="open a page in headless Chromium: images loaded, console errors")
    ap.add_argument("page")
    ap.add_argument("--screenshot", help="save a PNG of the whole page")
    ns = ap.parse_args(argv)
    res = check_page(ns.page, ns.screenshot)
    print(json.dumps(res, indent=1))
    bad = [i for i in res["images"] if not (i["complete"] and i["width"] > 0)]
    return 1 if res["errors"] or bad else 0


if __name__ == "__main__":
    use_loopback_dds()
    sys.exit(main())
