"""The device non-idealities on the paddle against closed forms (docs/device.md, "Paddle checks").

Coulomb friction and quantization (Abbott & Okamura, IEEE T-RO 2005). With position
quantization D [m] the sampled wall force takes the levels K D n; a paddle pushed with a constant
force P can stand still at count n only if |P - K D n| <= f_c (the dry friction f_c [N] holds
the difference). The levels are K D apart, so a rest point exists for every push iff
K D / 2 <= f_c: K <= 2 f_c / D (:func:`~hule_viz.analysis.paddle.k_quantization`). Above it, a
push half-way between two levels has no rest point and the paddle keeps moving (the limit cycle
that friction removes below the bound). :func:`friction_slip` pushes at that worst case and
reports whether the paddle leaves its count; :func:`k_friction_sim` bisects K on it.

Two-mass paddle (Diaz & Gil, IEEE T-RO 2010: structural modes set the critical stiffness;
Colgate & Brown 1994: damping that is not collocated with the sensor). The paddle's 0.2 kg split
into a motor m_m (a rotor carrying it as armature; the encoder and the motor force act there)
and the link m_l (the handle, where the person pushes and where the physical damping b sits,
behind the transmission), joined by a spring k_t [N/m] with damping c_t [N s/m]. Stiff, it is
the rigid paddle (K < 2 b / T); soft, the wall's motor no longer feels b.
:func:`two_mass_matrix` is the ZOH-exact sampled loop with the wall on the motor's delayed
samples; :func:`k_stability_two_mass` its eigenvalue boundary, which falls as the transmission
mode sqrt(k_t (1/m_m + 1/m_l)) comes down toward the loop; :func:`k_two_mass_sim` the
simulated boundary (push growth rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from hule_viz.analysis.paddle.closed_forms import bisect_boundary, paddle_params
from hule_viz.analysis.paddle.experiments import _advance, _place, make_paddle_session

__all__ = [
    "TwoMass",
    "friction_slip",
    "k_friction_sim",
    "k_stability_two_mass",
    "k_two_mass_sim",
    "two_mass_matrix",
    "two_mass_session",
]

_TAU_MAX = 1000.0
"""The paddle motor's force limit [N] (models/paddle.xml): f_coulomb is a fraction of it."""


# --------------------------------------------------------------------------- friction
def friction_slip(K: float, f_c: float, D: float, *, n0: int = 40, duration: float = 1.0) -> float:
    """How far [counts] the paddle slips from rest under the worst-case push in ``duration``.

    K: wall stiffness [N/m]; f_c: Coulomb friction [N] (the LuGre model,
    :mod:`hule_viz.sim.friction`); D: encoder step [m]. No virtual damping, no delay. The
    closed form is for friction that sticks rigidly: the bristles' presliding displacement is
    set to D / 1000, so that a stuck paddle moves by a few thousandths of a count. The paddle
    starts at rest inside count n0 (force level K D n0) under the push P = K D (n0 + 1/2) [N],
    half-way to the next level: friction holds the K D / 2 difference iff K <= 2 f_c / D (it
    stays, ~0 counts); above, it slips into the next count (>= 0.5 counts).
    """
    s = make_paddle_session(
        K, 0.0, counts_per_rev=1,
        plant={"linear_resolution": D, "f_coulomb": f_c / _TAU_MAX, "z_presliding": D * 1e-3},
    )  # fmt: skip
    _place(s, n0 * D, 0.0)
    s.plant.set_push(-K * D * (n0 + 0.5) * s.wall.n)
    _advance(s, duration)
    return float(np.max(np.abs(s.trace["delta_true"] - n0 * D)) / D)


def k_friction_sim(f_c: float, D: float, *, rel_tol: float = 2e-3) -> float:
    """Simulated friction-quantization bound [N/m]: bisection of K on "stays inside its count"."""
    guess = 2.0 * f_c / D
    lo, hi = bisect_boundary(
        lambda K: friction_slip(K, f_c, D) < 0.25, 0.8 * guess, 1.25 * guess, rel_tol
    )
    return math.sqrt(lo * hi)


# --------------------------------------------------------------------------- two-mass paddle
@dataclass(frozen=True, slots=True)
class TwoMass:
    """The two-mass paddle: masses [kg], transmission [N/m], [N s/m], damping [N s/m]."""

    m_m: float
    m_l: float
    k_t: float
    c_t: float
    b_m: float
    """Viscous damping of the motor (collocated with the encoder) [N s/m]."""
    b_l: float
    """Viscous damping of the link (behind the transmission) [N s/m]."""

    @property
    def mode_hz(self) -> float:
        """Free transmission mode sqrt(k_t (1/m_m + 1/m_l)) / 2 pi [Hz]."""
        return math.sqrt(self.k_t * (1.0 / self.m_m + 1.0 / self.m_l)) / (2.0 * math.pi)


def two_mass(
    k_t: float, c_t: float = 0.0, motor_fraction: float = 0.5, link_damping: bool = True
) -> TwoMass:
    """The paddle (models/paddle.xml) split into motor and link at ``motor_fraction`` of m,
    its b on the link (``link_damping``) or on the motor."""
    pp = paddle_params()
    b_m, b_l = (0.0, pp.b) if link_damping else (pp.b, 0.0)
    return TwoMass(motor_fraction * pp.m, (1.0 - motor_fraction) * pp.m, k_t, c_t, b_m, b_l)


def two_mass_matrix(K: float, B: float, tm: TwoMass, T: float, d: int = 0) -> np.ndarray:
    """State matrix of the sampled two-mass paddle + wall, one period T [s] per step.

    State [x_m, v_m, x_l, v_l, x_m(k-1), ..., x_m(k-d-1)] (penetrations [m], rates [m/s]); the
    wall F_k = K x_m(k-d) + B (x_m(k-d) - x_m(k-d-1)) / T pushes the motor out, held by a ZOH.
    """
    Ac = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-tm.k_t / tm.m_m, -(tm.b_m + tm.c_t) / tm.m_m, tm.k_t / tm.m_m, tm.c_t / tm.m_m],
            [0.0, 0.0, 0.0, 1.0],
            [tm.k_t / tm.m_l, tm.c_t / tm.m_l, -tm.k_t / tm.m_l, -(tm.b_l + tm.c_t) / tm.m_l],
        ]
    )
    Bc = np.array([0.0, -1.0 / tm.m_m, 0.0, 0.0])
    aug = np.zeros((5, 5))
    aug[:4, :4] = Ac
    aug[:4, 4] = Bc
    E = scipy.linalg.expm(aug * T)
    Ad, Bd = E[:4, :4], E[:4, 4]
    n = 4 + d + 1
    A = np.zeros((n, n))
    i_d = 0 if d == 0 else 4 + d - 1
    i_d1 = 4 + d
    gain = np.zeros(n)
    gain[i_d] += K + B / T
    gain[i_d1] -= B / T
    A[:4, :4] = Ad
    A[:4, :] += np.outer(Bd, gain)
    A[4, 0] = 1.0
    for j in range(5, n):
        A[j, j - 1] = 1.0
    return A


def k_stability_two_mass(
    B: float, tm: TwoMass, T: float, d: int = 0, rel_tol: float = 1e-6
) -> float:
    """Smallest K [N/m] at which the sampled two-mass loop loses stability (scan + bisection)."""

    def rho(K: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(two_mass_matrix(K, B, tm, T, d)))))

    guess = max((tm.b_m + tm.b_l + B) / (T * (0.5 + d)), 1.0)
    lo, k = 0.0, 0.01 * guess
    while rho(k) < 1.0:
        lo, k = k, k + 0.01 * guess
        if k > 100.0 * guess:
            return math.inf
    hi = k
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if rho(mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _split_paddle(tm: TwoMass) -> object:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.body("paddle").mass = tm.m_l
        spec.joint("x").armature = tm.m_m

    return edit


def two_mass_session(K: float, B: float, tm: TwoMass, *, d: int = 0) -> object:
    """A paddle Session on the two-mass paddle (rotor = motor, link = handle), RK4 physics."""
    s = make_paddle_session(
        K, B, d=d, plant={"k_j": tm.k_t, "c_j": tm.c_t}, edit=_split_paddle(tm),  # type: ignore[arg-type]
    )  # fmt: skip
    m, plant = s.plant.m, s.plant
    m.dof_damping[int(plant.motor_vadr[0])] = tm.b_m  # the device put b on the motor side
    m.dof_damping[int(plant.link_vadr[0])] = tm.b_l
    return s


def two_mass_growth(
    K: float, B: float, tm: TwoMass, *, d: int = 0, push: float = 1.0, duration: float = 4.0
) -> float:
    """Growth rate [1/s] of the two-mass paddle's contact oscillation under a push on the link.

    Near the boundary the critical mode can be the lightly damped transmission mode, whose rate
    is a fraction of 1/s while the contact mode decays faster; the rate is therefore the log
    ratio of the RMS deviation (link penetration minus push / K) over the last and the middle
    third of ``duration`` [s] (where the slowest mode dominates), not a peak fit. +inf if the
    paddle left the wall (the link, or the motor whose encoder the wall reads: a soft
    transmission lets the motor bounce off while the link stays in) or diverged.
    """
    s = two_mass_session(K, B, tm, d=d)
    _place(s, 1.5 * push / K, 0.0)  # type: ignore[arg-type]
    s.plant.set_push(-push * s.wall.n)  # type: ignore[attr-defined]
    _advance(s, duration)  # type: ignore[arg-type]
    tr = s.trace  # type: ignore[attr-defined]
    delta = tr["delta_true"]
    if s.diverged or np.any(delta <= 0.0) or np.any(tr["delta"] <= 0.0):  # type: ignore[attr-defined]
        return math.inf
    e = delta - push / K
    n = len(e) // 3
    r_mid = float(np.sqrt(np.mean(e[n : 2 * n] ** 2)))
    r_end = float(np.sqrt(np.mean(e[2 * n :] ** 2)))
    return math.log(r_end / r_mid) / (duration / 3.0)


def k_two_mass_sim(
    B: float, tm: TwoMass, *, d: int = 0, rel_tol: float = 5e-3, duration: float = 4.0
) -> float:
    """Simulated stability boundary [N/m] of the two-mass paddle (bisection on growth sign).

    ``duration`` [s] of each trial: a critical transmission mode that grows at a fraction of
    1/s needs longer trials than the contact mode's decay takes to fade (8 s at k_t = 2e4 N/m).
    """
    guess = k_stability_two_mass(B, tm, 1e-3, d)
    lo, hi = bisect_boundary(
        lambda K: two_mass_growth(K, B, tm, d=d, duration=duration) < 0.0,
        0.8 * guess, 1.25 * guess, rel_tol,
    )  # fmt: skip
    return math.sqrt(lo * hi)
