"""Start the hule_viz demo: the controlled exoskeleton in real time, in the browser.

    python app.py            # hule-viz serve --plant able: http://127.0.0.1:8080 (API on :8000)
    python app.py --classroom --host 0.0.0.0   # a class on the LAN: join code, teacher's URL

The demo runs the ABLE-like device (``--plant able``: loop delay, current-loop lag, compliant
transmissions, friction, soft cuffs; docs/device.md), on which the paper's phenomena appear;
the classroom preset "a perfect device" switches to the ideal plant. Extra arguments are passed
to ``hule-viz serve`` (for example ``--port 8081`` or ``--plant ideal``).
"""

from __future__ import annotations

import sys

from hule_viz.cli import main


def demo_argv(args: list[str]) -> list[str]:
    """``hule-viz serve`` arguments of the demo: the able plant unless ``--plant`` is given."""
    given = any(a == "--plant" or a.startswith("--plant=") for a in args)
    return ["serve", *([] if given else ["--plant", "able"]), *args]


if __name__ == "__main__":
    sys.exit(main(demo_argv(sys.argv[1:])))
