"""The 1-DoF paddle: closed-form Z-width bounds of a sampled virtual wall, and the experiments
that check them (THEORY section 5).

The device is a mass m [kg] with physical viscous damping b [Ns/m] (``models/paddle.xml``:
0.2 kg, 1 Ns/m, no gravity) driven by a force motor. The wall, in penetration coordinates
delta = z_e - z [m], is computed from the SAMPLED position (period T [s], d samples of delay)
and held by a zero-order hold:

    F_k = -(K delta_{k-d} + B (delta_{k-d} - delta_{k-d-1}) / T)

Closed forms (THEORY section 5):

- stability of the device in contact (Gil et al., IEEE TCST 2004; Hulin et al., IEEE TCST
  2014): K < (b + B) / (T (1/2 + d))  -> :func:`k_stability`;
- passivity of device + wall as the person feels it (Colgate & Schenkel 1997; Hulin et al.):
  b > K T (d + 1/2) + |B|  -> :func:`k_passivity_device`;
- passivity at the virtual environment's own port, where the paper's E_c (eq. 27) is measured
  and b does not appear: roughly B > K T (d + 1/2), i.e. K < 2 B / T for d = 0
  -> :func:`k_passivity_port`;
- quantization (Abbott & Okamura, IEEE T-RO 2005): K < min(2 b / T, 2 f_c / D)
  -> :func:`k_quantization`.

:func:`k_stability_exact` finds the exact boundary of the sampled closed loop by an eigenvalue
scan (ZOH-discretized mass-damper, the wall law, the delay line).

The experiments run the real :class:`~hule_viz.session.Session` (model ``paddle``, controller
``render``: tau = J^T f_c) with a constant push and read the true penetration:

- :func:`push_growth_rate`: the decay/growth rate sigma [1/s] of the contact oscillation under
  a constant 1 N push (log-linear fit of the oscillation's peaks after the initial transient);
  :func:`k_stability_sim` bisects K on the sign of sigma;
- :func:`bounce_energy`: E_c after a single bounce at v0 = 0.1 m/s with no push;
  :func:`k_bounce_sim` bisects K on its sign;
- :func:`continuous_growth_rate`: the same paddle with a CONTINUOUS wall (MuJoCo's passive
  joint spring and damper, evaluated from the exact state at every physics step, no sampling,
  no ZOH), which has no finite boundary.

Encoder quantization is off (``counts_per_rev = 0``) in these checks by default: the closed
forms are for an unquantized loop, and with no Coulomb friction a quantized loop keeps a limit
cycle of a few counts at any K (Abbott & Okamura: 2 f_c / D = 0). ``counts_per_rev > 0`` runs the
same checks quantized (the paddle's linear scale: 1 um per count); with a 1 N push (static
penetration ~500 counts) the measured growth rates change by < 0.005 1/s, so the boundary moves
by well under 1 %.

The experiments integrate the physics between samples with RK4 (see
:func:`make_paddle_session` for why).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from hule_viz.config import SessionConfig
from hule_viz.session import Session

__all__ = [
    "PaddleParams",
    "bisect_boundary",
    "bounce_energy",
    "closed_loop_matrix",
    "continuous_growth_rate",
    "growth_rate_from_trace",
    "k_bounce_sim",
    "k_passivity_device",
    "k_passivity_port",
    "k_quantization",
    "k_stability",
    "k_stability_exact",
    "k_stability_sim",
    "make_paddle_session",
    "paddle_params",
    "push_growth_rate",
    "spectral_radius",
]

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- closed forms
def k_stability(b: float, B: float, T: float, d: int = 0) -> float:
    """Stability bound K < (b + B) / (T (1/2 + d)) [N/m] (Gil et al. 2004; Hulin et al. 2014).

    b: physical damping [Ns/m]; B: virtual damping [Ns/m]; T: sample period [s]; d: delay
    [samples].
    """
    return max(0.0, (b + B) / (T * (0.5 + d)))


def k_passivity_device(b: float, B: float, T: float, d: int = 0) -> float:
    """Colgate-Schenkel / Hulin passivity bound b > K T (d + 1/2) + |B|, solved for K [N/m].

    The passivity of device + wall at the person's port (the device's b helps); 0 when
    |B| >= b. Exact for B <= 0, sufficient for B > 0.
    """
    return max(0.0, (b - abs(B)) / (T * (d + 0.5)))


def k_passivity_port(B: float, T: float, d: int = 0) -> float:
    """Passivity at the virtual environment's port (the paper's E_c): K < B / (T (d + 1/2)) [N/m].

    The w -> 0 limit of Colgate's expression with b = 0: 2 B / T for d = 0. A sampled spring
    alone (B = 0) returns a little energy on every contact, so the bound is 0.
    """
    return max(0.0, B / (T * (d + 0.5)))


def k_quantization(b: float, T: float, f_c: float, D: float) -> float:
    """Abbott & Okamura (2005): K < min(2 b / T, 2 f_c / D) [N/m].

    f_c: Coulomb friction [N]; D: encoder resolution [m/count].
    """
    return min(2.0 * b / T, 2.0 * f_c / D if D > 0 else math.inf)


@dataclass(frozen=True, slots=True)
class PaddleParams:
    """The paddle's physics, read from its MJCF."""

    m: float
    """Moving mass [kg]."""
    b: float
    """Physical viscous damping [Ns/m]."""


def paddle_params() -> PaddleParams:
    """m [kg] and b [Ns/m] of ``models/paddle.xml`` (the slide joint's body and damping)."""
    from hule_viz.model import load_model

    robot = load_model("paddle")
    mm = robot.mj_model
    dof = int(robot.dof_adr[0])
    body = int(mm.dof_bodyid[dof])
    m = float(mm.body_mass[body] + mm.dof_armature[dof])
    return PaddleParams(m=m, b=float(mm.dof_damping[dof]))


def closed_loop_matrix(K: float, B: float, m: float, b: float, T: float, d: int = 0) -> np.ndarray:
    """State matrix of the sampled paddle + wall, one period T [s] per step.

    State [delta_k, v_k, delta_{k-1}, ..., delta_{k-d-1}] (penetration [m], its rate [m/s]):
    the mass-damper m delta'' + b delta' = -F is ZOH-discretized exactly, and
    F_k = K delta_{k-d} + B (delta_{k-d} - delta_{k-d-1}) / T (the wall law, d samples late).
    """
    Ac = np.array([[0.0, 1.0], [0.0, -b / m]])
    Bc = np.array([[0.0], [1.0 / m]])
    aug = np.zeros((3, 3))
    aug[:2, :2] = Ac
    aug[:2, 2:] = Bc
    E = scipy.linalg.expm(aug * T)
    Ad, Bd = E[:2, :2], E[:2, 2]
    n = 2 + d + 1  # delta_k, v_k, delta_{k-1} .. delta_{k-d-1}
    A = np.zeros((n, n))
    # the force uses delta_{k-d} and delta_{k-d-1}: index of delta_{k-j} is 0 for j = 0, else 1 + j
    i_d = 0 if d == 0 else 1 + d
    i_d1 = 1 + d + 1
    gain = np.zeros(n)
    gain[i_d] += K + B / T
    gain[i_d1] -= B / T
    A[:2, :2] = Ad
    A[:2, :] -= np.outer(Bd, gain)  # u = -F
    A[2, 0] = 1.0  # delta_{k-1} <- delta_k
    for j in range(3, n):
        A[j, j - 1] = 1.0
    return A


def spectral_radius(K: float, B: float, m: float, b: float, T: float, d: int = 0) -> float:
    """Largest eigenvalue magnitude of :func:`closed_loop_matrix` (< 1: asymptotically stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(K, B, m, b, T, d)))))


def k_stability_exact(
    B: float, m: float, b: float, T: float, d: int = 0, rel_tol: float = 1e-7
) -> float:
    """Exact stability boundary [N/m] of the sampled closed loop (eigenvalue scan + bisection).

    Scans K upward from 0 in steps of 2 % of the closed form until the spectral radius reaches
    1, then bisects to ``rel_tol``.
    """
    guess = max(k_stability(b, B, T, d), 1.0)
    lo, k = 0.0, 0.02 * guess
    while spectral_radius(k, B, m, b, T, d) < 1.0:
        lo, k = k, k + 0.02 * guess
        if k > 100.0 * guess:
            return math.inf
    hi = k
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if spectral_radius(mid, B, m, b, T, d) < 1.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------- search
def bisect_boundary(
    ok: Callable[[float], bool], lo: float, hi: float, rel_tol: float, max_expand: int = 12
) -> tuple[float, float]:
    """(k_ok, k_bad): the largest K found with ``ok(K)`` and the smallest without, k_bad/k_ok - 1
    <= rel_tol. The bracket [lo, hi] is widened geometrically (x 1.5) until ok(lo) and not ok(hi).

    Assumes the ok set is an interval [0, K*) (checked elsewhere, not here).
    """
    n = 0
    while not ok(lo):
        hi, lo = lo, lo / 1.5
        n += 1
        if n > max_expand:
            return 0.0, hi
    n = 0
    while ok(hi):
        lo, hi = hi, hi * 1.5
        n += 1
        if n > max_expand:
            return hi, math.inf
    while hi / lo - 1.0 > rel_tol:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


# --------------------------------------------------------------------------- experiments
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
) -> Session:
    """A paddle Session (controller ``render``), wall plane at z_e = 0 m, normal +z.

    K: wall stiffness [N/m]; B: virtual damping b_e [Ns/m] (element ``damping``); m_d: varying
    virtual mass [kg] (element ``mass``); d: measurement delay [samples]; T: sample period [s].

    integrator: MuJoCo integrator of the physics between samples. ``RK4`` (default here)
    integrates the mass-damper between samples to O(h^4) so the loop is the sampled system of
    the closed forms. The MJCF's ``implicitfast`` (semi-implicit Euler) updates the position with
    the NEW velocity, a lead of h / 2 (h = T / substeps) that shortens the ZOH's effective lag
    from T / 2 to (T - h) / 2: it moves the stability boundary up by T / (T - h) (+11 % at 10
    substeps), measured by ``benchmarks/paddle.py``.
    """
    cfg = SessionConfig(model="paddle", scenario="wall", controller="vdc", t_f=1.0, t_reg=0.0)
    cfg.env.k_e = float(K)
    cfg.env.b_e = float(B)
    cfg.env.m_d = float(m_d)
    cfg.env.element = element  # type: ignore[assignment]
    cfg.env.z_e = 0.0
    if eps_fraction is not None:
        cfg.env.eps_fraction = eps_fraction
    if eps_min is not None:
        cfg.env.eps_min = eps_min
    cfg.plant.counts_per_rev = counts_per_rev
    cfg.plant.delay = d
    cfg.plant.T = T
    cfg.plant.substeps = substeps
    session = Session(cfg)
    session.plant.m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    _reprime(session)
    return session


def _reprime(session: Session) -> None:
    """Re-prime the wall's difference filters after the plant's integrator was changed.

    The plant itself follows the sampled-data model of THEORY section 5 (a delay of exactly d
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
    plant.d.qvel[int(robot.dof_adr[0])] = -v_pen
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
    """Envelope growth rate [1/s] (> 0 unstable); +inf if the paddle left the wall."""
    left_contact: bool
    diverged: bool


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
) -> Growth:
    """Constant push ``push`` [N] into the wall: growth rate of the contact oscillation.

    The paddle starts at rest at 1.5 x the static penetration push / K (a step of half the static
    penetration), so it stays in contact unless the oscillation grows. sigma from
    :func:`growth_rate_from_trace` on the true penetration minus push / K over ``duration`` [s].
    """
    s = make_paddle_session(
        K, B, d=d, counts_per_rev=counts_per_rev, element=element, m_d=m_d, integrator=integrator
    )
    delta_eq = push / K
    _place(s, 1.5 * delta_eq, 0.0)
    s.plant.set_push(-push * s.wall.n)
    _advance(s, duration)
    tr = s.trace
    t, delta = tr["t"], tr["delta_true"]
    left = bool(np.any(delta <= 0.0))
    diverged = bool(s.diverged)
    if left or diverged:
        return Growth(math.inf, left, diverged)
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
    """The session's verdict: E_c_min >= -eps."""
    eps: float
    """The session's tolerance [J]."""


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
) -> Bounce:
    """A single bounce: the paddle starts ``gap`` [m] above the wall at ``v0`` [m/s], no push.

    Runs until it has left the wall (contact lasts pi sqrt(m / K), ~60 ms at K = 500 N/m).
    """
    s = make_paddle_session(
        K, B, d=d, element=element, m_d=m_d, counts_per_rev=counts_per_rev,
        eps_fraction=eps_fraction, eps_min=eps_min,
    )  # fmt: skip
    _place(s, -gap, v0)
    pp = paddle_params()
    duration = gap / v0 + 2.0 * math.pi * math.sqrt(pp.m / max(K, 1.0)) + 0.02
    _advance(s, min(duration, 2.0))
    w = s.wall
    return Bounce(float(w.E_c), float(w.E_min), float(w.E_spring_peak), bool(w.passive), w.eps)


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
    from hule_viz.model import load_model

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
