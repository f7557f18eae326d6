"""Start the hule_viz demo: the controlled exoskeleton in real time, in the browser.

    python app.py            # same as `hule-viz serve`: http://127.0.0.1:8080 (API on :8000)

Extra arguments are passed to `hule-viz serve` (for example `--port 8081`).
"""

from __future__ import annotations

import sys

from hule_viz.cli import main

if __name__ == "__main__":
    sys.exit(main(["serve", *sys.argv[1:]]))
