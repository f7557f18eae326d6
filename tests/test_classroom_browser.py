"""A classroom in headless Chromium: two students join with the code and each drives only their
own sandbox, the teacher sees both on the dashboard and pushes a preset to all, and the
projector's page shows the chosen student's session with no inputs."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from _chromium import CHROMIUM, CHROMIUM_ARGS, require_playwright
from _net import free_port, wait_until

from hule_viz.presets import get_preset
from hule_viz.server.classroom import Classroom

pytestmark = pytest.mark.browser

playwright_sync = require_playwright()

VIEW = {"width": 900, "height": 640}
SLOW_MS = 180_000  # software WebGL on a loaded machine: a page may take a minute to build


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    from hule_viz.server.app import ServeApp

    room = Classroom(join_code="ABC234", audit_path=tmp_path_factory.mktemp("a") / "audit.jsonl")
    serve = ServeApp(
        "127.0.0.1", free_port(), free_port(), room=room, start_paused=True,
        runtime_kw={"process": False}, max_clients=4,
        viewer_kw={"zwidth_model": "paddle", "zwidth_workers": 1},
    )  # fmt: skip
    serve.start()
    yield serve
    serve.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with playwright_sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _student(browser: Any, join_url: str, name: str) -> Any:
    page = browser.new_context(viewport=VIEW).new_page()  # its own cookies
    page.goto(join_url)
    page.fill("#name", name)
    page.click("button[type=submit]")
    page.get_by_text("the teacher sees it on the dashboard").first.wait_for(timeout=SLOW_MS)
    return page


def _slider(page: Any, label: str) -> Any:
    lab = page.locator("label", has_text=label).first
    lab.wait_for(timeout=SLOW_MS)
    return page.locator(f'[id="{lab.get_attribute("for")}"] [role="slider"]')


def test_a_teacher_two_students_and_the_projector(app: Any, browser: Any) -> None:
    room, clients = app.room, app.clients
    a = _student(browser, room.urls["join_url"], "Ada")
    b = _student(browser, room.urls["join_url"], "Bob")
    by_name = {p.name: p.sid for p in room.students()}
    sid_a, sid_b = by_name["Ada"], by_name["Bob"]
    assert sid_a != sid_b
    # each page names its own sandbox only
    assert a.get_by_text(sid_a, exact=True).count() == 1
    assert a.get_by_text(sid_b, exact=True).count() == 0
    assert b.get_by_text(sid_b, exact=True).count() == 1
    rt_a, rt_b = clients.get(sid_a), clients.get(sid_b)
    k0 = rt_a.state()["params"]["k_e"]
    thumb = _slider(a, "k_e [N/m]")
    thumb.focus()
    a.keyboard.press("ArrowRight")  # one slider step: 50 N/m, on Ada's sandbox alone
    assert wait_until(lambda: rt_a.state()["params"]["k_e"] == pytest.approx(k0 + 50.0), 60)
    assert rt_b.state()["params"]["k_e"] == k0

    # the teacher's dashboard: both students; a preset pushed to all reaches both
    t = browser.new_context(viewport=VIEW).new_page()
    t.goto(room.urls["teacher_url"])
    t.wait_for_function("document.querySelectorAll('tr.row').length == 2", timeout=SLOW_MS)
    names = t.locator("tr.row td:first-child").all_inner_texts()
    assert names == ["Ada", "Bob"]
    assert t.locator("#code").inner_text() == "ABC234"
    preset = get_preset("virtual_damping")
    t.select_option("#preset", "virtual_damping")
    t.click("#push")
    t.get_by_text("applied to 2").wait_for(timeout=SLOW_MS)
    for rt in (rt_a, rt_b):
        params = rt.state()["params"]
        assert all(params[k] == v for k, v in preset["params"].items() if k in ("k_e", "b_e"))
    # a click on Ada's row puts her on the projector; its page shows her session, no inputs
    for page in (a, b):  # the students' pages are done: their rendering off the machine
        page.context.close()
    t.locator("tr.row", has_text="Ada").click()
    assert wait_until(lambda: room.projected == sid_a, 30)
    pj = browser.new_context(viewport=VIEW).new_page()
    pj.goto(room.urls["projector_url"])
    try:
        pj.get_by_text(f"Projector: Ada ({sid_a})").wait_for(timeout=SLOW_MS)
    except Exception:
        print("PROJECTOR PAGE:", pj.url, pj.inner_text("body")[:600])
        raise
    pj.get_by_text("contact force f_c [N]").first.wait_for(timeout=SLOW_MS)
    visible = pj.locator("input:visible, [role=slider]:visible, .mantine-Button-root:visible")
    assert visible.count() == 0
    for page in (t, pj):
        page.context.close()


TABLET = {"width": 820, "height": 1180}  # a tablet in portrait [CSS px]
ARROW_X = (255, 32, 96)  # the drag handle's x arrow (the transform gizmo's axis colour)


def test_a_tablet_in_portrait_gives_the_scene_half_the_screen_and_touch_drives_it(
    app: Any, browser: Any
) -> None:
    import io

    import numpy as np
    from PIL import Image

    room, clients = app.room, app.clients
    ctx = browser.new_context(viewport=TABLET, has_touch=True)
    page = ctx.new_page()
    page.goto(room.urls["join_url"])
    page.fill("#name", "Tab")
    page.click("button[type=submit]")
    page.get_by_text("the teacher sees it on the dashboard").first.wait_for(timeout=SLOW_MS)
    rt = clients.get(next(p.sid for p in room.students() if p.name == "Tab"))
    canvas = page.locator("canvas").first

    def share() -> float:
        box = canvas.bounding_box() or {"width": 0.0, "height": 0.0}
        return float(box["width"] * box["height"]) / (TABLET["width"] * TABLET["height"])

    # two columns would leave the scene ~15 % of the screen: the panels stack in one column
    assert wait_until(lambda: share() >= 0.5, 60), share()
    # a tap on a slider's track sets it (k_e: a tap at 80 % of the track)
    k0 = rt.state()["params"]["k_e"]
    track = page.locator(
        f'[id="{page.locator("label", has_text="k_e [N/m]").first.get_attribute("for")}"]'
    )
    track.scroll_into_view_if_needed()
    box = track.bounding_box()
    page.touchscreen.tap(box["x"] + 0.8 * box["width"], box["y"] + box["height"] / 2)
    assert wait_until(lambda: rt.state()["params"]["k_e"] > k0 + 1000.0, 60), k0
    # a finger drags the hand target's x arrow: the target moves along +x
    page.get_by_text("Person's hand").first.tap()
    page.get_by_text("Hand pulls toward the red target").first.tap()
    assert wait_until(lambda: rt.state()["hand_target"] is not None, 60)
    x0 = float(rt.state()["hand_target"][0])
    page.wait_for_timeout(2000)  # the gizmo drawn
    img = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)
    cbox = canvas.bounding_box()
    ys, xs = np.nonzero(np.abs(img - np.array(ARROW_X)).sum(axis=2) < 40)
    inside = xs < cbox["x"] + cbox["width"]
    xs, ys = xs[inside], ys[inside]
    assert xs.size > 50, "the x arrow is not on the screen"
    i = np.argsort(xs)[int(xs.size * 0.85)]  # near the arrow's head, clear of the plane handle
    sx, sy = float(xs[i]), float(ys[i])
    cdp = ctx.new_cdp_session(page)

    def touch(kind: str, x: float = 0.0, y: float = 0.0) -> None:
        pts = [] if kind == "touchEnd" else [{"x": x, "y": y, "id": 1}]
        cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": pts})

    touch("touchStart", sx, sy)
    for k in range(1, 11):
        touch("touchMove", sx + 6.0 * k, sy + 1.3 * k)
        page.wait_for_timeout(50)
    touch("touchEnd")
    assert wait_until(lambda: float(rt.state()["hand_target"][0]) > x0 + 0.01, 60), x0
    ctx.close()
