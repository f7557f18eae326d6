"""The virtual environment: a unilateral planar wall, its damping element, and its energy.

Paper eq. 27-33. The wall is the half-space n.x < z_e (n the outward unit normal). Its
penetration is delta = z_e - n.x [m], penetration velocity v = d(delta)/dt and acceleration
a = d(v)/dt. The contact force, pushing the handle out along n, is

    f_c = f_s + f_damp,   f_s = k_e delta                    (eq. 28, 32)
    f_damp = m_e a, m_e = m_d if a v >= 0 else 0             (n = 1, varying virtual mass, eq. 29)
    f_damp = b_e v                                           (n = 2, virtual damping, eq. 31)

while delta > 0, else 0. A wall cannot pull, so f_c is clipped at 0 from below (the paper does
not say; a real unilateral wall does this). Everything is computed from SAMPLED signals at the
control rate, as on the device: delta from the quantized encoders through the kinematics, v by
a backward difference. The acceleration a of eq. 29 has three estimators
(``PlantConfig.accel_estimator``, docs/device.md):

- ``filtered``: double backward difference, first-order low-pass at ``EnvConfig.accel_filter_hz``
  (a double difference of encoder counts is mostly noise); lags about T + 1/(2 pi f_a);
- ``kalman``: steady-state Kalman filter on the sampled penetration with a white-jerk model
  (state delta, v, a; jerk std ``kalman_jerk`` [m/s^3], measurement std ``kalman_pos_noise``
  [m]): a model-free, low-lag differentiator whose fixed gains come from the discrete Riccati
  equation;
- ``accelerometer``: the handle's true acceleration along the normal (mean over the last
  period, from the plant) plus seeded Gaussian noise ``accel_noise`` [m/s^2] and a bias
  ``accel_bias`` [m/s^2].

The force is then held by the zero-order hold for one period.

Energy (eq. 27): E_c(t) = int f_c v dt, the energy the environment has absorbed; passive while
E_c >= 0. Because f_c is constant over each period, int f_c v dt over the period equals
f_c,k (delta(t_k+1) - delta(t_k)) exactly, with delta the TRUE penetration (MuJoCo's state):
the port energy, a view only a simulation has. ``E_meas`` is the same integral on the signals
the device has, the MEASURED penetration the wall force is computed from and the force
commanded: the force held over the last interval times the sampled penetration change over
that interval, E_meas(k) = sum_j f_c,j-1 (delta_j - delta_j-1). It is what the device's own
passivity observer computes and what the paper plots (Fig. 4). On a rigid device with
link-side encoders the two agree in sign and verdict on a wall well inside its limit; near the
limit the measured one also books the sampling's own leak (the held force against the sampled
steps), so it is the stricter. On a compliant device with motor-side encoders they differ by
what the transmissions store and return (docs/lessons.md).

When the device's safety layer cuts the drives (:mod:`hule_viz.sim.safety`), :meth:`mute`
silences the wall: it renders no force, so both energies stop moving.

TDPA (Hannaford & Ryu, IEEE T-RA 2002; docs/theory.md, "TDPA") as a fourth element: a passivity
observer on this port and a variable damper alpha that removes observed generated energy.
On a sampled device the force computed at step j is held over the NEXT interval, so the
observer pairs each held force with the displacement that followed it,
E_obs(k) = T sum_{j<=k} f_out(j-1) v(j) (the energy really exchanged, output clipping
included), and predicts the coming interval with the spring force: E(k) = E_obs(k) +
T f_s(k) v(k). The passivity controller then adds alpha(k) = -E(k) / (T v(k)^2) when E(k) < 0,
saturated at ``tdpa_alpha_max`` and off for |v| below ``tdpa_v_min`` (Hannaford & Ryu's
E(n) = T sum f v + T sum alpha v^2, written with the held forces). Pairing f(k) with the
backward-difference v(k) instead, as a continuous-time reading suggests, makes a pure sampled
spring look passive (E = k/2 delta^2 + k/2 sum d(delta)^2 >= 0) and the damper never acts. On
leaving the wall the observer keeps its deficit but not its surplus, E_obs <- min(E_obs, 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hule_viz.config import EnvConfig
from hule_viz.plant_config import PlantConfig

__all__ = ["EnvStep", "VirtualWall", "passivity_tolerance", "spring_energy"]



def spring_energy(k_e: Any, delta: Any) -> Any:
    """The energy stored in the wall's spring, 0.5 k_e delta^2 [J] at penetration delta [m]
    (a number or an array)."""
    return 0.5 * k_e * delta * delta


def passivity_tolerance(eps_min: float, eps_fraction: float, spring_peak: Any) -> Any:
    """The passivity test's tolerance eps = max(eps_min, eps_fraction x the peak energy stored
    in the wall's spring) [J] (eq. 27 read with a tolerance, docs/theory.md): a number, or an
    array where ``spring_peak`` is one (the running peak of a trace)."""
    if isinstance(spring_peak, np.ndarray):
        return np.maximum(eps_min, eps_fraction * spring_peak)
    return max(eps_min, eps_fraction * spring_peak)

@dataclass(slots=True)
class EnvStep:
    """The environment's output at one control instant (all scalars along the normal)."""

    f_c: float
    """Contact force magnitude pushing out along n [N] (held for one period)."""
    delta: float
    """Sampled penetration [m] (> 0 in contact)."""
    v: float
    """Sampled penetration velocity [m/s]."""
    a: float
    """Filtered sampled penetration acceleration [m/s^2]."""
    f_s: float
    """Spring part k_e delta [N]."""
    f_damp: float
    """Damping-element part [N] (incl. the TDPA damper)."""
    in_contact: bool


class VirtualWall:
    """Wall + damping element + energy bookkeeping. One instance per session."""

    def __init__(
        self,
        cfg: EnvConfig,
        z_e: float,
        T: float,
        enabled: bool = True,
        *,
        plant: PlantConfig | None = None,
    ) -> None:
        """``plant`` selects the acceleration estimator (default: ``filtered``)."""
        self.cfg = cfg
        self.T = T
        self.enabled = enabled
        self.plant = plant if plant is not None else PlantConfig()
        self.estimator = self.plant.accel_estimator
        if self.estimator == "kalman":
            self._kf_F, self._kf_K = kalman_gains(
                T, self.plant.kalman_jerk, self.plant.kalman_pos_noise
            )
        self.z_e = float(z_e)
        n = np.asarray(cfg.normal, dtype=float)
        self.n = n / np.linalg.norm(n)
        self._n6 = np.concatenate([self.n, np.zeros(3)])
        fc = cfg.accel_filter_hz
        self._beta = 1.0 - math.exp(-2.0 * math.pi * fc * T) if fc > 0 else 1.0
        self.tdpa_v_min = 1e-4
        """Below this sampled speed [m/s] the TDPA damper is off (guard against 1/v^2)."""
        self.reset()

    def reset(self, x_true: np.ndarray | None = None, x_meas: np.ndarray | None = None) -> None:
        """Clear histories and energies; ``x_*`` prime the difference filters [m]."""
        self._delta_prev = self.penetration(x_meas) if x_meas is not None else None
        self._v_prev = 0.0
        self._a_f = 0.0
        self._f_held = 0.0
        self._delta_true = self.penetration(x_true) if x_true is not None else 0.0
        self.E_c = 0.0
        self.E_meas = 0.0
        self.muted = False
        self.E_min = 0.0
        self.E_spring_peak = 0.0
        self.delta_max = 0.0
        self.f_max = 0.0
        self._po = 0.0  # TDPA observer: energy exchanged so far [J]
        self._alpha = 0.0
        self._kf_x = np.array([self._delta_prev or 0.0, 0.0, 0.0])
        self._acc_rng = np.random.default_rng(self.plant.noise_seed + 1)

    def penetration(self, x: np.ndarray) -> float:
        """delta = z_e - n.x [m]."""
        return self.z_e - float(self.n @ x)

    def wrench(self, f_c: float) -> np.ndarray:
        """World wrench (6,) [N, N m] on the handle for contact force ``f_c`` [N]."""
        return self._n6 * f_c

    def update(self, x_meas: np.ndarray, acc: np.ndarray | None = None) -> EnvStep:
        """Compute the contact force from the sampled end-effector position ``x_meas`` [m].

        ``acc``: the plant's handle acceleration (3,) [m/s^2] (world), used by the
        ``accelerometer`` estimator (without it, that estimator reads 0 plus its noise).
        """
        cfg = self.cfg
        T = self.T
        delta = self.penetration(x_meas)
        if self._delta_prev is None:
            self._delta_prev = delta
            self._kf_x[0] = delta
        v = (delta - self._delta_prev) / T
        if self.estimator == "filtered":
            a_raw = (v - self._v_prev) / T
            self._a_f += self._beta * (a_raw - self._a_f)
            a = self._a_f
        elif self.estimator == "kalman":
            x = self._kf_F @ self._kf_x
            x += self._kf_K * (delta - x[0])
            self._kf_x = x
            a = float(x[2])
        else:
            a = self._accelerometer(acc)
        self._delta_prev = delta
        self._v_prev = v
        in_contact = self.enabled and delta > 0.0
        f_s = f_damp = 0.0
        if in_contact:
            f_s = cfg.k_e * delta
            el = cfg.element
            if el == "damping":
                f_damp = cfg.b_e * v
            elif el == "mass":
                f_damp = cfg.m_d * a if a * v >= 0.0 else 0.0  # eq. 29: m_e switch
            elif el == "tdpa":
                f_damp = self._tdpa(f_s, v)
        elif cfg.element == "tdpa":
            self._po = min(self._po, 0.0)  # keep unpaid deficits, forget surplus
            self._alpha = 0.0
        f_c = max(0.0, f_s + f_damp) if in_contact and not self.muted else 0.0
        self.E_meas += self._f_held * v * T  # the force held over the interval just measured
        self._f_held = f_c
        self.f_max = max(self.f_max, f_c)
        if delta > self.delta_max:
            self.delta_max = delta
        return EnvStep(f_c, delta, v, a, f_s, f_damp, in_contact)

    def mute(self) -> None:
        """Render no force from now on (the drives were cut), until :meth:`reset`."""
        self.muted = True
        self._f_held = 0.0

    def _accelerometer(self, acc: np.ndarray | None) -> float:
        """Penetration acceleration -n.a [m/s^2] from the handle accelerometer (+ noise, bias)."""
        p = self.plant
        a = -float(self.n @ acc) if acc is not None else 0.0
        if p.accel_noise > 0.0:
            a += p.accel_noise * float(self._acc_rng.standard_normal())
        return a + p.accel_bias

    def _tdpa(self, f_s: float, v: float) -> float:
        T = self.T
        self._po += self._f_held * v * T  # the last interval's exchanged energy
        E = self._po + T * f_s * v  # ... plus the coming interval's, predicted
        alpha = 0.0
        if E < 0.0 and abs(v) > self.tdpa_v_min:
            alpha = min(-E / (T * v * v), self.cfg.tdpa_alpha_max)
        self._alpha = alpha
        return alpha * v

    def integrate_energy(self, x_true_next: np.ndarray) -> float:
        """Add f_c,k (delta(t_k+1) - delta(t_k)) with the TRUE penetration; returns E_c [J]."""
        d_next = self.penetration(x_true_next)
        self.E_c += self._f_held * (d_next - self._delta_true)
        self._delta_true = d_next
        if self.E_c < self.E_min:
            self.E_min = self.E_c
        if d_next > 0.0 and self.enabled:
            e_spring = spring_energy(self.cfg.k_e, d_next)
            if e_spring > self.E_spring_peak:
                self.E_spring_peak = e_spring
        return self.E_c

    @property
    def delta_true(self) -> float:
        """The true penetration at the last :meth:`integrate_energy` [m]."""
        return self._delta_true

    @property
    def eps(self) -> float:
        """Passivity tolerance [J]: max(eps_min, eps_fraction x peak stored spring energy)."""
        return passivity_tolerance(self.cfg.eps_min, self.cfg.eps_fraction, self.E_spring_peak)

    @property
    def passive(self) -> bool:
        """min_t E_c(t) >= -eps (docs/theory.md, "Passivity and stability verdicts")."""
        return self.E_min >= -self.eps

    @property
    def alpha(self) -> float:
        """Current TDPA damping [Ns/m]."""
        return self._alpha


def kalman_gains(T: float, jerk: float, pos_noise: float) -> tuple[np.ndarray, np.ndarray]:
    """(F (3, 3), K (3,)): transition and steady-state Kalman gain of the white-jerk model.

    State (delta [m], v [m/s], a [m/s^2]), one step T [s]; the jerk is a white sequence of std
    ``jerk`` [m/s^3] held over each period (process noise G G^T jerk^2, G = (T^3/6, T^2/2, T)),
    the measurement is delta with std ``pos_noise`` [m]. K solves the discrete Riccati equation.
    """
    F = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    G = np.array([T**3 / 6.0, 0.5 * T * T, T])
    Q = np.outer(G, G) * jerk * jerk
    H = np.array([[1.0, 0.0, 0.0]])
    R = np.array([[pos_noise * pos_noise]])
    import scipy.linalg  # here: only this estimator needs it (a tenth of a second to import)

    P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
    K = (P @ H.T / (H @ P @ H.T + R)).ravel()
    return F, K
