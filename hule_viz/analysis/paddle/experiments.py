"""Paddle experiments: the real Session on the 1-DoF paddle against the closed forms.

See :mod:`hule_viz.analysis.paddle` for what each experiment measures.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from hule_viz.analysis.paddle.closed_forms import (
    bisect_boundary,
    k_passivity_port,
    k_stability,
    paddle_params,
)
from hule_viz.config import SessionConfig
from hule_viz.model import load_model
from hule_viz.plant_config import make_plant_config
from hule_viz.session import Session
from hule_viz.sim.device import SpecEdit
from hule_viz.sim.plant import Plant
from hule_viz.verdicts import judge

__all__ = [
    "Bounce",
    "Growth",
    "bounce_energy",
    "continuous_growth_rate",
    "growth_rate_from_trace",
    "k_bounce_sim",
    "k_stability_sim",
    "make_paddle_session",
    "push_growth_rate",
]


def make_paddle_session(
    K: float,
    B: float,
    *,
    d: int = 0,
    element: str = "damping",
    m_d: float = 0.0,
    counts_per_rev: int = 0,
    T: float = 1e-3,
    substeps: int = 10,
    integrator: str = "RK4",
    eps_fraction: float | None = None,
    eps_min: float | None = None,
    plant: Mapping[str, Any] | None = None,
    edit: SpecEdit | None = None,
) -> Session:
    """A paddle Session (controller ``render``), wall plane at z_e = 0 m, normal +z.

    K: wall stiffness [N/m]; B: virtual damping b_e [Ns/m] (element ``damping``); m_d: varying
    virtual mass [kg] (element ``mass``); d: measurement delay [samples]; T: sample period [s].
    plant: further PlantConfig fields (device non-idealities, docs/device.md); edit: an MjSpec
    edit of the paddle's model before the device's (the two-mass paddle).

    integrator: MuJoCo integrator of the physics between samples. ``RK4`` (default here)
    integrates the mass-damper between samples to O(h^4) so the loop is the sampled system of
    the closed forms. The MJCF's ``implicitfast`` (semi-implicit Euler) updates the position with
    the NEW velocity, a lead of h / 2 (h = T / substeps) that shortens the ZOH's effective lag
    from T / 2 to (T - h) / 2: it moves the stability boundary up by T / (T - h) (+11 % at 10
    substeps), measured by ``benchmarks/paddle.py``.
    """
    over: dict[str, Any] = {
        "counts_per_rev": counts_per_rev, "delay": d, "T": T, "substeps": substeps,
        **dict(plant or {}),
    }  # fmt: skip
    cfg = SessionConfig(
        model="paddle", scenario="wall", controller="vdc", t_f=1.0, t_reg=0.0,
        plant=make_plant_config("ideal", over),
    )  # fmt: skip
    cfg.env.k_e = float(K)
    cfg.env.b_e = float(B)
    cfg.env.m_d = float(m_d)
    cfg.env.element = element  # type: ignore[assignment]
    cfg.env.z_e = 0.0
    if eps_fraction is not None:
        cfg.env.eps_fraction = eps_fraction
    if eps_min is not None:
        cfg.env.eps_min = eps_min
    session = Session(cfg)
    if edit is not None:
        session.plant = Plant(session.robot, session.plant.cfg, edit=edit)
        session.reset()
    session.plant.m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    _reprime(session)
    return session


def _reprime(session: Session) -> None:
    """Re-prime the wall's difference filters after the plant's integrator was changed.

    The plant itself follows the sampled-data model of docs/theory.md (a delay of exactly d
    samples; positions refreshed after each period for E_c and the handle sensor); this only
    re-synchronises the session after :func:`make_paddle_session` switched the integrator.
    """
    plant = session.plant
    mujoco.mj_forward(plant.m, plant.d)
    s = plant.sample()
    x, _, _ = session.kin.update(s.q)
    session.wall.reset(plant.ee_position(), x)


def _place(session: Session, delta: float, v_pen: float) -> None:
    """Put the paddle at penetration ``delta`` [m] moving at penetration rate ``v_pen`` [m/s].

    The encoders' history and the wall's difference filters are re-primed at that position
    (the sampled velocity starts at 0 and is exact from the second sample on).
    """
    plant, wall, robot = session.plant, session.wall, session.robot
    qpos = robot.qpos_start()
    z0 = float(wall.n @ plant.ee_position())
    # slide joint along +z: z = z0 + (q - q0); delta = z_e - z
    adr = int(robot.qpos_adr[0])
    qpos[adr] += (wall.z_e - delta) - z0
    plant.reset(qpos=qpos)
    plant.d.qvel[int(plant.link_vadr[0])] = -v_pen
    plant.d.qvel[int(plant.motor_vadr[0])] = -v_pen
    mujoco.mj_forward(plant.m, plant.d)
    x = plant.ee_position()
    wall.reset(x, x)


def _advance(session: Session, duration: float) -> None:
    """Step ``duration`` [s] of control periods (stops early if the session diverged)."""
    for _ in range(round(duration / session.cfg.plant.T)):
        if not session.step():
            break


def growth_rate_from_trace(
    t: np.ndarray, e: np.ndarray, t_skip: float = 0.1, min_peaks: int = 6
) -> float:
    """Growth rate sigma [1/s] of an oscillation e(t) [m]: slope of log|peaks| vs time.

    Peaks are the local maxima of |e| after ``t_skip`` [s] (the initial transient). sigma > 0:
    the envelope grows; < 0: it decays. With fewer than ``min_peaks`` peaks (a slow oscillation,
    or one that decayed to nothing) sigma is the log ratio of the RMS of e over the second and
    the first half of the window; NaN if that is undefined.
    """
    sel = t >= t_skip
    t, a = t[sel], np.abs(e[sel])
    if a.size < 3:
        return math.nan
    i = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
    i = i[a[i] > 0.0]
    if i.size < min_peaks:
        half = a.size // 2
        r1 = float(np.sqrt(np.mean(a[:half] ** 2)))
        r2 = float(np.sqrt(np.mean(a[half:] ** 2)))
        if r1 <= 0.0 or r2 <= 0.0:
            return -math.inf if r1 > 0.0 else math.nan
        return math.log(r2 / r1) / (0.5 * float(t[-1] - t[0]))
    slope = np.polyfit(t[i], np.log(a[i]), 1)[0]
    return float(slope)


@dataclass(frozen=True, slots=True)
class Growth:
    """Result of one push trial."""

    sigma: float
    """Envelope growth rate [1/s] (> 0 unstable); +inf if the paddle left the wall or the
    device's safety layer cut the drive."""
    left_contact: bool
    diverged: bool
    safety_cut: dict[str, Any] | None = None
    """The device's safety cut during the push (``Session.safety_cut``), None if none."""


def push_growth_rate(
    K: float,
    B: float,
    *,
    d: int = 0,
    push: float = 1.0,
    duration: float = 3.0,
    counts_per_rev: int = 0,
    element: str = "damping",
    m_d: float = 0.0,
    integrator: str = "RK4",
    plant: Mapping[str, Any] | None = None,
) -> Growth:
    """Constant push ``push`` [N] into the wall: growth rate of the contact oscillation.

    The paddle starts at rest at 1.5 x the static penetration push / K (a step of half the static
    penetration), so it stays in contact unless the oscillation grows. sigma from
    :func:`growth_rate_from_trace` on the true penetration minus push / K over ``duration`` [s].
    plant: PlantConfig fields (:func:`make_paddle_session`; they win over d and counts_per_rev).
    """
    s = make_paddle_session(
        K,
        B,
        d=d,
        counts_per_rev=counts_per_rev,
        element=element,
        m_d=m_d,
        integrator=integrator,
        plant=plant,
    )
    delta_eq = push / K
    _place(s, 1.5 * delta_eq, 0.0)
    s.plant.set_push(-push * s.wall.n)
    _advance(s, duration)
    tr = s.trace
    t, delta = tr["t"], tr["delta_true"]
    left = bool(np.any(delta <= 0.0))
    diverged = bool(s.diverged)
    cut = getattr(s, "safety_cut", None)
    if left or diverged or cut is not None:
        return Growth(math.inf, left, diverged, cut)
    return Growth(growth_rate_from_trace(t, delta - delta_eq), False, False)


def k_stability_sim(
    B: float,
    *,
    d: int = 0,
    rel_tol: float = 2e-3,
    counts_per_rev: int = 0,
    duration: float = 3.0,
    integrator: str = "RK4",
) -> float:
    """Simulated stability boundary [N/m]: bisection of K on the sign of the push growth rate."""
    pp = paddle_params()
    guess = k_stability(pp.b, B, 1e-3, d)

    def stable(K: float) -> bool:
        g = push_growth_rate(
            K, B, d=d, duration=duration, counts_per_rev=counts_per_rev, integrator=integrator
        )
        return g.sigma < 0.0

    lo, hi = bisect_boundary(stable, 0.8 * guess, 1.4 * guess, rel_tol)
    return math.sqrt(lo * hi)


@dataclass(frozen=True, slots=True)
class Bounce:
    """Result of one bounce trial (energies at the virtual environment's port)."""

    E_c_end: float
    """E_c after the paddle left the wall [J] (< 0: the wall returned more than it took)."""
    E_c_min: float
    """min_t E_c(t) [J]."""
    E_spring_peak: float
    """Peak stored spring energy 0.5 k_e delta^2 [J]."""
    passive: bool
    """The session's verdict: E_c_min >= -eps (and not diverged)."""
    eps: float
    """The session's tolerance [J]."""
    passive_measured: bool | None = None
    """The verdict on the measured energy E_meas (:func:`hule_viz.verdicts.judge`); None where
    the session does not judge it."""
    E_meas_min: float = math.nan
    """min_t E_meas(t) [J] (NaN where not judged)."""
    eps_meas: float = math.nan
    """The measured energy's tolerance [J]."""
    safety_cut: dict[str, Any] | None = None
    """The device's safety cut during the bounce, None if none."""
    contact_entries: int = 0
    """Wall entries during the bounce."""
    f_max: float = 0.0
    """Peak wall force [N]."""
    diverged: bool = False


def bounce_energy(
    K: float,
    B: float,
    *,
    v0: float = 0.1,
    d: int = 0,
    element: str = "damping",
    m_d: float = 0.0,
    counts_per_rev: int = 0,
    eps_fraction: float | None = None,
    eps_min: float | None = None,
    gap: float = 5e-4,
    plant: Mapping[str, Any] | None = None,
) -> Bounce:
    """A single bounce: the paddle starts ``gap`` [m] above the wall at ``v0`` [m/s], no push.

    Runs until it has left the wall (contact lasts pi sqrt(m / K), ~60 ms at K = 500 N/m).
    plant: PlantConfig fields (:func:`make_paddle_session`; they win over d and counts_per_rev).
    The verdicts are :func:`hule_viz.verdicts.judge`'s.
    """
    s = make_paddle_session(
        K, B, d=d, element=element, m_d=m_d, counts_per_rev=counts_per_rev,
        eps_fraction=eps_fraction, eps_min=eps_min, plant=plant,
    )  # fmt: skip
    _place(s, -gap, v0)
    pp = paddle_params()
    duration = gap / v0 + 2.0 * math.pi * math.sqrt(pp.m / max(K, 1.0)) + 0.02
    _advance(s, min(duration, 2.0))
    w = s.wall
    v = judge(s)
    pm = v.get("passive_measured")
    return Bounce(
        float(w.E_c), float(w.E_min), float(w.E_spring_peak), bool(v["passive"]), float(w.eps),
        passive_measured=None if pm is None else bool(pm),
        E_meas_min=float(v.get("E_meas_min", math.nan)),
        eps_meas=float(v.get("eps_meas", math.nan)), safety_cut=v.get("safety_cut"),
        contact_entries=int(v["contact_entries"]), f_max=float(v["f_max"]),
        diverged=bool(v["diverged"]),
    )  # fmt: skip


def k_bounce_sim(B: float, *, v0: float = 0.1, rel_tol: float = 2e-3, d: int = 0) -> float:
    """K [N/m] where the single-bounce E_c changes sign (bisection; expected ~ 2 B / T)."""
    guess = max(k_passivity_port(B, 1e-3, d), 50.0)

    def absorbs(K: float) -> bool:
        return bounce_energy(K, B, v0=v0, d=d).E_c_end >= 0.0

    lo, hi = bisect_boundary(absorbs, 0.8 * guess, 1.25 * guess, rel_tol)
    return math.sqrt(lo * hi)


def continuous_growth_rate(
    K: float, B: float, *, push: float = 1.0, duration: float = 3.0
) -> float:
    """Growth rate sigma [1/s] of the paddle against a CONTINUOUS wall (no sampling, no ZOH).

    The wall is MuJoCo's own passive joint spring (stiffness K [N/m], spring reference at the
    wall) and damper (b + B [Ns/m]), evaluated from the exact state inside every physics step
    (10 kHz; damping integrated implicitly). The same push test as :func:`push_growth_rate`.
    """
    robot = load_model("paddle")
    m = robot.new_mj_model()
    d = mujoco.MjData(m)
    jnt = int(m.dof_jntid[int(robot.dof_adr[0])])
    dof = int(robot.dof_adr[0])
    adr = int(robot.qpos_adr[0])
    mujoco.mj_resetData(m, d)
    d.qpos[:] = robot.qpos_start()
    mujoco.mj_forward(m, d)
    site = robot.ee_site_id
    z0 = float(d.site_xpos[site][2])
    q0 = float(d.qpos[adr])
    z_e = 0.0
    m.jnt_stiffness[jnt] = K
    m.qpos_spring[adr] = q0 + (z_e - z0)  # spring at rest on the wall surface
    m.dof_damping[dof] += B
    delta_eq = push / K
    d.qpos[adr] = q0 + (z_e - 1.5 * delta_eq) - z0
    d.qvel[:] = 0.0
    d.xfrc_applied[m.site_bodyid[site], 2] = -push
    mujoco.mj_forward(m, d)
    nsub = max(1, round(1e-3 / m.opt.timestep))
    n = round(duration / 1e-3)
    t = np.empty(n)
    delta = np.empty(n)
    for k in range(n):
        mujoco.mj_step(m, d, nstep=nsub)
        t[k] = d.time
        delta[k] = z_e - float(d.site_xpos[site][2])
    if not np.all(np.isfinite(delta)) or np.any(delta <= 0.0):
        return math.inf
    return growth_rate_from_trace(t, delta - delta_eq)
