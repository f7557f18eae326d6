"""How the browser tests and benchmarks/realtime.py launch Debian's Chromium headless.

The network flags keep Chromium from calling home (the test machines have no network).
"""

from __future__ import annotations

import os
import shutil

CHROMIUM = os.environ.get("CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
"""The system Chromium (Playwright drives it; set CHROMIUM to use another binary)."""
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
