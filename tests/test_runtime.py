"""The real-time runtime (commands, publishing, time keeping), the scene meshes, presets, Z-width
cache hook, and the serve app's port handling."""

from __future__ import annotations

import json
import socket
import sys
import threading
import time
import urllib.request
from pathlib import Path

import mujoco
import numpy as np
import pytest
from _net import free_port, wait_until

from hule_viz.config import SessionConfig
from hule_viz.errors import Unsupported
from hule_viz.params import ParamError, validate_param
from hule_viz.resources import asset_path
from hule_viz.server import scene as scene_mod
from hule_viz.server.runtime import LiveRuntime, RuntimeStoppedError
from hule_viz.session import Session


@pytest.fixture
def session() -> Session:
    return Session(SessionConfig(controller="impedance"), live=True)


@pytest.fixture
def rt(session: Session):
    session.reset()
    runtime = LiveRuntime(session, realtime=False, start_paused=True)
    runtime.start()
    yield runtime
    runtime.stop()


# ---------------------------------------------------------------------- commands
def test_bad_input_raises_in_the_callers_thread(rt: LiveRuntime) -> None:
    with pytest.raises(ParamError, match="k_e"):
        rt.submit("set_params", k_e=-1.0)
    with pytest.raises(ParamError, match="nonsense"):
        rt.submit("set_params", nonsense=1.0)
    with pytest.raises(ParamError, match="kind"):
        rt.submit("explode")
    with pytest.raises(ParamError, match="n"):
        rt.submit("step", n=0)
    with pytest.raises(ParamError, match="target"):
        rt.submit("set_hand_target", target=(0.0, float("nan"), 0.0), stiffness=100.0)
    with pytest.raises(ParamError, match="stiffness"):
        rt.submit("set_hand_target", target=(0.0, 0.0, 0.0), stiffness=-5.0)
    assert rt.state()["params"]["k_e"] == 1000.0  # nothing applied


def test_set_params_resolves_with_applied_values_and_notifies_listeners(rt: LiveRuntime) -> None:
    events: list[dict] = []
    rt.add_listener(events.append)
    applied = rt.submit("set_params", k_e=2500, K_d=[300, 300, 150, 50, 50, 50]).result(5)
    assert applied["k_e"] == 2500.0
    assert applied["K_d"] == [300.0, 300.0, 150.0, 50.0, 50.0, 50.0]
    assert rt.state()["params"]["k_e"] == 2500.0
    assert rt.state()["params"]["K_d"][2] == 150.0
    assert events[-1]["kind"] == "set_params"
    assert events[-1]["payload"]["k_e"] == 2500.0
    assert set(events[-1]) == {"t", "step", "row", "kind", "payload"}
    json.dumps(events)  # JSON-ready for the recorder


def test_paused_does_not_advance_and_step_advances_exactly(rt: LiveRuntime) -> None:
    time.sleep(0.05)
    assert rt.state()["t"] == 0.0
    out = rt.submit("step", n=25).result(5)
    assert out["t"] == pytest.approx(0.025, abs=1e-9)
    assert rt.state()["steps"] == 25
    cols, rows = rt.trace_window(1.0)
    assert len(rows) == 25
    t = rows[:, cols.index("t")]
    assert np.all(np.diff(t) > 0)


def test_play_pause_reset(rt: LiveRuntime) -> None:
    rt.submit("play").result(5)
    assert wait_until(lambda: rt.state()["t"] > 0.05)
    rt.submit("pause").result(5)
    t_paused = rt.state()["t"]
    time.sleep(0.05)
    assert rt.state()["t"] == t_paused
    assert rt.state()["paused"]
    rt.submit("reset").result(5)
    st = rt.state()
    assert st["t"] == 0.0 and st["steps"] == 0
    assert len(rt.trace_window(10.0)[1]) == 0


def test_run_for_fast_forwards_and_trace_window_decimates(rt: LiveRuntime) -> None:
    rt.submit("run_for", duration=0.5).result(20)
    assert rt.state()["t"] == pytest.approx(0.5, abs=1e-6)
    cols, rows = rt.trace_window(0.2, decimate=10)
    assert len(rows) == 20
    t = rows[:, cols.index("t")]
    assert t[-1] == pytest.approx(rt.state()["t"] - rt.T, abs=1e-9)  # newest row kept
    assert np.allclose(np.diff(t), 10 * rt.T)
    snap = rt.snapshot
    assert snap.t == pytest.approx(0.5, abs=1e-6)
    assert snap.xpos.shape[1] == 3 and snap.xquat.shape[1] == 4


def test_hand_target_is_applied_and_survives_reset(rt: LiveRuntime, session: Session) -> None:
    target = (0.28, 0.0, -0.40)
    rt.submit("set_hand_target", target=target, stiffness=300.0).result(5)
    assert rt.state()["hand_target"] == target
    rt.submit("reset").result(5)
    rt.stop()  # the loop no longer owns the session: it is safe to look inside
    m = session.plant.m
    jid = session.plant._hand_jnt
    assert np.all(m.jnt_stiffness[jid] == 300.0)


def test_divergence_stops_stepping_and_reset_recovers(session: Session) -> None:
    session.reset()
    runtime = LiveRuntime(session, realtime=False, start_paused=True)
    calls = {"n": 0}
    original = session.step

    def step() -> bool:
        calls["n"] += 1
        if calls["n"] == 30:
            session.diverge("test: forced divergence at step 30")
        return original()

    session.step = step  # type: ignore[method-assign]
    try:
        runtime.start()
        runtime.submit("play").result(5)
        assert wait_until(lambda: runtime.state()["diverged"])
        st = runtime.state()
        assert "forced divergence" in st["reason"]
        assert st["passive"] is False
        t_div = st["t"]
        time.sleep(0.05)
        assert runtime.state()["t"] == t_div  # stopped stepping
        runtime.submit("reset").result(5)
        assert wait_until(lambda: runtime.state()["t"] > 0.01)
        assert not runtime.state()["diverged"]
    finally:
        runtime.stop()
        del session.step


def test_stop_is_idempotent_and_fails_later_commands(session: Session) -> None:
    session.reset()
    runtime = LiveRuntime(session, realtime=False, start_paused=True)
    runtime.start()
    runtime.start()
    runtime.stop()
    runtime.stop()
    fut = runtime.submit("play")
    with pytest.raises(RuntimeStoppedError):
        fut.result(1)


def test_realtime_paces_steps_by_the_wall_clock(session: Session) -> None:
    """Against the wall clock the loop never runs ahead of it: simulated time stays at or below
    the wall time elapsed, and every tick's lateness sample is measured (the timing figures
    themselves are the benchmark's, benchmarks/realtime.py)."""
    session.reset()
    runtime = LiveRuntime(session, realtime=True, process=False, rt_priority=0)
    t0 = time.perf_counter()
    with runtime:
        assert wait_until(lambda: runtime.published["t"] >= 0.05)
        st = runtime.state()
        elapsed = time.perf_counter() - t0
    assert 0.0 < st["t"] <= elapsed + runtime.T  # a tick is computed once it is due, not before
    assert len(runtime.lateness()) == runtime.ticks
    assert st["step_ms"] > 0.0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process mode needs fork")
def test_process_runtime_commands_state_and_shared_trace(session: Session) -> None:
    events: list[dict] = []
    runtime = LiveRuntime(session, realtime=True, process=True, start_paused=True)
    runtime.add_listener(events.append)
    runtime.start()
    try:
        assert runtime.running and runtime.process
        with pytest.raises(ParamError, match="k_e"):
            runtime.submit("set_params", k_e=1e9)
        assert runtime.submit("set_params", k_e=1500.0).result(10) == {"k_e": 1500.0}
        assert wait_until(lambda: runtime.published["params"]["k_e"] == 1500.0)
        assert events and events[-1]["kind"] == "set_params"
        assert runtime.submit("set_params", controller="impedance").result(10) == {
            "controller": "impedance"
        }
        runtime.submit("play").result(10)
        assert wait_until(lambda: runtime.state()["t"] > 0.2)
        cols, rows = runtime.trace_window(0.1)
        assert len(rows) == 100
        assert np.all(np.diff(rows[:, cols.index("t")]) > 0)
        st = runtime.state()
        assert st["process"] and len(runtime.lateness(100)) == 100  # shared lateness ring
        assert runtime.snapshot.t > 0.2
        # a new plant: the child rebuilds its session; the page learns its other bodies
        out = runtime.submit("set_options", plant="able").result(30)
        assert out["plant"] == "able"
        assert wait_until(lambda: runtime.published["plant"] == "able")
        bodies = runtime.scene_info()["bodies"]
        assert "rotor_j1" in bodies and len(runtime.snapshot.xpos) == len(bodies)
        assert wait_until(lambda: runtime.published["t"] > 0.05)  # still playing, on the new plant
        assert runtime.trace_window(0.05)[1].shape == (50, len(runtime.columns))
    finally:
        runtime.stop()
    assert not runtime.running
    with pytest.raises(RuntimeStoppedError):
        runtime.submit("play").result(1)


def test_commands_from_many_threads(rt: LiveRuntime) -> None:
    futs = []

    def worker(i: int) -> None:
        for j in range(10):
            futs.append(rt.submit("set_params", k_e=100.0 * (i * 10 + j + 1)))

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for f in futs:
        f.result(5)
    assert len(futs) == 40


# ---------------------------------------------------------------------- scene meshes
TINY = """
<mujoco>
  <asset><mesh name="tet" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/></asset>
  <worldbody>
    <geom type="plane" size="0.5 0.5 0.1"/>
    <body name="b" pos="0 0 1">
      <joint type="hinge"/>
      <geom type="box" size="0.1 0.2 0.3"/>
      <geom type="sphere" size="0.1"/>
      <geom type="capsule" size="0.05 0.2"/>
      <geom type="cylinder" size="0.05 0.2"/>
      <geom type="ellipsoid" size="0.1 0.2 0.3"/>
      <geom type="mesh" mesh="tet"/>
    </body>
  </worldbody>
</mujoco>
"""


def _volume(v: np.ndarray, f: np.ndarray) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_geom_meshes_are_closed_outward_and_sized() -> None:
    m = mujoco.MjModel.from_xml_string(TINY)
    expected = {
        mujoco.mjtGeom.mjGEOM_BOX: 0.2 * 0.4 * 0.6,
        mujoco.mjtGeom.mjGEOM_SPHERE: 4 / 3 * np.pi * 0.1**3,
        mujoco.mjtGeom.mjGEOM_CAPSULE: np.pi * 0.05**2 * 0.4 + 4 / 3 * np.pi * 0.05**3,
        mujoco.mjtGeom.mjGEOM_CYLINDER: np.pi * 0.05**2 * 0.4,
        mujoco.mjtGeom.mjGEOM_ELLIPSOID: 4 / 3 * np.pi * 0.1 * 0.2 * 0.3,
    }
    for gid in range(m.ngeom):
        mesh = scene_mod.geom_mesh(m, gid)
        assert mesh is not None
        v, f = mesh
        assert f.max() < len(v) and f.dtype == np.uint32
        typ = int(m.geom_type[gid])
        if typ in expected:
            # polygonal approximations are a little smaller than the true solids
            assert 0.9 * expected[typ] < _volume(v, f) <= 1.001 * expected[typ]
        elif typ == mujoco.mjtGeom.mjGEOM_MESH:
            assert _volume(v, f) == pytest.approx(1 / 6, rel=1e-3)


def test_quat_from_z_rotates_z_onto_n() -> None:
    rng = np.random.default_rng(0)
    for n in [*rng.normal(size=(20, 3)), np.array([0, 0, -1.0]), np.array([0, 0, 1.0])]:
        q = scene_mod.quat_from_z(n)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        assert np.allclose(R.reshape(3, 3) @ [0, 0, 1], n / np.linalg.norm(n), atol=1e-9)


# ---------------------------------------------------------------------- presets, Z-width hook
def test_the_pages_presets_are_valid_and_explained(tmp_path: Path) -> None:
    """What the page needs of the presets (their behaviour is tests/test_presets.py's): unique
    names for the dropdown, parameters the session accepts, a text to show; a missing or
    broken file leaves the page without presets instead of failing."""
    from hule_viz.server.viewer import load_presets

    presets = load_presets(asset_path("presets.json"))
    assert len(presets) >= 6
    names = [p["name"] for p in presets]
    assert len(set(names)) == len(names)
    for p in presets:
        for key, value in p["params"].items():
            validate_param(key, value)
        assert len(p["explain"]) > 80
    assert load_presets(tmp_path / "missing.json") == []
    (tmp_path / "bad.json").write_text("{not json")
    assert load_presets(tmp_path / "bad.json") == []


def test_load_zwidth_curve_asks_the_module_then_reads_cache_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import hule_viz.analysis.zwidth as zw
    from hule_viz.server import viewer
    from hule_viz.server.viewer import zwidth_panel

    monkeypatch.setattr(zwidth_panel, "ZWIDTH_CACHE_DIRS", [tmp_path])
    monkeypatch.setattr(zw, "load_zwidth_curve", lambda element: None)
    assert viewer.load_zwidth_curve("mass") is None
    result = {
        "element": "mass",
        "model": "hule7",
        "points": [{"value": 0.28, "k_max": 3000.0}, {"value": 0.0, "k_max": 900.0}],
    }
    (tmp_path / "zw.json").write_text(json.dumps(result))
    assert viewer.load_zwidth_curve("mass") == [(0.0, 900.0), (0.28, 3000.0)]
    assert viewer.load_zwidth_curve("damping") is None
    # the Z-width cache of the standard trial wins over the files
    monkeypatch.setattr(zw, "load_zwidth_curve", lambda element: [(1.0, 5.0), (0.0, 2.0)])
    assert viewer.load_zwidth_curve("damping") == [(0.0, 2.0), (1.0, 5.0)]
    assert viewer.load_zwidth_curve("mass", "paddle") is None  # the cache is for hule7


def test_status_shows_the_light_and_a_divergence_in_red(session: Session) -> None:
    from hule_viz.server.viewer import status_html
    from hule_viz.verdicts import light

    st = LiveRuntime(session, realtime=False).state()
    html = status_html(st)
    assert "passive" in html and "sim time" in html and "lateness" in html
    st.update(passive=False, passive_measured=False, E_meas_min=-0.0123)
    st["light"] = light(diverged=False, reason="", safety_cut=None, E_meas_min=-0.0123,
                        eps_meas=1e-5, in_contact=True)  # fmt: skip
    assert "ACTIVE" in status_html(st)
    st.update(diverged=True, reason="joint speed 60 rad/s > 50 <v_max>")
    st["light"] = light(diverged=True, reason=st["reason"], safety_cut=None, E_meas_min=-0.0123,
                        eps_meas=1e-5, in_contact=True)  # fmt: skip
    html = status_html(st)
    assert "DIVERGED" in html and "Reset" in html and "&lt;v_max&gt;" in html
    assert "#b71c1c" in html  # red


# ---------------------------------------------------------------------- the serve app


def _bindable(port: int) -> bool:
    """Can a server listen on ``port``? (SO_REUSEADDR, as servers bind: a closed connection's
    TIME-WAIT does not block it, a socket still listening does.)"""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
            s.listen(1)
        except OSError:
            return False
        return True


def test_stopping_the_server_frees_both_ports() -> None:
    from fastapi import FastAPI

    from hule_viz.server.app import ServeApp

    def trivial_api(runtime: LiveRuntime) -> FastAPI:
        api = FastAPI()

        @api.get("/api/health")
        def health() -> dict:
            return {"ok": True, "t": runtime.state()["t"]}

        return api

    port, api_port = free_port(), free_port()
    app = ServeApp(
        "127.0.0.1",
        port,
        api_port,
        session=Session(SessionConfig(controller="impedance"), live=True),
        api_factory=trivial_api,
        start_paused=True,
    )
    app.start()
    try:
        assert app.server.get_port() == port
        with urllib.request.urlopen(f"http://127.0.0.1:{api_port}/api/health", timeout=5) as r:
            assert json.loads(r.read())["ok"] is True
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
            assert r.status == 200
        assert not _bindable(port) and not _bindable(api_port)
    finally:
        app.stop()
    assert wait_until(lambda: _bindable(port) and _bindable(api_port), timeout=5.0)
    app.stop()  # idempotent


# ---------------------------------------------------------------------- the command model
def test_runtime_is_a_session_protocol_applying_commands(rt: LiveRuntime) -> None:
    from hule_viz.commands import SessionProtocol, parse_command

    assert isinstance(rt, SessionProtocol)
    assert rt.apply(parse_command("set_params", {"k_e": 1200})) == {"k_e": 1200.0}
    assert wait_until(lambda: rt.params()["k_e"] == 1200.0)
    st = rt.status()  # the protocol's status: session_status keys and the loop's
    for key in ("t", "t_end", "passive", "E_c", "model", "scenario", "controller", "params",
                "paused", "lateness_p99_ms", "plant", "plant_set"):  # fmt: skip
        assert key in st, key
    out = rt.apply(parse_command("set_hand_target", {"target": [0.3, 0.0, -0.4]}))
    assert out == {"target": [0.3, 0.0, -0.4], "stiffness": 0.0}  # None keeps the stiffness
    assert rt.apply(parse_command("set_options", {"loop_scenario": True})) == {
        "loop_scenario": True
    }
    assert wait_until(lambda: rt.published["loop_scenario"] is True)


def test_a_plant_change_rebuilds_the_live_session(rt: LiveRuntime) -> None:
    from hule_viz.commands import parse_command
    from hule_viz.plant_config import make_plant_config

    delay = make_plant_config("able").delay + 1  # an override on top of the profile
    rt.submit("step", n=20).result(5)
    ring_before = rt.rows_ring.n
    out = rt.apply(parse_command("set_options", {"plant": "able", "plant_set": {"delay": delay}}))
    assert out["plant"] == "able" and out["plant_set"] == {"delay": delay}
    assert wait_until(lambda: rt.published["plant"] == "able")
    assert rt.published["plant_set"] == {"delay": delay} and rt.published["t"] == 0.0
    assert rt.rows_ring.start == ring_before  # a new episode of the trace ring
    rt.submit("step", n=15).result(10)  # the rebuilt session's rows reach the ring
    cols, rows = rt.trace_window(1.0)
    assert len(rows) == 15 and rows[-1, cols.index("t")] == pytest.approx(14 * rt.T)
    with pytest.raises(Unsupported, match="T"):  # the loop's period is fixed while it runs
        rt.submit("set_options", plant_set={"T": 0.002}).result(5)
    assert rt.state()["plant"] == "able"  # refused: nothing changed


def test_ring_window_longer_than_the_ring_gives_the_newest_readable_rows() -> None:
    from hule_viz.server.runtime import Ring

    ring = Ring(128, 2)
    for i in range(1000):
        ring.push2(float(i), 0.0)
    got = ring.last(10_000)[:, 0]  # more than the ring holds: the newest rows it can give
    assert len(got) == ring.readable == 126
    assert got[-1] == 999.0 and np.all(np.diff(got) == 1.0)

    # a writer that keeps writing while a reader asks for everything: never an empty window.
    # It yields the interpreter after each row (the live writer is a 1 kHz loop in another
    # process): without that, one thread switch can let it lap this 128-row ring many times
    # between the reader's two looks at the counter, which no margin covers.
    stop = threading.Event()

    def write() -> None:
        i = 1000
        while not stop.is_set():
            ring.push2(float(i), 0.0)
            i += 1
            time.sleep(0)

    th = threading.Thread(target=write)
    th.start()
    try:
        sizes = [len(ring.last(ring.cap)) for _ in range(200)]
    finally:
        stop.set()
        th.join()
    assert min(sizes) > 0
