"""The Subsystems panel, the trace window controls and exports, and the Lessons tab, without a
browser: a VDC session stepped by a thread runtime, the page built on a Viser server."""

from __future__ import annotations

import io
from collections.abc import Iterator

import numpy as np
import pytest
from _net import wait_until
from _viewer import Event, live_viewer

from hule_viz.config import SessionConfig
from hule_viz.lessons import lesson_setup, load_lessons
from hule_viz.params import live_params
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer import LiveViewer
from hule_viz.server.viewer.plots import trace_csv, trace_png
from hule_viz.server.viewer.subsystems import diverging, flow_sentence, nice_scale
from hule_viz.session import Session


@pytest.fixture(scope="module")
def viewer() -> Iterator[LiveViewer]:
    with live_viewer(start=False) as v:
        yield v


def _run(rt: LiveRuntime, seconds: float) -> None:
    rt.submit("run_for", duration=seconds).result(120)


def test_colour_map_and_scale() -> None:
    assert diverging(0.0) == (225, 225, 225)
    r, _, b = diverging(1.0)
    assert r > b  # red for a positive flow
    r, _, b = diverging(-1.0)
    assert b > r  # blue for a negative one
    assert diverging(3.0) == diverging(1.0)  # clipped
    assert [nice_scale(v) for v in (0.0, 0.013, 0.3, 0.31, 4.0, 7.0)] == [
        0.01, 0.02, 0.5, 0.5, 5.0, 10.0,
    ]  # fmt: skip


def test_subsystems_panel_shows_the_recorded_flows_and_tints_the_links(
    viewer: LiveViewer,
) -> None:
    rt, panel = viewer.rt, viewer.subsystems
    rt.submit("reset").result(10)
    _run(rt, 2.5)  # into contact with the wall
    panel.update()
    cols, rows = rt.trace_window(0.1)
    ix = {c: i for i, c in enumerate(cols)}
    flows = rows[:, [ix[f"vpf_{i}"] for i in range(1, 8)]].mean(axis=0)
    assert np.abs(flows).max() > 0.0
    k = int(np.argmax(np.abs(flows)))
    # the bars are the ring's numbers: the value of each cut, the sentence names the largest
    for i, v in enumerate(flows):
        assert f"{v:+.4f} W" in panel.html_flows.content, i
    assert f"cut driving link {k + 1}" in panel.md_sentence.content
    assert "full bar =" in panel.html_flows.content
    # each link is tinted by its own flow at the stated scale
    scale = float(panel.html_flows.content.split("full bar = ")[1].split(" W")[0])
    mj = viewer.overlays.mj
    for i, v in enumerate(flows):
        gid = mj._body_geoms[f"link{i + 1}"][0]
        assert tuple(int(c) for c in mj.mesh_handles[gid].color) == diverging(v / scale)
    # the mass estimates beside the truth
    truth = rt.session.controller.true_masses()
    for m in truth:
        assert f"{m:.3f}" in panel.html_mass.content
    est = rows[-1, ix["m_hat_4"]]
    assert f"{est:.3f}" in panel.html_mass.content
    # the tint off gives the links their model colours back
    panel.cb_tint.value = False
    panel._untint()
    gid = mj._body_geoms["link4"][0]
    assert tuple(int(c) for c in mj.mesh_handles[gid].color) == mj._base_colour[gid]
    panel.cb_tint.value = True


def test_flow_sentence_names_the_largest_cut_and_the_tip() -> None:
    s = flow_sentence(np.array([0.0, 0.1, -0.3, 0.0]), 0.05, True)
    assert "In contact" in s and "link 3" in s and "-0.3000 W" in s and "+0.0500 W" in s


def test_subsystems_panel_says_it_is_vdcs_for_another_controller(viewer: LiveViewer) -> None:
    rt, panel = viewer.rt, viewer.subsystems
    rt.submit("set_params", controller="impedance").result(10)
    assert wait_until(lambda: rt.published["params"]["controller"] == "impedance")
    panel.update()
    assert "This panel is VDC's" in panel.html_flows.content
    rt.submit("set_params", controller="nabic").result(10)
    assert wait_until(lambda: rt.published["params"]["controller"] == "nabic")
    panel.update()
    # the live trace was laid out for VDC: NABIC's channels are not in it, and the page says so
    assert "nn_tau_1" not in rt.columns
    assert (
        "nn_tau_1" in panel.html_flows.content and "not recorded here" in panel.html_flows.content
    )
    rt.submit("set_params", controller="vdc").result(10)


def test_trace_window_freeze_and_export(viewer: LiveViewer) -> None:
    rt, plots = viewer.rt, viewer.plots
    rt.submit("reset").result(10)
    _run(rt, 3.0)
    plots.dd_window.value = "2 s"
    plots.set_window(2.0)
    assert plots.update() is not None
    t_last = float(plots.plot_f.data[0][-1])
    assert t_last > 2.9 and float(plots.plot_f.data[0][0]) >= t_last - 2.0 - 1e-9
    plots.freeze(True)
    frozen = np.array(plots.plot_f.data[0])
    _run(rt, 0.5)
    assert plots.update() is None  # frozen: the plots stay
    assert np.array_equal(np.array(plots.plot_f.data[0]), frozen)
    cols, rows = plots.visible_window()
    assert rows[-1, 0] == pytest.approx(t_last, abs=rt.T)  # the window on screen, every step
    assert len(rows) == pytest.approx(2.0 / rt.T, abs=2)
    event = Event()
    plots.bg.value = "CSV"
    plots._on_click(event)
    plots.bg.value = "PNG"
    plots._on_click(event)
    (csv_name, csv), (png_name, png) = event.client.files
    assert csv_name.endswith(".csv") and png_name.endswith(".png")
    lines = csv.decode().splitlines()
    assert lines[0].split(",") == cols and len(lines) == len(rows) + 1
    assert float(lines[-1].split(",")[0]) == pytest.approx(rows[-1, 0])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    plots.freeze(False)
    assert plots.update() is not None
    assert float(plots.plot_f.data[0][-1]) > t_last + 0.4  # following the session again
    plots.set_window(10.0)


def test_csv_and_png_of_a_window() -> None:
    cols = ["t", "f_c", "E_c", "x0", "x1", "x2", "x_d0", "x_d1", "x_d2", "e_o0", "e_o1", "e_o2"]
    rows = np.random.default_rng(0).normal(size=(50, len(cols)))
    back = np.loadtxt(io.StringIO(trace_csv(cols, rows).decode()), delimiter=",", skiprows=1)
    assert np.allclose(back, rows, rtol=1e-8)
    assert trace_png(cols, rows, 0.1)[:4] == b"\x89PNG"


def test_lessons_tab_walks_the_course_and_applies_a_lesson(viewer: LiveViewer) -> None:
    rt, lp = viewer.rt, viewer.lessons
    course = load_lessons()
    assert [ls["id"] for ls in lp.lessons] == [ls["id"] for ls in course]
    lp.go(0)
    assert course[0]["title"] in lp.md.content and course[0]["question"] in lp.md.content
    assert lp.md_answer.content.strip() == ""
    lp.cb_answer.value = True
    lp._show()
    assert course[0]["answer"] in lp.md_answer.content
    # a paddle lesson applies live: the session switches to the paddle, drawn in the scene
    paddle = lesson_setup(course[0])["params"]
    assert paddle["model"] == "paddle"
    assert not lp.b_apply.disabled
    assert "switches the live session to the paddle model" in lp.md_note.content
    lp.apply(Event(), then=False)
    assert wait_until(lambda: rt.published["model"] == "paddle", timeout=20)
    want = {k: v for k, v in paddle.items() if k in live_params() and v is not None}
    assert wait_until(lambda: all(rt.published["params"][k] == v for k, v in want.items()))
    assert wait_until(lambda: rt.scene_info()["model"] == "paddle")
    viewer.overlays.update(rt.snapshot)  # what the viewer thread does (not started here)
    assert viewer.overlays.mj.body_names == ["paddle"]
    assert viewer.overlays.wall.vertices.max() == pytest.approx(0.08)  # the paddle's wall
    lp.go(len(course) + 5)
    assert lp.index == len(course) - 1
    # a lesson on the exoskeleton with a pull: its preset, through the command model
    idx = next(i for i, ls in enumerate(course) if ls["id"] == "impedance_you_feel")
    lp.go(idx)
    assert not lp.b_apply.disabled
    setup = lesson_setup(course[idx])
    lp.apply(Event(), then=False)
    assert wait_until(lambda: rt.published["params"]["scenario"] == setup["params"]["scenario"])
    assert wait_until(lambda: rt.published["hand_target"] is not None)
    assert rt.published["hand_stiffness"] == setup["hand"]["stiffness"]
    assert rt.published["params"]["K_d"] == setup["params"]["K_d"]
    lp.apply(Event(), then=True)
    # (z_e None: the wall's default place, published as the number it is)
    want = {k: v for k, v in setup["then_params"].items() if k in live_params() and v is not None}
    assert want != {k: v for k, v in setup["params"].items() if k in want}
    assert wait_until(lambda: all(rt.published["params"][k] == v for k, v in want.items()))
    viewer.hand.release(Event())
    rt.submit("pause").result(10)


def test_a_lesson_runs_headless_and_shows_its_check(viewer: LiveViewer) -> None:
    lp = viewer.lessons
    lp.go(0)
    th = lp.run_headless()
    assert th is not None
    th.join(60)
    text = lp.md_run.content
    assert "| lesson | passive | False | False | yes |" in text
    assert "| then | passive | True | True | yes |" in text


def test_subsystems_panel_shows_nabics_estimates_when_the_trace_has_them(
    viewer: LiveViewer,
) -> None:
    from hule_viz.server.viewer.subsystems import SubsystemsPanel

    session = Session(SessionConfig(controller="nabic").validate(), live=True)
    rt = LiveRuntime(session, realtime=False, start_paused=True)
    rt.start()
    try:
        assert "nn_tau_1" in rt.columns and "vpf_1" not in rt.columns
        panel = SubsystemsPanel(rt, viewer.server, None)
        _run(rt, 0.5)
        panel.update()
        _, rows = rt.trace_window(0.1)
        i = rt.columns.index("nn_tau_3")
        assert "NABIC: RBF network torque per joint" in panel.html_flows.content
        assert f"{rows[:, i].mean():+.4f} N m" in panel.html_flows.content
    finally:
        rt.stop()
