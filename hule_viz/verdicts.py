"""A trial's verdicts and summary: tracking RMS, contact force, passivity and stability.

Passivity (eq. 27; docs/theory.md, "E_c bookkeeping"): min_t E_c(t) >= -eps, with
eps = max(eps_min, eps_fraction x the peak spring energy stored in the wall), both stated in the
output. Stability: the contact settles instead of chattering or growing. Over the last
``window`` seconds of the trial, the wall must not be left and re-entered (no chatter), and the
true penetration's peak-to-peak must be below ``max(0.2 N / k_e, 5 % of its mean, 2 um)``
(a spring-force ripple of 0.2 N), and must not have grown from the window before. On the
square path, whose lower edge touches the wall once per lap, more than one wall entry is a
bounce and also unstable. A diverged run is neither passive nor stable.

Tracking errors are RMS over the task phase (after the joint regulator), measured with the TRUE
end-effector pose: e_pz along z, e_pxy the norm in x-y, e_o the orientation error angle, and
``tau`` the RMS of the joint-torque vector norm |tau|_2 [N m] (our reading of Table I's
"control action").
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["judge", "stability_verdict", "summarize"]


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def stability_verdict(
    t: np.ndarray, delta: np.ndarray, in_contact: np.ndarray, k_e: float, window: float = 1.0
) -> tuple[bool, str]:
    """(stable, reason) from the true penetration ``delta`` [m] over time ``t`` [s].

    The ripple tolerance is max(0.2 N / k_e, 5 % of the mean penetration, 2 um): a spring
    force oscillation above about 0.2 N peak-to-peak, or 5 % of the press, is chatter.
    """
    if t.size < 3:
        return True, "too short to judge"
    t_end = t[-1]
    last = t >= t_end - window
    prev = (t >= t_end - 2 * window) & ~last
    transitions = int(np.count_nonzero(np.diff(in_contact[last].astype(np.int8))))
    if transitions > 0:
        return False, f"contact chatter: {transitions} wall entries/exits in the last {window:g} s"
    d_last = delta[last]
    if not in_contact[last].any():
        return True, "settled out of contact"
    ptp = float(np.ptp(d_last))
    tol = max(0.2 / max(k_e, 1e-9), 0.05 * abs(float(np.mean(d_last))), 2e-6)
    if ptp > tol:
        return False, f"penetration oscillates {ptp * 1e3:.2f} mm p-p (> {tol * 1e3:.2f} mm)"
    if prev.any() and ptp > 1.5 * float(np.ptp(delta[prev])) + 1e-5:
        return False, "penetration oscillation grows"
    return True, "contact settled"


def judge(session: Any) -> dict[str, Any]:
    """The verdicts of a :class:`hule_viz.session.Session` without the tracking figures: the
    keys of :func:`summarize` a Z-width trial reads (``passive``, ``stable``, ``E_c_min`` /
    ``E_c_end`` / ``eps`` [J], ``f_max`` [N], ``diverged``, ``diverge_reason``, ``stability``,
    ``contact_entries``), in a fifth of its time (the tracking RMS reads every row of five
    trace columns; ``benchmarks/trial_overhead.py``)."""
    tr = session.trace
    wall = session.wall
    delta_true = tr["delta_true"]
    inside = delta_true > 0.0
    entries = int(np.count_nonzero(np.diff(inside.astype(np.int8)) == 1)) + int(inside[:1].any())
    k_e = session.cfg.env.k_e
    stable, why = stability_verdict(tr["t"], delta_true, inside, k_e) if len(tr) else (True, "")
    if session.cfg.scenario == "square" and entries > 1:
        # the path touches the wall once per lap: more entries are bounces off the wall
        stable, why = False, f"bounced: {entries} wall entries in one lap"
    diverged = session.diverged
    return {
        "passive": bool(wall.passive and not diverged),
        "stable": bool(stable and not diverged),
        "E_c_min": float(wall.E_min),
        "E_c_end": float(wall.E_c),
        "eps": float(wall.eps),
        "f_max": float(wall.f_max),
        "diverged": bool(diverged),
        "diverge_reason": session.reason,
        "stability": why if not diverged else "diverged",
        "contact_entries": entries,
    }


def summarize(session: Any) -> dict[str, Any]:
    """The ``hule-viz run --json`` object of a :class:`hule_viz.session.Session` (its trace,
    wall, plant, configuration, divergence) with the verdict details.

    Keys: those of :func:`judge` (``passive``, ``stable``, ``E_c_min`` / ``E_c_end`` / ``eps``
    [J], ``f_max`` [N], ``diverged``, ``diverge_reason``, ``stability``, ``contact_entries``),
    ``rms`` and ``max_err`` (mm, deg, N m), ``sim_time_s``, ``wall_time_s``,
    ``realtime_factor`` and the run's parameters.
    """
    tr = session.trace
    task = tr["phase"] > 0.5
    e = tr["x_d"][task] - tr["x"][task]
    e_o = np.linalg.norm(tr["e_o"][task], axis=1) if task.any() else np.zeros(0)
    tau = tr["tau"]
    tau = tau[:, None] if tau.ndim == 1 else tau  # (rows, n), also with no rows yet
    tau_norm = np.linalg.norm(tau[task], axis=1) if task.any() else np.zeros(0)
    v = judge(session)
    sim_time = float(session.plant.time)
    wall_time = float(session.wall_time)
    return {
        "passive": v["passive"],
        "stable": v["stable"],
        "E_c_min": v["E_c_min"],
        "E_c_end": v["E_c_end"],
        "eps": v["eps"],
        "f_max": v["f_max"],
        "rms": {
            "e_pz_mm": 1e3 * _rms(e[:, 2]) if e.size else 0.0,
            "e_pxy_mm": 1e3 * _rms(np.linalg.norm(e[:, :2], axis=1)) if e.size else 0.0,
            "e_o_deg": float(np.degrees(_rms(e_o))),
            "tau": _rms(tau_norm),
        },
        "max_err": {
            "e_pxy_mm": 1e3 * float(np.max(np.linalg.norm(e[:, :2], axis=1))) if e.size else 0.0,
            "e_o_deg": float(np.degrees(np.max(e_o))) if e_o.size else 0.0,
        },
        "sim_time_s": sim_time,
        "wall_time_s": wall_time,
        "realtime_factor": sim_time / wall_time if wall_time > 0 else float("inf"),
        "diverged": v["diverged"],
        "diverge_reason": v["diverge_reason"],
        "stability": v["stability"],
        "contact_entries": v["contact_entries"],
        "controller": session.cfg.controller,
        "scenario": session.cfg.scenario,
        "element": session.cfg.env.element,
        "k_e": session.cfg.env.k_e,
        "b_e": session.cfg.env.b_e,
        "m_d": session.cfg.env.m_d,
        "t_f": session.cfg.t_f,
    }
