"""Session: stepping, divergence detection and recovery, live parameters, summaries."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hule_viz.config import SessionConfig
from hule_viz.control.base import Measurement
from hule_viz.params import ParamError
from hule_viz.session import Session
from hule_viz.sim.trajectory import Reference

RUN_JSON_KEYS = {"passive", "E_c_min", "f_max", "rms", "sim_time_s", "wall_time_s",
               "realtime_factor", "diverged"}  # fmt: skip


class Bad:
    """A controller that misbehaves after ``after`` steps: NaN or a huge torque."""

    name = "bad"

    def __init__(self, kind: str, after: int = 5) -> None:
        self.kind, self.after, self.k = kind, after, 0

    def reset(self, meas: Measurement) -> None:
        self.k = 0

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        self.k += 1
        tau = np.zeros(meas.q.shape[0])
        if self.k > self.after:
            tau[:] = math.nan if self.kind == "nan" else 1e9
        return tau

    def set_params(self, **params: Any) -> None:
        pass

    def telemetry(self) -> dict[str, Any]:
        return {}


@pytest.fixture(scope="module")
def session() -> Session:
    return Session(SessionConfig(controller="impedance", scenario="wall"))


def test_divergence_detected_within_one_step_and_recoverable() -> None:
    """A non-finite torque is a numerical failure: caught at once, the session stops."""
    s = Session(SessionConfig(controller="impedance", scenario="wall", t_reg=0.2))
    good = s.controller
    s.controller = Bad("nan", after=5)
    s.controller.reset(None)  # type: ignore[arg-type]
    result = s.run(0.1)
    assert result["diverged"] and s.diverged
    assert len(s.trace) <= 6, len(s.trace)
    assert s.reason
    assert not result["passive"] and not result["stable"]
    assert result["safety_cut"] is None
    assert s.step() is False  # stays stopped
    s.controller = good
    s.reset()
    assert not s.diverged
    assert not s.run(0.3)["diverged"]


def test_saturated_drives_end_in_a_latched_safety_cut_and_reset_rearms() -> None:
    """A huge (finite) torque saturates every drive: the safety layer cuts them (speed or time
    at saturation), the session keeps running with the drives off, and reset re-arms it."""
    s = Session(SessionConfig(controller="impedance", scenario="wall", t_reg=0.2))
    good = s.controller
    s.controller = Bad("huge", after=5)
    s.controller.reset(None)  # type: ignore[arg-type]
    result = s.run(0.2)
    cut = result["safety_cut"]
    assert not result["diverged"] and cut is not None
    assert cut["t"] <= 0.005 + s.cfg.plant.t_sat_cut + 1e-9  # at the latest: saturation time
    assert "rad/s" in cut["reason"] or "torque limit" in cut["reason"]
    assert not result["stable"]
    assert result["sim_time_s"] >= 0.2 - 1e-9  # it kept running
    after = s.trace.table()[s.cut_row :]
    assert after.shape[0] > 100
    assert np.all(after[:, s.trace.channels["tau"]] == 0.0)  # drives off
    assert np.all(after[:, s.trace.channels["cut"]] == 1.0)
    assert np.all(after[:, s.trace.channels["f_c"]] == 0.0)  # the wall is silent
    s.controller = good
    s.reset()
    assert s.safety_cut is None
    r = s.run(0.3)
    assert r["safety_cut"] is None and not r["diverged"]


def test_run_json_keys_and_a_stable_contact(session: Session) -> None:
    r = session.run()
    assert set(r) >= RUN_JSON_KEYS
    assert set(r["rms"]) == {"e_pz_mm", "e_pxy_mm", "e_o_deg", "tau"}
    assert r["diverged"] is False
    assert r["f_max"] > 1.0  # it did touch the wall
    assert r["sim_time_s"] == pytest.approx(session.t_end, abs=2e-3)


def test_set_params_validates_and_applies(session: Session) -> None:
    with pytest.raises(ParamError, match="k_e"):
        session.set_params(k_e=-1.0)
    with pytest.raises(ParamError, match="B_d"):
        session.set_params(B_d=[1.0, 2.0])
    with pytest.raises(ParamError, match="not a live parameter"):
        session.set_params(mass=3.0)
    before = session.params()
    with pytest.raises(ParamError):
        session.set_params(k_e=2000.0, m_d=math.nan)  # all or nothing
    assert session.params() == before
    session.set_params(k_e=2500.0, element="damping", b_e=5.0, K_d=[200, 200, 100, 1, 1, 1])
    p = session.params()
    assert p["k_e"] == 2500.0 and p["element"] == "damping" and p["K_d"][0] == 200.0
    assert session.wall.cfg.k_e == 2500.0


def test_invalid_config_names_the_field() -> None:
    with pytest.raises(ParamError, match="t_f"):
        Session(SessionConfig(t_f=-1.0))
    with pytest.raises(ParamError, match="controller"):
        Session(SessionConfig(controller="pid"))  # type: ignore[arg-type]


def test_sampled_signals_only() -> None:
    """The controller's velocity is a difference of quantized angles, not MuJoCo's qvel."""
    s = Session(SessionConfig(controller="impedance", scenario="square", t_reg=0.1, t_f=1.0))
    s.run(0.6)
    q_meas = s.trace["q"]
    res = 2 * np.pi / s.cfg.plant.counts_per_rev
    steps = np.round(q_meas / res)
    np.testing.assert_allclose(q_meas, steps * res, atol=1e-12)  # on the encoder grid
    samp = s.plant.sample()
    assert not np.allclose(samp.qd, s.plant.d.qvel[s.robot.dof_adr], atol=1e-9)


def test_public_state_and_status() -> None:
    from hule_viz.session import session_status

    session = Session(SessionConfig(controller="impedance", scenario="wall"))
    session.run()  # ends pressed into the wall
    st = session_status(session)
    assert st == session.status()
    assert st["in_contact"] is session.in_contact and st["f_c"] == session.f_c
    assert session.in_contact and session.f_c > 0.0
    assert session.x_d.shape == (3,) and session.desired_wrench.shape == (6,)
    assert st["params"]["k_e"] == session.cfg.env.k_e


def test_z_e_none_returns_the_wall_to_the_scenario_default() -> None:
    s = Session(SessionConfig(controller="impedance"))
    default = s.wall.z_e
    assert s.default_z_e() == default
    s.set_params(z_e=default - 0.01)
    assert s.wall.z_e == pytest.approx(default - 0.01) and s.params()["z_e"] == s.wall.z_e
    s.set_params(z_e=None)
    assert s.wall.z_e == default and s.cfg.env.z_e is None


def test_the_wall_uses_the_plants_acceleration_estimator() -> None:
    from hule_viz.config import apply_params

    base = SessionConfig(controller="impedance", scenario="wall")
    runs = {}
    for est in ("filtered", "accelerometer"):
        s = Session(apply_params(base, {"plant_set": {"accel_estimator": est}}))
        assert s.wall.estimator == est
        s.run(3.0)
        runs[est] = s.trace["a"].copy()
    # both estimate the same motion, from different signals
    assert np.any(runs["accelerometer"] != 0.0)
    assert not np.array_equal(runs["filtered"], runs["accelerometer"])
    assert np.corrcoef(runs["filtered"], runs["accelerometer"])[0, 1] > 0.0  # same sign


def test_a_headless_session_refuses_a_time_scale() -> None:
    """time_scale scales a wall clock: only the live runtime has one (nothing echoed and
    ignored)."""
    from hule_viz.commands import parse_command
    from hule_viz.errors import Unsupported

    s = Session(SessionConfig())
    with pytest.raises(Unsupported) as exc:
        s.apply(parse_command("set_options", {"time_scale": 0.5}))
    assert exc.value.name == "time_scale"
