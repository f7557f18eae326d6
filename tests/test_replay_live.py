"""Instant replay on the live page: the last seconds copied from the runtime's rings at every
control step, drawn again (poses, the moment's state), played at 0.05x, scrubbed, exported."""

from __future__ import annotations

import contextlib
import io
import time
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import viser
from _net import free_port, wait_until

from hule_viz.config import SessionConfig, apply_params
from hule_viz.recording import load
from hule_viz.server.replay import ReplayWindow
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer import LiveViewer
from hule_viz.server.viewer.replay_panel import EVENT_SPEED, LABELS
from hule_viz.server.viewer.status import light_of
from hule_viz.session import Session

RUN_S = 4.0
"""Simulated time run before the replays [s] (the unstable wall cuts at about 3.3 s)."""


@pytest.fixture(scope="module")
def rt() -> Iterator[LiveRuntime]:
    # the preset "Unstable wall" on the able device: a buzz that ends in a safety cut
    values = {"plant": "able", "k_e": 2500.0, "element": "none", "t_f": 5.0}
    session = Session(apply_params(SessionConfig().validate(), values), live=True)
    runtime = LiveRuntime(session, realtime=False, start_paused=True, process=False)
    runtime.start()
    runtime.submit("run_for", duration=RUN_S).result(120)
    assert wait_until(lambda: runtime.published["t"] >= RUN_S - 1e-9)
    yield runtime
    runtime.stop()


@pytest.fixture(scope="module")
def cut(rt: LiveRuntime) -> dict:
    c = rt.state()["safety_cut"]
    assert isinstance(c, dict) and 1.0 < c["t"] < RUN_S
    return c


def test_the_event_window_is_every_control_step_before_and_after_the_cut(
    rt: LiveRuntime, cut: dict
) -> None:
    w = ReplayWindow.capture(rt, 2.0, end=cut["t"] + 0.5, reason="safety cut")
    assert w is not None
    assert len(w.rows) == 2000 and w.columns == rt.columns
    np.testing.assert_allclose(np.diff(w.t), rt.T, atol=1e-9)
    assert w.t_end == pytest.approx(cut["t"] + 0.5, abs=1.5 * rt.T)
    # the rows are the live trace's, bit for bit
    _, live = rt.trace_window(RUN_S + 1.0)
    lo = int(np.searchsorted(live[:, 0], w.t_start - 1e-9))
    np.testing.assert_array_equal(w.rows, live[lo : lo + len(w.rows)])
    before, after = w.status(cut["t"] - 0.01), w.status(cut["t"] + 0.01)
    assert before["safety_cut"] is None and light_of(before)["state"] != "cut"
    assert after["safety_cut"]["reason"] == cut["reason"]
    assert light_of(after)["state"] == "cut"
    # the measured energy went below zero before the cut: the replay shows it
    assert before["E_meas_min"] < -before["eps_meas"]
    assert light_of(before)["state"] == "active"


def test_a_replayed_pose_is_the_pose_the_scene_showed(rt: LiveRuntime) -> None:
    w = ReplayWindow.capture(rt, 10.0, reason="scrub")
    assert w is not None and w.t_start == 0.0  # the episode is shorter than 10 s
    snap, replayed = rt.snapshot, w.snapshot(w.t_end)
    np.testing.assert_array_equal(replayed.xpos, snap.xpos)
    np.testing.assert_array_equal(replayed.xquat, snap.xquat)
    np.testing.assert_array_equal(
        replayed.x, w.rows[-1, [w.columns.index(f"x{k}") for k in range(3)]]
    )
    early = w.snapshot(1.0)
    assert early.t == pytest.approx(1.0) and np.abs(early.xpos - snap.xpos).max() > 1e-3


def test_the_window_exports_as_a_recording(rt: LiveRuntime, cut: dict, tmp_path: Path) -> None:
    w = ReplayWindow.capture(rt, 2.0, end=cut["t"] + 0.5, reason="safety cut")
    assert w is not None
    path = w.export(tmp_path)
    assert path.suffix == ".mcap" and path.parent == tmp_path
    rec = load(path)
    assert list(rec.columns) == w.columns
    np.testing.assert_array_equal(np.asarray(rec.trace), w.rows)
    ex = rec.header["excerpt"]
    assert ex["t_start"] == w.t_start and ex["t_end"] == w.t_end and ex["reason"] == "safety cut"
    assert rec.header["complete"] and rec.header["rows"] == len(w.rows)


@pytest.fixture(scope="module")
def viewer(rt: LiveRuntime, tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveViewer]:
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    v = LiveViewer(rt, server, recordings_dir=tmp_path_factory.mktemp("recordings"))
    yield v
    v.stop()
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def test_the_page_replays_the_cut_at_0_05x(rt: LiveRuntime, cut: dict, viewer: LiveViewer) -> None:
    rp = viewer.replay
    assert rp.b_event.label == LABELS["event"] == "Replay the last 2 s at 0.05x"
    rp.sync(rt.state())
    assert rp.event == ("safety cut", cut["t"]) and rp.b_event.visible
    assert "safety cut at t = " in rp.md_event.content
    assert rp.replay_event()
    assert rp.active and rp.playing and rp.speed == EVENT_SPEED
    w = rp.window
    assert w is not None and w.t_end == pytest.approx(cut["t"] + 0.5, abs=1.5 * rt.T)
    t0 = time.perf_counter()
    snap0, _ = rp.current()  # type: ignore[misc]
    time.sleep(0.4)
    snap1, moment = rp.current()  # type: ignore[misc]
    wall = time.perf_counter() - t0
    advanced = snap1.t - snap0.t
    # 0.05 s of simulated time per wall second (within the sleep's and the rows' resolution)
    assert 0.5 * EVENT_SPEED * wall < advanced < 1.5 * EVENT_SPEED * wall + rt.T
    assert rp.plot_f.visible
    # scrub to just after the cut: paused there, the light's state is the cut
    rp.seek(cut["t"] + 0.01)
    snap, moment = rp.current()  # type: ignore[misc]
    assert not rp.playing and snap.t == pytest.approx(cut["t"] + 0.01, abs=1.5 * rt.T)
    assert light_of(moment)["state"] == "cut"
    # the scene shows the replayed moment, not the live session
    viewer._tick({"trace"}, None)
    node = viewer.overlays.mj._nodes[-1]
    np.testing.assert_array_equal(node.handle.position, snap.xpos[node.bid])
    assert np.abs(snap.xpos[node.bid] - rt.snapshot.xpos[node.bid]).max() > 1e-4
    assert "Replay" in rp.md_state.content
    rp.update()
    assert rp.sl_t.value == pytest.approx(snap.t, abs=1e-3)
    assert "safety cut at t = " in rp.md_state.content
    th = rp.export()
    assert th is not None
    th.join(30)
    assert rp.exported is not None and rp.exported.exists()
    rp.back_to_live()
    assert rp.current() is None and not rp.sl_t.visible


def test_the_page_scrubs_the_last_10_s(rt: LiveRuntime, viewer: LiveViewer) -> None:
    rp = viewer.replay
    assert rp.scrub()
    w = rp.window
    assert w is not None and w.t_start == 0.0 and w.t_end == pytest.approx(RUN_S - rt.T)
    assert not rp.playing and rp.sl_t.min == 0.0 and rp.sl_t.max == w.t_end
    rp.seek(1.5)
    assert rp.current()[0].t == pytest.approx(1.5)  # type: ignore[index]
    rp.play()
    assert rp.playing
    rp.back_to_live()


def test_the_time_scale_control_sends_and_follows_the_scale(
    rt: LiveRuntime, viewer: LiveViewer
) -> None:
    rp = viewer.replay
    assert LABELS["time_scale"] == "Time scale" and rp.sl_scale.min == 0.01
    rp.sl_scale.value = 0.05
    rp._on_scale(SimpleNamespace(client_id=1, client=None))  # as a browser's change
    assert wait_until(lambda: rt.published["time_scale"] == 0.05)
    rt.submit("set_options", time_scale=0.2).result(10)  # another route (the API)
    assert wait_until(lambda: rt.published["time_scale"] == 0.2)
    time.sleep(0.6)  # past the hold on a control a page moved
    rp.sync(rt.state())
    assert rp.sl_scale.value == 0.2
    rt.submit("set_options", time_scale=1.0).result(10)


def test_the_event_replay_outlives_a_reset(rt: LiveRuntime, cut: dict, viewer: LiveViewer) -> None:
    # (last in this module: it resets the session the others read)
    rp = viewer.replay
    rp.sync(rt.state())  # 0.5 s after the cut has passed: its 2 s are copied
    assert rp.held is not None and rp.held[0] == ("safety cut", cut["t"])
    rt.submit("reset").result(10)
    assert wait_until(lambda: rt.published["t"] == 0.0)
    rp.sync(rt.state())
    assert rp.event is None and rp.b_event.visible
    assert "before the last reset" in rp.md_event.content
    assert rp.replay_event()
    w = rp.window
    assert w is not None and w.t_end == pytest.approx(cut["t"] + 0.5, abs=1.5 * rt.T)
    assert rp.current()[0].t == pytest.approx(w.t_start)  # type: ignore[index]
    # a rebuilt session has other bodies: the replay of the old ones ends, the copy is dropped
    rt.submit("set_options", plant="ideal").result(30)
    assert wait_until(lambda: rt.layout is not w.layout)
    assert rp.current() is None and not rp.active
    rp.sync(rt.state())
    assert rp.held is None and not rp.b_event.visible and not rp.sl_t.visible
