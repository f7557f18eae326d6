"""A student's page on a portrait tablet (820 x 1180) and a Chromebook (1366 x 768), in headless
Chromium: screenshots for docs/ and the share of the screen the 3D scene gets.

    python benchmarks/student_screens.py --out docs/

Serves a classroom (``hule-viz serve --classroom``'s app, on loopback), joins one student per
screen with the join page, waits for the page and photographs it. Prints one line per screen
(``--json``: one JSON object): the viewport, the scene's size [CSS px] and its share of the
screen, and the layout (one column or two).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the project's Chromium launch (tests/_chromium.py)

SCREENS = {
    "tablet": {"width": 820, "height": 1180, "touch": True},
    "chromebook": {"width": 1366, "height": 768, "touch": False},
}


def run(out: Path) -> dict[str, Any]:
    from _chromium import CHROMIUM, CHROMIUM_ARGS
    from _net import free_port
    from playwright.sync_api import sync_playwright

    from hule_viz.server.app import ServeApp
    from hule_viz.server.classroom import Classroom

    audit = Path(tempfile.mkdtemp()) / "audit.jsonl"
    room = Classroom(join_code="ABC234", audit_path=audit)
    app = ServeApp(
        "127.0.0.1", free_port(), free_port(), room=room, start_paused=True,
        runtime_kw={"process": False}, max_clients=len(SCREENS),
        viewer_kw={"zwidth_workers": 1},
    )  # fmt: skip
    app.start()
    result: dict[str, Any] = {}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            for name, screen in SCREENS.items():
                w, h = screen["width"], screen["height"]
                ctx = browser.new_context(viewport={"width": w, "height": h},
                                          has_touch=bool(screen["touch"]))  # fmt: skip
                page = ctx.new_page()
                page.goto(room.urls["join_url"])
                page.fill("#name", name)
                page.click("button[type=submit]")
                page.get_by_text("the teacher sees it on the dashboard").first.wait_for(
                    timeout=180_000
                )
                canvas = page.locator("canvas").first
                page.wait_for_timeout(4000)  # the layout follows the first camera messages
                close = page.locator(".mantine-Notification-closeButton")
                if close.count():
                    close.first.click()
                box = canvas.bounding_box() or {"x": 0.0, "width": 0.0, "height": 0.0}
                out.mkdir(parents=True, exist_ok=True)
                shot = out / f"screenshot_{name}.png"
                page.screenshot(path=str(shot))
                result[name] = {
                    "viewport": [w, h],
                    "scene_px": [round(box["width"]), round(box["height"])],
                    "scene_share": round(box["width"] * box["height"] / (w * h), 3),
                    "layout": "two columns" if box["x"] > 0 else "one column",  # tabs left?
                    "file": str(shot),
                }
                ctx.close()
            browser.close()
    finally:
        app.stop()
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs", help="folder of the screenshots")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    res = run(args.out)
    if args.json:
        print(json.dumps(res))
    else:
        for name, r in res.items():
            w, h = r["viewport"]
            sw, sh = r["scene_px"]
            print(f"{name} {w}x{h}: scene {sw}x{sh} px = {100 * r['scene_share']:.0f} % of the "
                  f"screen, {r['layout']}; {r['file']}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
