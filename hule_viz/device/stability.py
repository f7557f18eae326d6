"""Stable wall stiffness of the simulated paddle against the link's delay (the lesson "your
cable's delay"), measured on the lock-step device and set against the closed form.

Closed form (Gil, Avello, Rubio, Florez, IEEE TCST 2004; docs/theory.md): the sampled wall
F_k = K x_{k-d} + B (x_{k-d} - x_{k-d-1}) / T on a mass-damper (m, b) is stable while
K < (b + B) / (T (1/2 + d)).

Hand mode: the host renders the wall from each state report and sends the force back; the loop's
delay is d = 1 + the link delay in periods (the firmware applies a command at its next tick).
Local mode: the firmware renders the wall itself at 1 kHz, d = 0 whatever the link.
Measurement: the hand pushes with a constant force into the wall at x_e = 0; the contact's
oscillation about its equilibrium grows or decays; the growth rate's sign is bisected in K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hule_viz.device import frames as fr
from hule_viz.device.lockstep import LockstepDevice
from hule_viz.device.remote import FramedDevice

__all__ = ["DelayPoint", "closed_form_k", "delay_table", "growth_rate", "stable_k"]


def closed_form_k(b: float, B: float, T: float, d: float) -> float:
    """K < (b + B) / (T (1/2 + d)) [N/m]; b, B [N s/m], T [s], d [periods]."""
    return (b + B) / (T * (0.5 + d))


def growth_rate(
    K: float,
    *,
    mode: str = "hand",
    delay: int = 0,
    B: float = 0.0,
    mass: float = 0.1,
    damping: float = 1.0,
    push: float = 0.3,
    duration: float = 2.0,
) -> float:
    """Growth rate [1/s] of the contact oscillation (> 0: unstable) at wall stiffness K [N/m].

    ``delay``: device -> host link delay [periods] (hand mode; local mode ignores it as the
    firmware does). The paddle starts 20 % deeper than its equilibrium push / K.
    """
    sim = LockstepDevice(
        delay_up=delay, mass=mass, damping=damping, res=0.0,
        max_force=100.0, max_stiffness=1e6, max_damping=1e3, contact_force=1e3,
    )  # fmt: skip
    dev = FramedDevice(sim, clock=sim.clock, wait=sim.idle_wait)
    dev.open()
    x_eq = push / K
    sim.paddle.x, sim.paddle.v, sim.paddle.push = 1.2 * x_eq, 0.0, push
    T = sim.T
    n = round(duration / T)
    xs = np.empty(n)
    if mode == "local":
        wall = fr.WallPayload(0.0, K, B, 0.0, 100.0, 1, 10)
        for k in range(n):
            if k % 10 == 0:  # the wall's parameters at 100 Hz
                dev.set_wall(wall)
            sim.step()
            dev.poll()
            xs[k] = sim.paddle.x
    elif mode == "hand":
        prev: float | None = None
        for k in range(n):
            sim.step()
            for st in dev.poll():
                x = st.position
                rate = 0.0 if prev is None else (x - prev) / T
                prev = x
                F_n = max(K * x + B * rate, 0.0) if x > 0.0 else 0.0
                dev.command(-F_n)
            xs[k] = sim.paddle.x
    else:
        raise ValueError(f"mode {mode!r}: one of hand, local")
    return _envelope_slope(xs - x_eq, T)


def _envelope_slope(e: np.ndarray, T: float, windows: int = 8) -> float:
    """Slope [1/s] of log max|e| over equal windows, the first one left out (transient)."""
    if not np.all(np.isfinite(e)):
        return math.inf
    w = len(e) // windows
    peaks = np.array([np.max(np.abs(e[i * w : (i + 1) * w])) for i in range(windows)])
    peaks = np.maximum(peaks, 1e-15)
    t = (np.arange(windows) + 0.5) * w * T
    slope = np.polyfit(t[1:], np.log(peaks[1:]), 1)[0]
    return float(slope)


def stable_k(
    *, mode: str = "hand", delay: int = 0, B: float = 0.0, mass: float = 0.1,
    damping: float = 1.0, rel_tol: float = 0.01, duration: float = 2.0,
) -> float:  # fmt: skip
    """The largest stable K [N/m] (bisection of the growth rate's sign to ``rel_tol``)."""
    d = delay + 1 if mode == "hand" else 0
    guess = closed_form_k(damping, B, 1e-3, d)

    def ok(K: float) -> bool:
        kw = {"mode": mode, "delay": delay, "B": B, "mass": mass, "damping": damping}
        return growth_rate(K, duration=duration, **kw) < 0.0  # type: ignore[arg-type]

    lo, hi = 0.6 * guess, 1.6 * guess
    for _ in range(6):
        if ok(lo):
            break
        lo, hi = lo / 1.6, lo
    for _ in range(6):
        if not ok(hi):
            break
        lo, hi = hi, hi * 1.6
    while hi / lo - 1.0 > rel_tol:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return math.sqrt(lo * hi)


@dataclass(frozen=True, slots=True)
class DelayPoint:
    """One row of the lesson's table."""

    mode: str
    delay_ms: float
    """Link delay [ms] (device -> host)."""
    d: int
    """Loop delay [periods] the closed form uses."""
    k_measured: float
    """[N/m]"""
    k_closed_form: float
    """[N/m]"""

    @property
    def ratio(self) -> float:
        return self.k_measured / self.k_closed_form


def delay_table(
    delays_ms: tuple[int, ...] = (0, 1, 2, 4), *, damping: float = 1.0, mass: float = 0.1,
    B: float = 0.0, local: bool = True, rel_tol: float = 0.01,
) -> list[DelayPoint]:  # fmt: skip
    """Measured and closed-form stable K in hand mode at each link delay [ms at 1 kHz], and
    (``local``) in local mode at the largest delay."""
    rows = []
    for D in delays_ms:
        k = stable_k(mode="hand", delay=D, B=B, mass=mass, damping=damping, rel_tol=rel_tol)
        rows.append(DelayPoint("hand", float(D), D + 1, k, closed_form_k(damping, B, 1e-3, D + 1)))
    if local:
        D = max(delays_ms)
        k = stable_k(mode="local", delay=D, B=B, mass=mass, damping=damping, rel_tol=rel_tol)
        rows.append(DelayPoint("local", float(D), 0, k, closed_form_k(damping, B, 1e-3, 0)))
    return rows
