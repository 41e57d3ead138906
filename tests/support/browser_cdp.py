"""Open a page in headless Chromium over the DevTools protocol and report what a reader would meet.

Chromium is started with the site's own flags (:mod:`groundmap.bench.report._chromium`) and
``--remote-debugging-port=0``; the port it picked is read from the profile's
``DevToolsActivePort``. :meth:`Browser.visit` loads a ``file://`` page, waits
until every plot has drawn (or a deadline), and returns the console errors,
exceptions and failed loads, the links, the pictures and the plots.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import subprocess
import tempfile
import time
from pathlib import Path

import websockets

from groundmap.bench.report._chromium import find_chromium, flags

#: What the page is asked once loaded: its links, pictures and plots (a plot is drawn when its
#: div holds a canvas or an SVG with marks).
PROBE = """JSON.stringify({
  links: Array.from(document.querySelectorAll('a[href]'), a => a.href),
  images: Array.from(document.images, i => ({src: i.src, ok: i.complete && i.naturalWidth > 0})),
  plots: Array.from(document.querySelectorAll('.plot'), d => ({
    id: d.id, marks: d.querySelectorAll('svg .mark-line path, svg .mark-rect path, svg .mark-symbol path, '
      + 'svg .mark-rule line, svg .mark-text text').length + d.querySelectorAll('canvas').length}))
})"""
WAIT_PLOTS = """Array.from(document.querySelectorAll('.plot')).every(d => d.querySelector('svg, canvas'))
  && Array.from(document.images).every(i => i.complete)"""


class Browser:
    """One headless Chromium, driven over its DevTools websocket (use as an async context manager)."""

    def __init__(self):
        self._ids = itertools.count(1)
        self._profile = tempfile.TemporaryDirectory(prefix="groundmap-cdp-")
        self.process = None
        self.socket = None

    async def __aenter__(self) -> "Browser":
        profile = Path(self._profile.name)
        self.process = subprocess.Popen([find_chromium(), *flags(profile), "--remote-debugging-port=0",
                                         "--window-size=1280,1600", "about:blank"],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file, deadline = profile / "DevToolsActivePort", time.monotonic() + 30
        while not (port_file.exists() and len(port_file.read_text().split()) == 2):
            if time.monotonic() > deadline or self.process.poll() is not None:
                raise RuntimeError("Chromium did not open its DevTools port")
            await asyncio.sleep(0.1)
        port, path = port_file.read_text().split()
        self.socket = await websockets.connect(f"ws://127.0.0.1:{port}{path}", max_size=2 ** 26)
        return self

    async def __aexit__(self, *exc) -> None:
        if self.socket is not None:
            await self.socket.close()
        self.process.terminate()
        self.process.wait(timeout=20)
        self._profile.cleanup()

    async def call(self, method: str, params: dict | None = None, session: str | None = None,
                   events: list | None = None) -> dict:
        """Send one command; keep every event that arrives meanwhile in ``events``."""
        ident = next(self._ids)
        message = {"id": ident, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        await self.socket.send(json.dumps(message))
        while True:
            reply = json.loads(await asyncio.wait_for(self.socket.recv(), 60))
            if reply.get("id") == ident:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            if events is not None and "method" in reply:
                events.append(reply)

    async def visit(self, page: Path, *, screenshot: Path | None = None, script: str | None = None,
                    timeout_s: float = 60) -> dict:
        """Load ``page`` in a new tab; return ``{"errors", "links", "images", "plots"}`` and, with
        ``script`` (a JavaScript expression run once the page is drawn), its value as ``"script"``."""
        events = []
        target = (await self.call("Target.createTarget", {"url": "about:blank"}))["targetId"]
        session = (await self.call("Target.attachToTarget", {"targetId": target, "flatten": True}))["sessionId"]
        for domain in ("Runtime.enable", "Log.enable", "Page.enable"):
            await self.call(domain, session=session, events=events)
        await self.call("Page.navigate", {"url": page.resolve().as_uri()}, session, events)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            done = await self.call("Runtime.evaluate", {"expression": WAIT_PLOTS, "returnByValue": True},
                                   session, events)
            if done["result"].get("value") and any(e["method"] == "Page.loadEventFired" for e in events):
                break
            await asyncio.sleep(0.25)
        await asyncio.sleep(0.5)   # a last redraw, and any late error
        probe = await self.call("Runtime.evaluate", {"expression": PROBE, "returnByValue": True}, session, events)
        ran = None
        if script is not None:
            ran = (await self.call("Runtime.evaluate", {"expression": script, "returnByValue": True}, session,
                                   events))["result"].get("value")
        if screenshot is not None:
            shot = await self.call("Page.captureScreenshot", {"format": "png"}, session, events)
            import base64

            screenshot.write_bytes(base64.b64decode(shot["data"]))
        await self.call("Target.closeTarget", {"targetId": target}, events=events)
        return {"errors": page_errors(events), "script": ran, **json.loads(probe["result"]["value"])}


def page_errors(events: list[dict]) -> list[str]:
    """Console errors, uncaught exceptions and failed loads among the DevTools ``events``."""
    errors = []
    for event in events:
        method, params = event["method"], event.get("params", {})
        if method == "Runtime.exceptionThrown":
            details = params["exceptionDetails"]
            errors.append(details.get("exception", {}).get("description") or details.get("text", "exception"))
        elif method == "Runtime.consoleAPICalled" and params.get("type") == "error":
            errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", [])))
        elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
            errors.append(f"{params['entry'].get('text')} {params['entry'].get('url', '')}".strip())
    return errors


def visit_pages(pages: list[Path], screenshot: Path | None = None,
                scripts: dict[Path, str] | None = None) -> dict[Path, dict]:
    """Visit each page in one browser (the first one's screenshot to ``screenshot``; ``scripts``: a
    JavaScript expression to run on a page once it is drawn)."""
    async def run():
        async with Browser() as browser:
            return {page: await browser.visit(page, screenshot=screenshot if k == 0 else None,
                                              script=(scripts or {}).get(page))
                    for k, page in enumerate(pages)}
    return asyncio.run(run())
