"""The sampled virtual wall: forces of eq. 28-32 and exact energy bookkeeping (eq. 27)."""

import itertools

import numpy as np
import pytest

from hule_viz.config import EnvConfig
from hule_viz.sim.environment import VirtualWall

T = 1e-3


def wall(**kw: object) -> VirtualWall:
    w = VirtualWall(EnvConfig(**kw), z_e=0.0, T=T)  # type: ignore[arg-type]
    w.reset(np.array([0, 0, 0.01]), np.array([0, 0, 0.01]))
    return w


def test_spring_force_and_unilateral() -> None:
    w = wall(k_e=1000.0, element="none")
    assert w.update(np.array([0, 0, 0.01])).f_c == 0.0
    out = w.update(np.array([0, 0, -0.002]))
    assert out.in_contact and out.f_c == pytest.approx(2.0)
    np.testing.assert_allclose(w.wrench(out.f_c)[:3], [0, 0, 2.0])


def test_damping_uses_backward_difference_and_never_pulls() -> None:
    w = wall(k_e=1000.0, element="damping", b_e=10.0)
    w.update(np.array([0, 0, -0.001]))
    out = w.update(np.array([0, 0, -0.002]))  # 1 mm deeper in 1 ms: v = 1 m/s
    assert out.v == pytest.approx(1.0)
    assert out.f_c == pytest.approx(1000 * 0.002 + 10 * 1.0)
    out = w.update(np.array([0, 0, -0.0001]))  # fast retreat: spring < damping pull
    assert out.f_c == 0.0


def test_varying_mass_switch_eq29() -> None:
    w = wall(k_e=0.0, element="mass", m_d=1.0, accel_filter_hz=0.0)
    w.update(np.array([0, 0, -0.001]))
    w.update(np.array([0, 0, -0.002]))  # v = 1
    out = w.update(np.array([0, 0, -0.0035]))  # v = 1.5, a = 500: a.v >= 0 -> m_e = m_d
    assert out.a == pytest.approx(500.0) and out.f_damp == pytest.approx(500.0)
    out = w.update(np.array([0, 0, -0.0045]))  # v = 1.0, a = -500: a.v < 0 -> m_e = 0
    assert out.f_damp == 0.0


def test_energy_is_exact_for_held_force() -> None:
    w = wall(k_e=1000.0, element="none")
    w.reset(np.array([0, 0, -0.001]), np.array([0, 0, -0.001]))
    out = w.update(np.array([0, 0, -0.001]))
    w.integrate_energy(np.array([0, 0, -0.003]))  # held 1 N over 2 mm more penetration
    assert out.f_c == pytest.approx(1.0)
    assert w.E_c == pytest.approx(1.0 * 0.002)
    # A sampled spring is paid late on the way in and pays late on the way out: a full in-out
    # cycle at constant speed with one sample per step ends with E_c < 0 (energy generated).
    w = wall(k_e=1000.0, element="none")
    path = np.concatenate([np.linspace(0.0, -0.01, 11), np.linspace(-0.01, 0.0, 11)[1:]])
    w.reset(np.array([0, 0, path[0]]), np.array([0, 0, path[0]]))
    for z, z_next in itertools.pairwise(path):
        w.update(np.array([0, 0, z]))
        w.integrate_energy(np.array([0, 0, z_next]))
    # each of the 20 steps of 1 mm pays k_e * delta_k * 1 mm; in: sum 0..9 mm, out: sum 10..1 mm
    assert w.E_c == pytest.approx(1000 * 1e-3 * 1e-3 * (sum(range(10)) - sum(range(1, 11))))
    assert not w.passive
