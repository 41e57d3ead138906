"""Headless Chromium for the site: where it is, how it starts here, and a screenshot of a page.

Chromium comes from the system (Debian's ``chromium`` package: ``make
browser``); nothing is downloaded. It starts with no network chatter of its
own (background networking, component updates, sync and QUIC off) and a
fresh profile; as root it needs ``--no-sandbox``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from ...errors import UserError

#: Names the browser goes by, tried in order on PATH (``GROUNDMAP_CHROMIUM`` names one directly).
NAMES = ("chromium", "chromium-browser", "google-chrome")
FLAGS = ["--headless", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--hide-scrollbars", "--mute-audio"]


def find_chromium() -> str | None:
    """The Chromium executable, or None when none is installed."""
    named = os.environ.get("GROUNDMAP_CHROMIUM")
    if named:
        return named if shutil.which(named) else None
    return next((found for found in map(shutil.which, NAMES) if found), None)


def flags(profile: Path) -> list[str]:
    """The command-line flags for a headless run with the fresh profile folder ``profile``."""
    root = hasattr(os, "geteuid") and os.geteuid() == 0
    return [*FLAGS, *(["--no-sandbox"] if root else []), f"--user-data-dir={profile}"]


def screenshot(page: Path, png: Path, *, width: int = 1280, height: int = 1600, wait_ms: int = 8000) -> Path:
    """Save a PNG of ``page`` (an HTML file) as Chromium draws it, after ``wait_ms`` of page time for
    its plots.

    Raises
    ------
    UserError
        No Chromium installed (``make browser`` installs it), or it failed.
    """
    browser = find_chromium()
    if browser is None:
        raise UserError("--screenshot: no Chromium found (chromium on PATH, or GROUNDMAP_CHROMIUM); "
                        "install it with `make browser`")
    png.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="groundmap-chromium-") as profile:
        command = [browser, *flags(Path(profile)), f"--window-size={width},{height}",
                   f"--virtual-time-budget={wait_ms}", f"--screenshot={png.resolve()}", page.resolve().as_uri()]
        done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    if done.returncode != 0 or not png.exists():
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise UserError(f"--screenshot: {browser} failed (exit status {done.returncode}): {last}")
    return png
