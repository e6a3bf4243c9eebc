"""Headless Chromium for the report's browser check (tests/cosim/test_report.py) and the README's
screenshot (studies/report_screenshot.py): find a browser, render a page into a PNG."""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def browser() -> str | None:
    """The first Chromium-like browser on PATH, or None."""
    return next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)


def screenshot(html: Path, png: Path, width: int, height: int, timeout: float = 90) -> subprocess.CompletedProcess:
    """The page rendered by headless Chromium into a PNG of width x height pixels."""
    exe = browser()
    if exe is None:
        raise FileNotFoundError(f"no browser found (looked for {', '.join(BROWSERS)}); apt-get install chromium")
    args = [exe, "--headless", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
            f"--screenshot={png}", f"--window-size={width},{height}", Path(html).resolve().as_uri()]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        args.insert(1, "--no-sandbox")     # Chromium refuses to run as root with its sandbox
    home = tempfile.mkdtemp(prefix="chromium-home-")     # its profile and caches, removed afterwards
    args.insert(1, f"--user-data-dir={home}")
    try:
        return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=dict(os.environ, HOME=home))
    finally:
        shutil.rmtree(home, ignore_errors=True)
