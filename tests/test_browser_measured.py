"""The page a new user sees on ``python app.py`` (the able plant), in headless Chromium: what it
shows is what the device measures, and it never contradicts itself.

"Unstable wall" draws the measured energy below zero before the safety cut, the light names the
cut, the replay button replays it at 0.05x, the Z-width tab quotes the able map, a paddle lesson
applies live, and -5 typed into k_e goes back to the session's value.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _chromium import CHROMIUM, CHROMIUM_ARGS, require_playwright
from _net import free_port, wait_until

pytestmark = pytest.mark.browser

playwright_sync = require_playwright()


@pytest.fixture(scope="module")
def app() -> Iterator[Any]:
    from hule_viz.config import SessionConfig, apply_params
    from hule_viz.server.app import ServeApp
    from hule_viz.session import Session

    cfg = apply_params(SessionConfig(), {"plant": "able"})  # python app.py's device
    serve = ServeApp(
        "127.0.0.1", free_port(), None, session=Session(cfg, live=True), start_paused=True
    )
    serve.start()
    yield serve
    serve.stop()


@pytest.fixture(scope="module")
def page(app: Any) -> Iterator[Any]:
    with playwright_sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        pg = b.new_page(viewport={"width": 1280, "height": 800})
        pg.goto(app.url)
        pg.wait_for_selector("canvas", timeout=180_000)
        pg.wait_for_selector("text=Apply preset", timeout=180_000)
        yield pg
        b.close()


def _choose(page: Any, label: str, option: str) -> None:
    lab = page.locator("label", has_text=label).first
    page.locator(f'[id="{lab.get_attribute("for")}"]').click()
    page.get_by_role("option", name=option, exact=True).click()


def test_unstable_wall_measured_energy_cut_and_replay(app: Any, page: Any, tmp_path: Path) -> None:
    from hule_viz.server.viewer import load_presets

    rt = app.runtime
    assert rt.state()["plant"] == "able"  # python app.py's default device
    preset = next(p for p in load_presets() if p["id"] == "unstable_wall")
    _choose(page, "Preset", preset["name"])
    page.get_by_role("button", name="Apply preset").click()
    assert wait_until(lambda: rt.state()["safety_cut"] is not None, 120.0)
    cut = rt.state()["safety_cut"]
    # the light names the cut, on the page
    light = page.locator("#hule-light")
    light.wait_for(timeout=30_000)
    assert wait_until(lambda: "safety cut at t = " in light.inner_text(), 30.0)
    assert cut["reason"].split(" ")[0] in light.inner_text()
    assert "measured" in page.locator("#hule-light-energy").inner_text()
    # the energy plot: E_meas below zero before the cut, the port energy E_c above
    plots = app.viewer.plots
    t, e_meas, e_c = (np.asarray(a) for a in plots.plot_E.data[:3])
    before = t <= cut["t"]
    assert before.any() and e_meas[before].min() < 0.0, e_meas[before].min()
    assert e_c[before].min() >= -rt.state()["eps"] * 1e3
    page.wait_for_timeout(500)
    page.screenshot(path=str(tmp_path / "cut.png"))
    # the replay button appears after the cut and replays it at 0.05x
    rp = app.viewer.replay
    button = page.get_by_role("button", name="Replay the last 2 s at 0.05x")
    button.wait_for(timeout=30_000)
    button.click()
    assert wait_until(lambda: rp.active and rp.playing, 30.0)
    assert rp.speed == pytest.approx(0.05)
    snap0, _ = rp.current()
    page.wait_for_timeout(1000)
    snap1, _ = rp.current()
    assert 0.0 < snap1.t - snap0.t < 0.2  # simulated time at a twentieth of the wall clock
    page.get_by_role("button", name="Back to live").click()
    assert wait_until(lambda: rp.current() is None, 20.0)


def test_zwidth_tab_quotes_the_able_map(app: Any, page: Any) -> None:
    rt = app.runtime
    rt.submit("set_params", element="mass", m_d=0.14, k_e=3000.0).result(10)
    page.get_by_role("tab", name="Z-width").click()
    text = page.get_by_text("Z-width map of hule7 on the able plant").first
    text.wait_for(timeout=60_000)
    assert "ideal" not in text.inner_text()


def test_k_e_minus_5_goes_back_to_the_sessions_value(app: Any, page: Any) -> None:
    rt = app.runtime
    k_e = rt.state()["params"]["k_e"]
    lab = page.locator("label", has_text="k_e [N/m]").first
    slider = page.locator(f'[id="{lab.get_attribute("for")}"]')
    box = slider.locator("xpath=..").locator('input[inputmode="decimal"]').first  # its number box
    box.click()
    box.fill("-5")
    box.press("Enter")
    page.get_by_text("Not applied").first.wait_for(timeout=30_000)
    assert wait_until(lambda: float(box.input_value()) == pytest.approx(k_e), 30.0)
    assert rt.state()["params"]["k_e"] == k_e


def test_a_paddle_lesson_applies_live(app: Any, page: Any) -> None:
    rt = app.runtime
    page.get_by_role("tab", name="Lessons").click()
    page.get_by_text("The sampled wall leaks energy").first.wait_for(timeout=30_000)
    page.get_by_role("button", name="Apply the lesson").click()
    assert wait_until(lambda: rt.state()["model"] == "paddle", 60.0)
    assert rt.state()["params"]["k_e"] == pytest.approx(1000.0)
