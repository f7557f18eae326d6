"""A trial's verdicts and summary: tracking RMS, contact force, passivity and stability.

Passivity (eq. 27; docs/theory.md, "E_c bookkeeping"): min_t E_c(t) >= -eps, with
eps = max(eps_min, eps_fraction x the peak spring energy stored in the wall), both stated in the
output. It is judged on two energies: the port energy E_c (the TRUE handle motion, a view only
the simulation has; ``passive``) and the measured energy E_meas (the same integral on the
measured penetration the wall force is computed from; ``passive_measured``, what the device's
own passivity observer and the paper's Fig. 4 see), each with its tolerance (``eps``,
``eps_meas``: the peak spring energy on the true and on the measured penetration).

A run the device's safety layer cut (:mod:`hule_viz.sim.safety`) is judged on the rows up to
and including the one that tripped the cut: what the wall rendered. It is not stable.

Stability: the contact settles instead of chattering or growing. Over the last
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

from hule_viz.sim.environment import passivity_tolerance, spring_energy

__all__ = [
    "dynamic_status",
    "judge",
    "light",
    "session_status",
    "stability_verdict",
    "summarize",
]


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


def _spring_peak(session: Any, delta: np.ndarray) -> float:
    """max 0.5 k_e delta^2 over the rows in contact [J] (the wall's ``E_spring_peak``)."""
    peak = float(delta.max()) if delta.size else 0.0
    peak = peak if peak > 0.0 and session.wall.enabled else 0.0
    return spring_energy(session.cfg.env.k_e, peak)


def _eps(session: Any, delta: np.ndarray) -> float:
    """max(eps_min, eps_fraction x :func:`_spring_peak`) [J]."""
    env = session.cfg.env
    return passivity_tolerance(env.eps_min, env.eps_fraction, _spring_peak(session, delta))


def judge(session: Any) -> dict[str, Any]:
    """The verdicts of a :class:`hule_viz.session.Session` without the tracking figures: the
    keys of :func:`summarize` a Z-width trial reads (``passive``, ``passive_measured``,
    ``stable``, ``E_c_min`` / ``E_c_end`` / ``eps`` / ``E_spring_peak``, ``E_meas_min`` /
    ``E_meas_end`` /
    ``eps_meas`` [J], ``f_max`` [N], ``diverged``, ``diverge_reason``, ``safety_cut``,
    ``stability``, ``contact_entries``), in a fifth of its time (the tracking RMS reads every
    row of five trace columns; ``benchmarks/trial_overhead.py``)."""
    tr = session.trace
    wall = session.wall
    cut = session.safety_cut
    rows = session.cut_row if cut is not None else len(tr)
    delta_true = tr["delta_true"][:rows]
    inside = delta_true > 0.0
    entries = int(np.count_nonzero(np.diff(inside.astype(np.int8)) == 1)) + int(inside[:1].any())
    k_e = session.cfg.env.k_e
    t = tr["t"][:rows]
    stable, why = stability_verdict(t, delta_true, inside, k_e) if rows else (True, "")
    if session.cfg.scenario == "square" and entries > 1:
        # the path touches the wall once per lap: more entries are bounces off the wall
        stable, why = False, f"bounced: {entries} wall entries in one lap"
    if cut is None:
        E_min, E_end, eps, f_max = wall.E_min, wall.E_c, wall.eps, wall.f_max
        E_peak = wall.E_spring_peak
    else:  # what the wall rendered: the rows up to the cut
        E = tr["E_c"][:rows]
        E_min = min(0.0, float(E.min())) if rows else 0.0
        E_end = float(E[-1]) if rows else 0.0
        E_peak = _spring_peak(session, delta_true)
        eps = _eps(session, delta_true)
        f_max = float(tr["f_c"][:rows].max()) if rows else 0.0
        stable, why = False, f"safety cut at t = {cut['t']:.3f} s: {cut['reason']}"
    E_meas = tr["E_meas"][:rows]
    Em_min = min(0.0, float(E_meas.min())) if rows else 0.0
    delta = tr["delta"][:rows]
    eps_meas = _eps(session, np.where(delta > 0.0, delta, 0.0))
    diverged = session.diverged
    return {
        "passive": bool(E_min >= -eps and not diverged),
        "passive_measured": bool(Em_min >= -eps_meas and not diverged),
        "stable": bool(stable and not diverged),
        "E_c_min": float(E_min),
        "E_c_end": float(E_end),
        "eps": float(eps),
        "E_spring_peak": float(E_peak),
        "E_meas_min": Em_min,
        "E_meas_end": float(E_meas[-1]) if rows else 0.0,
        "eps_meas": float(eps_meas),
        "f_max": float(f_max),
        "diverged": bool(diverged),
        "diverge_reason": session.reason,
        "safety_cut": None if cut is None else dict(cut),
        "stability": why if not diverged else "diverged",
        "contact_entries": entries,
    }


def summarize(session: Any) -> dict[str, Any]:
    """The ``hule-viz run --json`` object of a :class:`hule_viz.session.Session` (its trace,
    wall, plant, configuration, divergence) with the verdict details.

    Keys: those of :func:`judge` (``passive``, ``passive_measured``, ``stable``, ``E_c_min`` /
    ``E_c_end`` / ``eps``, ``E_meas_min`` / ``E_meas_end`` / ``eps_meas`` [J], ``f_max`` [N],
    ``diverged``, ``diverge_reason``, ``safety_cut``, ``nal_skipped`` (adaptation steps skipped
    as overflowing), ``stability``, ``contact_entries``),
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
        "passive_measured": v["passive_measured"],
        "stable": v["stable"],
        "E_c_min": v["E_c_min"],
        "E_c_end": v["E_c_end"],
        "eps": v["eps"],
        "E_meas_min": v["E_meas_min"],
        "E_meas_end": v["E_meas_end"],
        "eps_meas": v["eps_meas"],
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
        "safety_cut": v["safety_cut"],
        "nal_skipped": _nal_skipped(session.controller),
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


def _nal_skipped(controller: Any) -> int:
    """Natural-adaptation steps the controller skipped because they would overflow (0 for a
    controller without the NAL)."""
    return sum(int(getattr(getattr(controller, k, None), "clipped", 0)) for k in ("rb", "act"))


def light(
    *, diverged: bool, reason: str, safety_cut: dict[str, Any] | None, E_meas_min: float,
    eps_meas: float, in_contact: bool,
) -> dict[str, str]:
    """The page's light: ``{"state": passive|active|cut|diverged, "energy": "measured",
    "text"}``. It judges the MEASURED energy (what the device sees, eq. 27 on its encoders),
    and names a safety cut or a numerical divergence before any energy."""
    if diverged:
        return {"state": "diverged", "energy": "measured",
                "text": f"numerical divergence: {reason}"}  # fmt: skip
    if safety_cut is not None:
        text = f"safety cut at t = {safety_cut['t']:.2f} s: {safety_cut['reason']}"
        if E_meas_min < -eps_meas:
            text += f" (the measured energy had gone to {1e3 * E_meas_min:.1f} mJ)"
        return {"state": "cut", "energy": "measured", "text": text}
    if E_meas_min < -eps_meas:
        return {"state": "active", "energy": "measured",
                "text": f"active: the measured energy went to {1e3 * E_meas_min:.1f} mJ"
                        f" (below -{1e3 * eps_meas:.2f} mJ)"}  # fmt: skip
    where = "in contact" if in_contact else "out of contact"
    return {"state": "passive", "energy": "measured",
            "text": f"passive so far ({where}): the measured energy stays above "
                    f"-{1e3 * eps_meas:.2f} mJ"}  # fmt: skip


def dynamic_status(session: Any) -> dict[str, Any]:
    """The keys of :func:`session_status` that change from step to step (the live loop
    publishes them at its display rate beside its cached static part)."""
    w = session.wall
    env = session.cfg.env
    peak = session.delta_meas_peak
    eps_meas = passivity_tolerance(env.eps_min, env.eps_fraction, spring_energy(env.k_e, peak))
    E_meas_min = float(session.E_meas_min)
    cut = session.safety_cut
    diverged = bool(session.diverged)
    return {
        "t": float(session.plant.time),
        "diverged": diverged,
        "reason": session.reason,
        "passive": bool(w.passive) and not diverged,
        "passive_measured": E_meas_min >= -eps_meas and not diverged,
        "safety_cut": None if cut is None else dict(cut),
        "light": light(
            diverged=diverged,
            reason=session.reason,
            safety_cut=cut,
            E_meas_min=E_meas_min,
            eps_meas=eps_meas,
            in_contact=bool(session.in_contact),
        ),
        "in_contact": bool(session.in_contact),
        "E_c": float(w.E_c),
        "E_min": float(w.E_min),
        "eps": float(w.eps),
        "E_meas": float(w.E_meas),
        "E_meas_min": E_meas_min,
        "eps_meas": float(eps_meas),
        "f_c": float(session.f_c),
        "trace_rows": len(session.trace),
        "wall_time_s": float(session.wall_time),
    }


def session_status(session: Any) -> dict[str, Any]:
    """The one status dict of a session (the live runtime adds its clock and timing keys).

    Keys: ``t`` and ``t_end`` [s], ``diverged``, ``reason``, ``passive`` (min E_c >= -eps so
    far, eq. 27), ``passive_measured`` (min E_meas >= -eps_meas), ``safety_cut`` (None or
    ``{"t", "reason"}``), ``light`` (:func:`light`), ``in_contact``, ``E_c``, ``E_min``,
    ``eps``, ``E_meas``, ``E_meas_min``, ``eps_meas`` [J], ``f_c`` [N], ``trace_rows``,
    ``wall_time_s`` [s], ``model``, ``scenario``, ``controller``, ``params`` (live parameters).
    """
    return {
        **dynamic_status(session),
        "t_end": float(session.t_end),
        "model": session.cfg.model,
        "scenario": session.cfg.scenario,
        "controller": session.cfg.controller,
        "params": session.params(),
    }
