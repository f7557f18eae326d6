"""The device's safety layer: a latched cut of the drives (docs/device.md, "Safety layer").

A real haptic device does not stop at a numerical overflow: when its loop goes unstable its
drives saturate, it buzzes, and its safety layer cuts the motors. This module is that layer's
rule, evaluated once per control period on the signals the device has (the commanded wall force
and torques, the encoder readings), in the order a drive's supervisor checks them:

1. handle force: the commanded contact force |f_c| > ``f_cut`` [N];
2. joint speed: the encoder speed averaged over :data:`SPEED_WINDOW`,
   max_i |q_i(k) - q_i(k-m)| / (m T) > ``qd_cut`` [rad/s] with m = SPEED_WINDOW / T (the
   sampled, quantized readings; an over-speed check on the mean speed, so that the ringing of a
   compliant transmission, a few hundredths of a radian at 100-400 Hz, does not trip it while
   a runaway does);
3. torque saturation: a joint's applied torque held at its limit tau_max,i for ``t_sat_cut``
   [s] without a break (the I^2 t protection of a drive, in its simplest form).

The first period that trips any of them latches the cut: the session then commands no torque,
engages the drives' dynamic brake (``PlantConfig.b_brake``), the wall renders nothing, and the
arm comes to rest in the cuffs; a reset re-arms the layer.

:func:`scan` is the one implementation of the rule. The session calls it on each committed
trace row; the lockstep batch calls it on a finished trial's rows (a Z-width trial ends at its
cut, so both paths judge the same rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hule_viz._jit import njit

__all__ = [
    "CUT_FORCE",
    "CUT_SATURATION",
    "CUT_SPEED",
    "SPEED_WINDOW",
    "SafetyLayer",
    "cut_reason",
    "scan",
]

CUT_NONE, CUT_FORCE, CUT_SPEED, CUT_SATURATION = range(4)

SPEED_WINDOW = 0.01
"""The over-speed check's averaging window [s] (see the module docstring)."""


@njit(cache=True)
def scan(  # type: ignore[no-untyped-def]
    rows, c_f, c_tau, c_q, n, tau_max, f_cut, qd_cut, n_sat, T, q_hist, sat, head
):
    """The first row of ``rows`` (k, width) that trips the layer: (index or -1, code, value).

    Columns: ``c_f`` the commanded contact force [N], ``c_tau`` the first of ``n`` applied
    torques [N m], ``c_q`` the first of ``n`` encoder readings [rad] ([m] on a slide joint).
    State carried from row to row (updated in place up to the returned row): ``q_hist`` (m, n)
    the last m readings (a ring), ``head`` (2,) int64 its next slot and how many readings it
    holds, ``sat`` (n,) int64 periods at saturation so far. ``value`` is the quantity that
    tripped: the force [N], the mean speed [rad/s] or the time at saturation [s].
    """
    m = q_hist.shape[0]
    for k in range(rows.shape[0]):
        r = rows[k]
        f = abs(r[c_f])
        if f > f_cut:
            return k, CUT_FORCE, f
        h = head[0]
        if head[1] == m:  # q_hist[h] is the reading m periods ago
            vmax = 0.0
            for i in range(n):
                v = abs(r[c_q + i] - q_hist[h, i]) / (m * T)
                if v > vmax:
                    vmax = v
            if vmax > qd_cut:
                return k, CUT_SPEED, vmax
        for i in range(n):
            q_hist[h, i] = r[c_q + i]
        head[0] = (h + 1) % m
        if head[1] < m:
            head[1] += 1
        for i in range(n):
            if abs(r[c_tau + i]) >= tau_max[i] * (1.0 - 1e-12):
                sat[i] += 1
                if sat[i] >= n_sat:
                    return k, CUT_SATURATION, sat[i] * T
            else:
                sat[i] = 0
    return -1, CUT_NONE, 0.0


def cut_reason(code: int, value: float, limits: SafetyLayer) -> str:
    """The sentence the page and the summary show for a cut of ``code`` at ``value``."""
    if code == CUT_FORCE:
        return f"|f_c| {value:.1f} N > {limits.f_cut:g} N"
    if code == CUT_SPEED:
        return f"joint speed {value:.2f} rad/s > {limits.qd_cut:g} rad/s (mean over 10 ms)"
    if code == CUT_SATURATION:
        return f"a drive held at its torque limit for {1e3 * value:.0f} ms"
    return ""


@dataclass
class SafetyLayer:
    """The limits and the carried state of one session's safety layer (see the module)."""

    f_cut: float
    """Handle force limit [N]."""
    qd_cut: float
    """Joint speed limit [rad/s]."""
    t_sat_cut: float
    """Time at torque saturation before the cut [s]."""
    T: float
    """Control period [s]."""
    tau_max: np.ndarray
    """Per-joint torque limits (n,) [N m]."""

    def __post_init__(self) -> None:
        self.tau_max = np.ascontiguousarray(self.tau_max, dtype=float)
        self.n_sat = max(1, round(self.t_sat_cut / self.T))
        self.reset()

    def reset(self) -> None:
        """Re-arm: forget the carried readings and saturation counts."""
        n = self.tau_max.size
        m = max(1, round(SPEED_WINDOW / self.T))
        self.q_hist = np.zeros((m, n))
        self.sat = np.zeros(n, dtype=np.int64)
        self.head = np.zeros(2, dtype=np.int64)

    def check(
        self, rows: np.ndarray, c_f: int, c_tau: int, c_q: int
    ) -> tuple[int, str] | None:
        """(row index, reason) of the first of ``rows`` (k, width) that trips, else None."""
        k, code, value = scan(
            rows, c_f, c_tau, c_q, self.tau_max.size, self.tau_max, self.f_cut, self.qd_cut,
            self.n_sat, self.T, self.q_hist, self.sat, self.head,
        )  # fmt: skip
        if k < 0:
            return None
        return int(k), cut_reason(int(code), float(value), self)
