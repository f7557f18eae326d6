"""The lockstep batch (hule_viz.batch) against the serial path: the same numbers, to the bit.

The serial reference is today's path: a Z-width trial is a deep copy of the pre-contact
snapshot with its k_e and element set, then ``session.run()``. The batch runs the same copies
together, in both of its modes (``fused``: the periods in compiled code calling MuJoCo's C
API; ``threads``: ``mujoco.batch.Batch``, a Python round trip per period); every trace column
(E_c among them), the wall's energies and the verdicts must be equal, not close. The batch
reproduces the serial path's floating-point operations in the same order (its kinematics
kernel follows Pinocchio's evaluation order, checked here too), so there is no rounding
difference to bound. ``tests/test_batch_fused.py`` covers the fused mode's own paths.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from hule_viz.analysis.zwidth import ZwidthSettings
from hule_viz.analysis.zwidth.trial import (
    TrialResult,
    apply_element,
    precontact_session,
    run_trial,
    share_robot,
)
from hule_viz.batch import run_sessions, unsupported_reason
from hule_viz.config import SessionConfig
from hule_viz.plant_config import make_plant_config
from hule_viz.session import Session
from hule_viz.verdicts import judge

SETTINGS = ZwidthSettings(t_f=2.0).resolved()

# (element, value, k_e [N/m], extra): a sub-grid over the four elements, passive and not,
# plus a trial whose adaptation overflows (exact NAL branch, skipped steps, then a safety
# cut) and one that
# trips the speed bound (the plant's divergence check)
GRID: list[tuple[str, float, float, dict[str, float]]] = [
    ("none", 0.0, 1500.0, {}),
    ("damping", 0.0, 3000.0, {}),
    ("damping", 20.0, 9000.0, {}),
    ("mass", 0.14, 1000.0, {}),
    ("mass", 0.7, 3000.0, {}),
    ("tdpa", 50.0, 6000.0, {}),
    ("mass", 0.28, 2000.0, {"gamma": 1e-3}),
    ("damping", 5.0, 2000.0, {"v_max": 0.05}),
]


def _branch(base: Session, spec: tuple[str, float, float, dict[str, float]]) -> Session:
    el, val, k_e, extra = spec
    s = copy.deepcopy(base, share_robot(base))
    s.stop_on_cut = True  # a trial ends at its safety cut, as run_sessions makes it
    if el == "none":
        s.set_params(k_e=k_e, element="none")
    else:
        apply_element(s, el, val, k_e)
    if "gamma" in extra:
        s.set_params(gamma=extra["gamma"])
    if "v_max" in extra:
        s.plant.cfg.v_max = extra["v_max"]
    return s


def _run_serial(s: Session) -> None:
    try:
        s.run()
    except (ValueError, ArithmeticError) as exc:  # as run_trial records it
        s.diverged, s.reason = True, f"controller error: {exc}"


def _result(s: Session, el: str, val: float, k_e: float) -> TrialResult:
    """run_trial's TrialResult from a session that has run (timings zeroed)."""
    r = s.summary()
    peak = judge(s)["E_spring_peak"]  # the rows up to a safety cut, as the trial judges them
    return TrialResult(
        element=el, value=float(val), k_e=float(k_e), passive=bool(r["passive"]),
        stable=bool(r["stable"]), E_c_min=float(r["E_c_min"]),
        E_spring_peak=float(peak), eps=float(r["eps"]),
        diverged=bool(r["diverged"]), reason=str(r["diverge_reason"] or r["stability"]),
        wall_time_s=0.0, extra={"f_max": float(r["f_max"])},
    )  # fmt: skip


@pytest.fixture(scope="module")
def serial_runs() -> list[Session]:
    base, info = precontact_session(SETTINGS)
    assert info["contact_free"]
    serial = [_branch(base, g) for g in GRID]
    for s in serial:
        _run_serial(s)
    return serial


@pytest.fixture(scope="module", params=["fused", "threads"])
def grid_runs(request, serial_runs) -> tuple[list[Session], list[Session], list]:
    base, _ = precontact_session(SETTINGS)
    batched = [_branch(base, g) for g in GRID]
    outcomes = run_sessions(batched, threads=2, mode=request.param)
    return serial_runs, batched, outcomes


def test_grid_batched_equals_serial_bit_for_bit(grid_runs) -> None:
    serial, batched, outcomes = grid_runs
    assert all(o.batched for o in outcomes), [o.fallback for o in outcomes]
    for spec, a, b in zip(GRID, serial, batched, strict=True):
        A, B = a.trace.table(), b.trace.table()
        assert A.shape == B.shape, spec
        assert np.array_equal(A, B, equal_nan=True), spec  # E_c and every other column
        assert (a.diverged, a.reason) == (b.diverged, b.reason), spec
        assert (a.safety_cut, a.cut_row) == (b.safety_cut, b.cut_row), spec
        assert judge(a) == judge(b), spec
        # the running extremes of the measured energy and penetration (the light's verdict)
        assert (a.E_meas_min, a.delta_meas_peak) == (b.E_meas_min, b.delta_meas_peak), spec
        if a.safety_cut is not None:
            # the batch finds a cut on the trial's rows afterwards: its rows end at the cut as
            # the serial trial's do, its end state is not the serial one (it ran on)
            continue
        for name in ("E_c", "E_min", "E_meas", "E_spring_peak", "f_max", "delta_max"):
            assert getattr(a.wall, name) == getattr(b.wall, name), (spec, name)
        assert np.array_equal(a.plant.d.qpos, b.plant.d.qpos), spec
        assert np.array_equal(a.controller.rb.phi, b.controller.rb.phi), spec
        assert a.plant.time == b.plant.time, spec


def test_the_grid_reaches_the_wall_and_its_measured_extremes(grid_runs) -> None:
    """The check above compares extremes that moved: every trial that did not diverge on its
    way (one is made to, by its speed bound) pressed into the wall."""
    _, batched, _ = grid_runs
    assert all(b.delta_meas_peak > 0.0 for b in batched if not b.diverged)
    assert any(b.E_meas_min < 0.0 for b in batched)


def test_grid_verdicts_equal_and_cover_the_paths(grid_runs) -> None:
    serial, batched, _ = grid_runs
    ra = [_result(s, g[0], g[1], g[2]) for s, g in zip(serial, GRID, strict=True)]
    rb = [_result(s, g[0], g[1], g[2]) for s, g in zip(batched, GRID, strict=True)]
    assert [r.to_dict() for r in ra] == [r.to_dict() for r in rb]
    # the grid exercises both verdicts both ways, a safety cut and the divergence path
    assert {r.passive for r in rb[:6]} == {True, False}
    assert batched[6].controller.rb.clipped > 0  # the adaptation's skipped steps
    assert "safety cut" in rb[6].reason and not rb[6].diverged and not rb[6].stable
    assert "joint speed" in rb[7].reason and rb[7].diverged


def test_serial_side_is_run_trial() -> None:
    el, val, k_e, _ = GRID[4]
    r = run_trial(SETTINGS, el, val, k_e)
    base, _ = precontact_session(SETTINGS)
    s = _branch(base, GRID[4])
    run_sessions([s], threads=1)
    mine = _result(s, el, val, k_e).to_dict()
    ref = r.to_dict()
    for d in (mine, ref):
        d["wall_time_s"] = 0.0
        d["extra"].pop("cpu_s", None)
    assert mine == ref


def _fresh(
    k_e: float,
    duration: float,
    controller: str = "vdc",
    plant: str = "ideal",
    over: dict[str, float] | None = None,
) -> Session:
    cfg = SessionConfig(scenario="wall", t_f=1.0, controller=controller)  # type: ignore[arg-type]
    cfg.plant = make_plant_config(plant, over)
    cfg.env.k_e = k_e
    s = Session(cfg.validate(), channels=False)  # the batch records no controller channels
    s.t_end = duration  # stop within the joint regulation (t_reg)
    return s


def test_joint_mode_from_reset_and_serial_fallback() -> None:
    serial = [_fresh(1000.0, 0.15), _fresh(3000.0, 0.15), _fresh(1000.0, 0.15, "impedance")]
    for s in serial:
        s.run()
    batched = [_fresh(1000.0, 0.15), _fresh(3000.0, 0.15), _fresh(1000.0, 0.15, "impedance")]
    assert unsupported_reason(batched[2]).startswith("controller")
    outcomes = run_sessions(batched, threads=2, mode="fused")
    assert [o.batched for o in outcomes] == [True, True, False]
    for a, b in zip(serial, batched, strict=True):
        assert len(a.trace) == len(b.trace) == 150
        assert np.array_equal(a.trace.table(), b.trace.table())
        assert not b.trace["phase"].any()  # the regulator's joint mode throughout


@pytest.mark.parametrize("mode", ["fused", "threads"])
def test_able_plant_batched_equals_serial(mode: str) -> None:
    """The able profile plus stiction: encoder delay, force-sensor low-pass, delay and seeded
    noise, the accelerometer estimator with noise and bias (noise blocks drawn inside the
    batch), the per-period Stribeck level, compliance, lag, cuffs."""
    over = {"f_stiction": 0.015}
    serial = [_fresh(1000.0, 0.3, plant="able", over=over), _fresh(2000.0, 0.3, plant="able")]
    for s in serial:
        s.run()
    batched = [_fresh(1000.0, 0.3, plant="able", over=over), _fresh(2000.0, 0.3, plant="able")]
    p, w = batched[0].plant, batched[0].wall
    assert p.cfg.f_stiction > p.cfg.f_coulomb and p.cfg.fs_noise > 0.0
    assert p.cfg.delay > 0 and not p.cfg.rigid
    assert w.estimator == "accelerometer" and w.plant.accel_noise > 0.0
    # the thread pool steps MuJoCo's substeps in C, with no room for the friction between
    # them: friction sessions asked of it run serially, saying why
    outcomes = run_sessions(batched, threads=2, kernel_threads=1 if mode == "fused" else 2,
                            mode=mode)  # fmt: skip
    if mode == "fused":
        assert all(o.batched for o in outcomes), [o.fallback for o in outcomes]
    else:
        assert not any(o.batched for o in outcomes)
        assert all("friction between the physics steps" in o.fallback for o in outcomes)
    for a, b in zip(serial, batched, strict=True):
        assert len(a.trace) == len(b.trace) == 300
        assert np.array_equal(a.trace.table(), b.trace.table())
        assert np.array_equal(a.plant.d.userdata, b.plant.d.userdata)  # the LuGre bristles
        assert np.any(a.plant.d.userdata[-7:] != 0.0)
        assert a.plant._fs_k == b.plant._fs_k > 0
        assert np.array_equal(a.plant._fs_noise, b.plant._fs_noise)
        assert np.array_equal(a.plant._acc, b.plant._acc)
        assert a.wall._acc_rng.standard_normal() == b.wall._acc_rng.standard_normal()


@pytest.mark.parametrize("element", ["none", "damping", "mass", "tdpa"])
def test_wall_kernel_is_the_wall(element: str) -> None:
    """_wall_update (the batch's VirtualWall.update) on a random walk in and out of the wall:
    the same force, samples and internal state as the Python wall, to the bit."""
    from hule_viz.batch import _period as pk
    from hule_viz.config import EnvConfig
    from hule_viz.sim.environment import VirtualWall

    cfg = EnvConfig(k_e=3000.0, element=element, b_e=20.0, m_d=0.7, tdpa_alpha_max=40.0)  # type: ignore[arg-type]
    wall = VirtualWall(cfg, 0.01, 1e-3)
    rng = np.random.default_rng(3)
    x = np.array([0.1, -0.2, 0.012])
    wall.reset(x, x)
    w = np.zeros(pk.NWP)
    w[: pk.W_EST + 3] = (
        wall.z_e, *wall.n, 1.0, cfg.k_e, cfg.b_e, cfg.m_d,
        ("none", "damping", "mass", "tdpa").index(element), wall._beta, cfg.tdpa_alpha_max,
        wall.tdpa_v_min, pk.EST_FILTERED, 0.0, 0.0,
    )  # fmt: skip
    s = np.zeros(pk.NWS)
    s[pk.S_DPREV] = wall._delta_prev
    inside = 0
    for k in range(3000):
        x = np.array([0.1, -0.2, 0.01 - 0.003 * np.sin(k / 40.0)]) + rng.normal(0.0, 5e-5, 3)
        env = wall.update(x)
        f_c, delta, v, a, f_damp, ins = pk._wall_update(w, s, x, 1e-3, 0.0)
        assert (f_c, delta, v, a, f_damp, ins) == (
            env.f_c,
            env.delta,
            env.v,
            env.a,
            env.f_damp,
            env.in_contact,
        )
        assert (s[pk.S_EHAT], s[pk.S_FHELD], s[pk.S_PO], s[pk.S_ALPHA], s[pk.S_FMAX]) == (
            wall.E_meas,
            wall._f_held,
            wall._po,
            wall._alpha,
            wall.f_max,
        )
        inside += ins
    assert 300 < inside < 2700  # both sides of the wall visited
