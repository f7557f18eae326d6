"""The host's safety layers: clamps, slew limit, soft start, late ticks, fault latch, TDPA."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hule_viz.device.protocol import DeviceSpec
from hule_viz.device.safety import Safety, SafetyConfig, Tdpa
from hule_viz.errors import ParamError

SPEC = DeviceSpec(dof=1, max_force=2.0, max_stiffness=1000.0, max_damping=2.0, max_mass=0.5,
                  workspace=(-0.04, 0.04), resolution=1e-5, watchdog_s=2e-3)  # fmt: skip
T = 1e-3


def running(cfg: SafetyConfig) -> tuple[Safety, float]:
    """A Safety past its soft start (a small force for the ramp's length)."""
    s = Safety(SPEC, cfg)
    t = -T
    while s.phase != "on":
        t += T
        s.force(0.0, t=t)
    return s, t  # the time of the last tick


def test_clamp_and_slew_hold() -> None:
    cfg = SafetyConfig(force_cap=1.5, slew_rate=100.0, ramp_s=0.0)
    s, t = running(cfg)
    rng = np.random.default_rng(0)
    prev = 0.0
    for want in rng.uniform(-50, 50, 2000):  # wild requests
        t += T
        f = s.force(float(want), t=t)
        assert abs(f) <= 1.5 + 1e-12  # min(spec 2 N, cap 1.5 N)
        assert abs(f - prev) <= 100.0 * T + 1e-12  # slew limit
        prev = f
    assert s.clamped > 0 and s.slewed > 0
    # the device's own limit when the cap is above it
    s2, t2 = running(SafetyConfig(force_cap=10.0, slew_rate=1e9, ramp_s=0.0))
    assert s2.force(9.0, t=t2 + T) == pytest.approx(2.0)


def test_clamp_wall_to_the_spec() -> None:
    s = Safety(SPEC, SafetyConfig(force_cap=1.0))
    vals, names = s.clamp_wall(5000.0, 0.5, 3.0, 4.0)
    assert vals == {"k_e": 1000.0, "b_e": 0.5, "m_d": 0.5, "f_max": 1.0}
    assert sorted(names) == ["f_max", "k_e", "m_d"]
    with pytest.raises(ParamError, match="k_e"):
        s.clamp_wall(math.nan, 0.0, 0.0, 1.0)


def test_soft_start_waits_for_a_small_force_then_ramps() -> None:
    s = Safety(SPEC, SafetyConfig(soft_start_force=0.2, ramp_s=0.1, slew_rate=1e9))
    t = 0.0
    for _ in range(100):  # a large coupling force at connect: nothing is sent
        assert s.force(1.0, t=t) == 0.0
        t += T
    assert s.phase == "wait"
    s.force(0.1, t=t)  # small: the ramp starts
    assert s.phase == "ramp"
    got = []
    for _ in range(110):
        t += T
        got.append(s.force(1.0, t=t))
    assert got[49] == pytest.approx(0.5, rel=0.02)  # half way up the ramp
    assert np.all(np.diff(got) >= 0.0)
    assert got[-1] == pytest.approx(1.0)
    assert s.phase == "on"


def test_late_tick_sends_zero_and_books_the_energy() -> None:
    s, t = running(SafetyConfig(ramp_s=0.0, slew_rate=1e9, late_tick_s=2e-3))
    t += T
    assert s.force(-1.0, t=t, dx=0.0) == pytest.approx(-1.0)
    t += 5e-3  # late
    assert s.force(-1.0, t=t, dx=1e-4) == 0.0
    assert s.late_ticks == 1
    assert s.E_sent == pytest.approx(1.0 * 1e-4)  # the -1 N held over the 0.1 mm before
    t += T
    s.force(-1.0, t=t, dx=2e-4)  # the zeroed period: what -1 N would have absorbed
    assert s.E_withheld == pytest.approx(1.0 * 2e-4)
    assert s.E_sent == pytest.approx(1.0 * 1e-4)


def test_link_lost_in_contact_latches_until_rearm() -> None:
    s, t = running(SafetyConfig(ramp_s=0.0, slew_rate=1e9, link_timeout_s=0.02))
    t += T
    s.force(-1.0, t=t)
    s.check_link(t + 0.01, t)  # within the timeout: nothing
    assert s.fault is None
    s.check_link(t + 0.03, t)
    assert s.fault is not None and "in contact" in s.fault
    for _ in range(10):
        t += T
        assert s.force(-1.0, t=t) == 0.0  # latched
    s.rearm()
    assert s.fault is None
    t += T
    assert s.force(-1.0, t=t) == 0.0  # back through the soft start: waits for a small force
    t += T
    s.force(0.0, t=t)
    for _ in range(3):
        t += T
        s.force(-1.0, t=t)
    assert s.force(-1.0, t=t + T) == pytest.approx(-1.0)


def test_quiet_link_without_force_does_not_latch() -> None:
    s, t = running(SafetyConfig(ramp_s=0.0))
    s.check_link(t + 1.0, t)
    assert s.fault is None and s.phase == "wait"
    s.check_link(t, t, device_fault=1)
    assert s.fault is not None and "device fault" in s.fault


def test_tdpa_keeps_the_observed_energy_nonnegative() -> None:
    # an active "wall": a negative damper that feeds energy into the hand
    tdpa = Tdpa(alpha_max=50.0)
    rng = np.random.default_rng(1)
    E_out = 0.0
    for k in range(2000):
        v = 0.05 * math.sin(2 * math.pi * 5 * k * T) + 1e-3 * rng.standard_normal()
        f = 2.0 * v  # pushes along the motion: active
        f_out = tdpa(f, v, T)
        E_out += -f_out * v * T
        assert E_out >= -1e-9
    assert tdpa.alpha >= 0.0


def test_config_is_checked() -> None:
    with pytest.raises(ParamError, match="slew_rate"):
        Safety(SPEC, SafetyConfig(slew_rate=0.0))
