"""The live page in headless Chromium: it loads, shows the controls, drives the shared session."""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _chromium import CHROMIUM, CHROMIUM_ARGS, require_playwright
from _net import free_port, wait_until

pytestmark = pytest.mark.browser

playwright_sync = require_playwright()


ZWIDTH_VALUES = {"damping": [0.0, 20.0], "mass": [0.0, 0.5]}
"""The Z-width button's grid in these tests: two values on the paddle (a point in seconds)."""


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    from hule_viz.server.app import ServeApp

    # a fresh Z-width cache: the button must compute, not read an earlier result
    old_cache = os.environ.get("HULE_VIZ_CACHE")
    os.environ["HULE_VIZ_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    # the defaults of `python app.py` (VDC when built), no API, paused until Play is pressed
    serve = ServeApp(
        "127.0.0.1",
        free_port(),
        None,
        start_paused=True,
        viewer_kw={"zwidth_model": "paddle", "zwidth_values": ZWIDTH_VALUES, "zwidth_workers": 1},
    )
    serve.start()
    yield serve
    serve.stop()
    if old_cache is None:
        os.environ.pop("HULE_VIZ_CACHE", None)
    else:
        os.environ["HULE_VIZ_CACHE"] = old_cache


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with playwright_sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(app: Any, browser: Any) -> Iterator[Any]:
    pg = _open(browser, app.url)
    yield pg
    pg.close()


def _open(browser: Any, url: str) -> Any:
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(url)
    page.wait_for_selector("canvas", timeout=30_000)
    page.wait_for_selector("text=Apply preset", timeout=30_000)
    return page


def _slider(page: Any, label: str) -> Any:
    """The thumb of the Viser slider labelled ``label``."""
    lab = page.locator("label", has_text=label).first
    lab.wait_for(timeout=30_000)
    return page.locator(f'[id="{lab.get_attribute("for")}"] [role="slider"]')


_FIND_SLIDERS = """
(labels) => labels.map((text) => {
  const lab = [...document.querySelectorAll("label")].find((l) => l.textContent.includes(text));
  if (!lab) return false;
  const root = document.getElementById(lab.getAttribute("for"));
  const thumb = root && root.querySelector('[role="slider"]');
  return !!thumb && thumb.getBoundingClientRect().width > 0;
})
"""


def test_page_controls_drive_the_session(app: Any, page: Any, tmp_path: Path) -> None:
    rt = app.runtime
    assert page.locator("canvas").count() >= 1
    labels = ["k_e [N/m]", "b_e [Ns/m]", "m_d [kg]", "K_d trans", "K_d rot", "B_d trans",
              "B_d rot"]  # fmt: skip
    found = page.evaluate(_FIND_SLIDERS, labels)
    assert all(found), dict(zip(labels, found, strict=True))

    # moving the k_e slider changes the session's k_e
    k0 = rt.state()["params"]["k_e"]
    thumb = _slider(page, "k_e [N/m]")
    thumb.focus()
    page.keyboard.press("ArrowRight")  # one slider step: 50 N/m
    assert wait_until(lambda: rt.state()["params"]["k_e"] == pytest.approx(k0 + 50.0))

    # play advances simulated time
    assert rt.state()["paused"] and rt.state()["t"] == 0.0
    page.get_by_role("button", name="Play").click()
    assert wait_until(lambda: rt.state()["t"] > 0.3)
    assert not rt.state()["paused"]
    page.get_by_role("button", name="Pause").click()
    assert wait_until(lambda: rt.state()["paused"])

    page.wait_for_timeout(500)
    shot = tmp_path / "page.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 20_000


def test_two_browsers_share_one_session(app: Any, page: Any, browser: Any) -> None:
    rt = app.runtime
    a, b = page, _open(browser, app.url)
    try:
        b_thumb = _slider(b, "b_e [Ns/m]")
        before = float(b_thumb.get_attribute("aria-valuenow"))
        a_thumb = _slider(a, "b_e [Ns/m]")
        a_thumb.focus()
        for _ in range(6):
            a.keyboard.press("ArrowRight")
        target = before + 6 * 0.5
        assert wait_until(lambda: rt.state()["params"]["b_e"] == pytest.approx(target))
        # the other page's slider follows
        assert wait_until(
            lambda: float(b_thumb.get_attribute("aria-valuenow")) == pytest.approx(target)
        )
        # a change made by another route (the API would do this) shows in both pages
        rt.submit("set_params", m_d=0.42).result(5)
        for page in (a, b):
            thumb = _slider(page, "m_d [kg]")
            assert wait_until(lambda t=thumb: float(t.get_attribute("aria-valuenow")) == 0.42)
    finally:
        b.close()


def test_a_preset_sets_all_sliders_at_once(app: Any, page: Any) -> None:
    from hule_viz.server.viewer import load_presets

    rt = app.runtime
    preset = next(p for p in load_presets() if p["id"] == "unstable_wall")
    lab = page.locator("label", has_text="Preset").first
    page.locator(f'[id="{lab.get_attribute("for")}"]').click()
    page.get_by_role("option", name=preset["name"], exact=True).click()
    # the preset's own text shows (its first words, as the page renders its markdown)
    assert wait_until(lambda: app.viewer.preset_panel.md_preset.content == preset["explain"])
    snippet = " ".join(preset["explain"].replace("*", "").split()[:4])
    page.get_by_text(snippet).first.wait_for(timeout=20_000)
    page.get_by_role("button", name="Apply preset").click()
    want = preset["params"]
    assert wait_until(lambda: rt.state()["params"]["k_e"] == want["k_e"])
    st = rt.state()
    assert st["plant"] == preset.get("plant", "ideal")  # on the plant the preset names
    got = st["params"]
    for key, value in want.items():
        assert got[key] == (value if isinstance(value, str) else pytest.approx(value)), key
    thumb = _slider(page, "k_e [N/m]")
    assert wait_until(lambda: float(thumb.get_attribute("aria-valuenow")) == want["k_e"])
    assert wait_until(lambda: not rt.state()["paused"])  # a preset restarts and plays
    rt.submit("pause").result(5)


def test_zwidth_button_shows_real_progress_points_and_cancels(app: Any, page: Any) -> None:
    rt, panel = app.runtime, app.viewer.zwidth
    rt.submit("set_params", element="damping", b_e=10.0).result(5)
    page.get_by_role("tab", name="Z-width").click()
    page.get_by_role("button", name="Compute this Z-width map").click()
    assert wait_until(lambda: panel.sweep is not None and panel.sweep.job is not None, 10.0)
    job = panel.sweep.job
    assert job.params["values"] == ZWIDTH_VALUES["damping"] and job.params["model"] == "paddle"
    # the sweep's own fraction (after each trial), shown by the page's progress bar
    bar = page.locator('[role="progressbar"]').first
    assert wait_until(lambda: job.progress > 0.0, 60.0)
    assert wait_until(lambda: float(bar.get_attribute("aria-valuenow") or 0.0) > 0.0, 20.0)
    # coarse to fine: each value's bracket within 10 %, drawn as a band as it arrives
    page.get_by_text(re.compile(r"[12] of 2 values within 10 %")).wait_for(timeout=90_000)
    value, lo, hi = panel.sweep.known()[0]  # value 0 starts the chain
    assert value == ZWIDTH_VALUES["damping"][0] and 0.0 < lo <= hi <= 1.1 * lo * (1.0 + 1e-9)
    xs, ys, _stem, top = (np.asarray(a) for a in panel.plot.data)
    i = list(xs).index(value)
    assert 0.0 < ys[i] <= top[i] <= 1.1 * ys[i] * (1.0 + 1e-9)  # the curve and its band
    assert job.progress < 1.0 and job.status == "running"
    page.get_by_role("button", name="Cancel the computation").click()
    done = page.get_by_text(re.compile(r"Computation cancelled after [012] values"))
    done.wait_for(timeout=60_000)
    assert job.status == "cancelled" and job.result is not None  # the partial result
    n = int(re.search(r"after (\d) values", done.inner_text()).group(1))  # type: ignore[union-attr]
    assert len(job.result["points"]) == n < 3  # the values refined to 2 % before the cancel
    bands = {b["value"]: b for b in job.result["bands"]}
    assert bands[value]["lo"] > 0.0 and bands[value]["resolution"] in (0.1, 0.02)
    assert page.get_by_role("button", name="Compute this Z-width map").is_enabled()


def test_subsystems_traces_and_lessons_in_the_browser(app: Any, page: Any, tmp_path: Path) -> None:
    rt = app.runtime
    rt.submit("set_params", scenario="wall", controller="vdc").result(5)
    rt.submit("reset").result(5)
    rt.submit("run_for", duration=2.5).result(60)  # into the wall, paused
    page.get_by_role("tab", name="Subsystems").click()
    page.get_by_text("p_B7").first.wait_for(timeout=20_000)
    page.get_by_text("full bar =").first.wait_for(timeout=20_000)
    page.get_by_text("the largest flow crosses the cut driving link").first.wait_for(timeout=20_000)
    page.get_by_text("Link masses, estimate and truth").first.wait_for(timeout=20_000)

    # traces: a 2 s window, frozen, the visible window downloaded as CSV
    page.get_by_role("tab", name="Traces").click()
    lab = page.locator("label", has_text="Window").first
    page.locator(f'[id="{lab.get_attribute("for")}"]').click()
    page.get_by_role("option", name="2 s", exact=True).click()
    assert wait_until(lambda: app.viewer.plots.window_s == 2.0)
    page.get_by_role("button", name="Freeze", exact=True).click()
    page.get_by_text("Frozen at t =").first.wait_for(timeout=20_000)
    with page.expect_download(timeout=30_000) as dl:
        page.get_by_role("button", name="CSV", exact=True).click()
    path = tmp_path / "window.csv"
    dl.value.save_as(str(path))
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == rt.columns
    assert len(lines) - 1 == pytest.approx(2.0 / rt.T, abs=2)  # every step of the 2 s window
    page.get_by_role("button", name="Resume", exact=True).click()
    page.get_by_text("Live: the plots follow the session.").first.wait_for(timeout=20_000)

    # lessons: the course in order, the answer on request
    from hule_viz.lessons import load_lessons

    course = load_lessons()
    page.get_by_role("tab", name="Lessons").click()
    page.get_by_text(f"Lesson 1 of {len(course)}: {course[0]['title']}").wait_for(timeout=20_000)
    page.get_by_role("button", name="Next", exact=True).click()
    page.get_by_text(f"Lesson 2 of {len(course)}: {course[1]['title']}").wait_for(timeout=20_000)
    page.get_by_text("Show the answer").click()
    snippet = " ".join(course[1]["answer"].split()[:5])
    page.get_by_text(snippet).first.wait_for(timeout=20_000)
    page.get_by_role("button", name="Previous", exact=True).click()
    page.get_by_text(f"Lesson 1 of {len(course)}").wait_for(timeout=20_000)
    page.get_by_role("tab", name="Traces").click()
