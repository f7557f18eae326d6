"""The live session switches model (hule7 <-> paddle): the rings, their columns, the visual
model the page draws, over a thread and a process runtime, and through the API."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import viser
from _net import free_port, wait_until
from fastapi.testclient import TestClient

from hule_viz.config import SessionConfig, apply_params
from hule_viz.server.api import create_app
from hule_viz.server.runtime import LiveRuntime, fork_available
from hule_viz.server.runtime.layout import POSE_WIDTH, ROW_WIDTH
from hule_viz.server.viewer.overlays import SceneOverlays
from hule_viz.session import Session


def _session(**values: object) -> Session:
    return Session(apply_params(SessionConfig().validate(), values), live=True)


@pytest.mark.parametrize("model", ["hule7", "paddle"])
@pytest.mark.parametrize("plant", ["ideal", "able"])
def test_every_model_and_plant_fits_the_live_rings(model: str, plant: str) -> None:
    s = _session(model=model, plant=plant)
    assert s.trace.width <= ROW_WIDTH
    assert 1 + s.plant.m.nq <= POSE_WIDTH
    assert s.plant.visual.nq == s.plant.m.nq  # the pose rows draw the visual model


def _switch_and_back(rt: LiveRuntime) -> None:
    hule7_cols = rt.columns
    rt.submit("step", n=30).result(10)
    out = rt.submit("set_options", model="paddle").result(30)
    assert out["model"] == "paddle"
    assert wait_until(lambda: rt.published["model"] == "paddle")
    assert wait_until(lambda: rt.scene_info()["model"] == "paddle")
    paddle_cols = list(_session(model="paddle").trace.columns)
    assert rt.columns == paddle_cols != hule7_cols
    assert rt.model.nbody == 2 and rt.wall_geom_id >= 0
    rt.submit("step", n=25).result(10)
    assert wait_until(lambda: len(rt.trace_window(1.0)[1]) == 25)
    cols, rows = rt.trace_window(1.0)
    assert cols == paddle_cols and rows.shape == (25, len(paddle_cols))
    assert rows[-1, 0] == pytest.approx(24 * rt.T)  # a new episode from t = 0
    lay, rrows, qpos = rt.replay_window(1.0)  # type: ignore[misc]
    assert lay.model == "paddle" and qpos.shape == (25, rt.model.nq)
    np.testing.assert_array_equal(rrows, rows)
    assert rt.config().model == "paddle"
    # back to the exoskeleton, on another plant at the same time
    rt.submit("set_options", model="hule7", plant="able").result(30)
    assert wait_until(lambda: rt.scene_info()["model"] == "hule7" and rt.model.nbody == 17)
    rt.submit("step", n=10).result(10)
    assert wait_until(lambda: len(rt.trace_window(1.0)[1]) == 10)
    cols, rows = rt.trace_window(1.0)
    assert cols == hule7_cols and rows.shape == (10, len(hule7_cols))
    assert rt.published["plant"] == "able"


def test_a_thread_runtime_switches_model_and_back() -> None:
    with LiveRuntime(_session(), realtime=False, start_paused=True, process=False) as rt:
        _switch_and_back(rt)


@pytest.mark.skipif(not fork_available(), reason="a runtime process needs fork")
def test_a_process_runtime_switches_model_and_back() -> None:
    # the visual model of the new layout comes from the child through the pipe
    with LiveRuntime(_session(), realtime=False, start_paused=True, process=True) as rt:
        _switch_and_back(rt)


def test_the_api_switches_the_live_model(tmp_path: Path) -> None:
    with LiveRuntime(_session(), realtime=False, start_paused=True, process=False) as rt:
        client = TestClient(create_app(rt, recordings_dir=tmp_path), base_url="http://127.0.0.1")
        body = {"kind": "set_options", "payload": {"model": "paddle"}}
        r = client.post("/api/sessions/live/commands", json=body)
        assert r.status_code == 200, r.text
        assert r.json()["state"]["model"] == "paddle"
        bad = {"kind": "set_options", "payload": {"model": "crane"}}
        r = client.post("/api/sessions/live/commands", json=bad)
        assert r.status_code == 422 and "model" in r.text and "hule7" in r.text


@pytest.fixture
def server() -> Iterator[viser.ViserServer]:
    with contextlib.redirect_stdout(io.StringIO()):
        srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield srv
    with contextlib.redirect_stdout(io.StringIO()):
        srv.stop()


def test_the_scene_draws_the_paddle_after_a_switch(server: viser.ViserServer) -> None:
    with LiveRuntime(_session(), realtime=False, start_paused=True, process=False) as rt:
        ov = SceneOverlays(rt, server)
        arm = list(ov.mj.body_names)
        assert "link1" in arm and "paddle" not in arm
        rt.submit("set_options", model="paddle").result(30)
        assert wait_until(lambda: rt.scene_info()["model"] == "paddle")
        ov.update(rt.snapshot)
        assert ov.mj.body_names == ["paddle"]
        hx, hy = rt.scene_info()["wall_half"]
        assert np.abs(ov.wall.vertices[:, 0]).max() == pytest.approx(hx)
        assert np.abs(ov.wall.vertices[:, 1]).max() == pytest.approx(hy)
        assert tuple(server.initial_camera.look_at) == pytest.approx((0.0, 0.0, -0.02))
        # the paddle is posed from the session: its body is where the physics has it
        rt.submit("step", n=50).result(10)
        assert wait_until(lambda: rt.snapshot.t > 0.04)
        snap = rt.snapshot
        ov.update(snap)
        node = ov.mj._nodes[0]
        np.testing.assert_allclose(node.handle.position, snap.xpos[node.bid])
        rt.submit("set_options", model="hule7").result(30)
        assert wait_until(lambda: rt.scene_info()["model"] == "hule7")
        ov.update(rt.snapshot)
        assert ov.mj.body_names == arm


@pytest.mark.skipif(not fork_available(), reason="a runtime process needs fork")
def test_a_process_runtime_records_the_traces_columns_of_the_wider_ring(tmp_path: Path) -> None:
    from hule_viz.recording import Recorder, load

    with LiveRuntime(_session(), realtime=False, start_paused=True, process=True) as rt:
        assert rt.rows_ring.buf.shape[1] > len(rt.columns)  # room for another model's trace
        rec = Recorder(tmp_path)
        rec.start(None, rt)
        rt.submit("run_for", duration=0.05).result(30)
        assert wait_until(lambda: rec.rows >= 50)
        path = rec.stop()
    r = load(path)  # its rows' SHA-256 checks out
    assert list(r.columns) == rt.columns
    assert np.asarray(r.trace).shape == (50, len(rt.columns))
