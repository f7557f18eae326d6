"""The energy plot with both energies, in headless Chromium: the preset "Unstable wall" (the
bare 2500 N/m wall on the ABLE-like device, ``python app.py``'s) run to its safety cut.

    python benchmarks/energy_screenshot.py --out docs/screenshot_energy.png

Serves the page as ``python app.py`` does (the able plant), applies the preset (the preset
panel's own apply),
waits for the light's safety cut, freezes the traces on the 2 s window and photographs the
Traces tab and the status readout. Prints (``--json``: one JSON object) the light's text, the
cut's time and reason, and the lowest measured (E_meas) and port (E_c) energies of the frozen
window [mJ], read from the same trace rows the plot draws.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the project's Chromium launch (tests/_chromium.py)

PRESET = "Unstable wall"


def _wait(pred: Any, timeout: float, what: str) -> None:
    t0 = time.perf_counter()
    while not pred():
        if time.perf_counter() - t0 > timeout:
            raise TimeoutError(what)
        time.sleep(0.05)


def run(out: Path, timeout: float) -> dict[str, Any]:
    from _chromium import CHROMIUM, CHROMIUM_ARGS
    from _net import free_port
    from playwright.sync_api import sync_playwright

    from hule_viz.config import SessionConfig
    from hule_viz.plant_config import make_plant_config
    from hule_viz.server.app import ServeApp
    from hule_viz.session import Session

    cfg = SessionConfig()
    cfg.plant = make_plant_config("able")
    app = ServeApp(
        "127.0.0.1", free_port(), None, session=Session(cfg.validate(), live=True),
        start_paused=True, viewer_kw={"zwidth_workers": 1},
    )  # fmt: skip
    app.start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(app.url)
            page.wait_for_selector("text=Apply preset", timeout=90_000)
            rt, viewer = app.runtime, app.viewer
            preset = next(pr for pr in viewer.presets if pr["name"].startswith(PRESET))
            panel = viewer.preset_panel
            panel.dd_preset.value = preset["name"]
            panel._show()
            panel.apply(None)  # what the page's "Apply preset" button does
            _wait(lambda: rt.published.get("safety_cut") is not None, timeout, "no safety cut")
            cut = dict(rt.published["safety_cut"])
            t_cut = float(cut["t"])
            _wait(lambda: rt.published["t"] > t_cut + 0.3, 30.0, "the session stopped")
            rt.submit("pause").result(10)
            page.get_by_role("tab", name="Traces").click(timeout=90_000)  # the first tab
            plots = viewer.plots
            plots.set_window(2.0)
            plots.dd_window.value = "2 s"
            page.wait_for_timeout(1500)
            plots.freeze(True)
            cols, rows = plots.visible_window()
            plots._draw(*plots._visible(plots._frozen_full))  # the frozen window, drawn now
            page.wait_for_timeout(2500)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
            browser.close()
        before = rows[:, cols.index("t")] <= t_cut
        meas = "E_meas" if "E_meas" in cols else "E_hat"
        light = rt.published.get("light", {})
        return {
            "png": str(out),
            "light": light.get("text"),
            "light_energy": light.get("energy"),
            "safety_cut": cut,
            "E_meas_min_before_cut_mJ": float(rows[before, cols.index(meas)].min() * 1e3),
            "E_c_min_before_cut_mJ": float(rows[before, cols.index("E_c")].min() * 1e3),
            "title": plots.plot_E.title,
            "legend": [s["label"] for s in plots.plot_E.series[1:]],
        }
    finally:
        app.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "screenshot_energy.png")
    ap.add_argument("--timeout", type=float, default=120.0, help="wait for the cut [s]")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = run(args.out, args.timeout)
    if args.json:
        print(json.dumps(res))
        return
    for k, v in res.items():
        print(f"{k}: {v}")


if __name__ == "__main__":
    main()
