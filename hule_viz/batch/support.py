"""Which sessions the lockstep batch can step exactly, and which it must leave to the serial path.

The batch's compiled period (:mod:`hule_viz.batch._period`) does the per-period work of
:meth:`hule_viz.session.Session.step`: the VDC law with the controller's own compiled period,
the kinematics with the session's kernels, the wall, the sensors and the bookkeeping as
compiled copies of the session's Python (equal to the bit, ``tests/test_batch.py``). It covers
one configuration family: the VDC controller with its compiled kernels; the wall (elements
none, damping, mass, tdpa) with an axis-aligned normal; the plant's encoders and delay; the
force sensor's low-pass, delay and seeded noise; the LuGre friction applied between the physics
steps (:mod:`hule_viz.sim.friction`); any device physics that lives inside the MuJoCo model
(torque lag, transmission compliance, cuffs); and the
accelerometer estimator with its seeded noise and bias: the ``ideal`` and ``able`` plant
profiles. A session outside it (another controller, the Kalman estimator, friction
compensation) runs serially instead, with the reason logged.

The check also compares the state attributes of the plant, wall and controller with the ones the
batch copies in and out: a new attribute (a new filter, a new estimator) makes the batch refuse
the session rather than silently drop that state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hule_viz.batch._period import BATCH_DOF, TRACE_COLUMNS
from hule_viz.control.vdc import VdcController

__all__ = ["unsupported_reason"]

_PLANT_ATTRS = frozenset((
    "_K_grip", "_acc", "_accel", "_act", "_alpha", "_comp", "_comp_b", "_comp_c", "_ctrl",
    "_d_addr", "_damping0", "_direct", "_ee_R",
    "_ee_site", "_f_c", "_fric", "_fs_beta", "_fs_head", "_fs_k", "_fs_noise",
    "_fs_on", "_fs_ring", "_fs_rng", "_fs_state", "_hand_jnt", "_hand_origin", "_hand_qadr",
    "_hand_site", "_has_hand", "_head", "_lim_hi", "_lim_lo", "_lim_qadr", "_limit_bit",
    "_limit_guard", "_limits_on", "_link_qadr", "_push", "_q_drive", "_q_prev",
    "_qadr", "_qd_f", "_qpos", "_quantized", "_qvel", "_res", "_ring", "_rotors", "_site_xmat",
    "_site_xpos", "_t_now", "_tau_max", "_ud", "_qfrc", "_v_end", "_v_eps", "_vadr", "_warn0",
    "_warnings",
    "cfg", "d", "device", "limit_band", "m", "n", "robot", "tau_applied",
))  # fmt: skip
_WALL_ATTRS = frozenset((
    "E_c", "E_meas", "E_min", "E_spring_peak", "T", "_a_f", "_acc_rng", "_alpha", "_beta",
    "_delta_prev", "_delta_true", "_f_held", "_kf_x", "_n6", "_po", "_v_prev", "cfg",
    "delta_max", "enabled", "estimator", "f_max", "muted", "n", "plant", "tdpa_v_min", "z_e",
))  # fmt: skip
_VDC_ATTRS = frozenset((
    "B_d", "I_m_true", "K_D", "K_I", "K_d", "T", "X_r_dot", "_L_true", "_La_true", "_Sp",
    "_Xinv", "_axes", "_beta", "_cs", "_jids", "_place_R", "_place_p", "_s_B", "_s_a",
    "_sincos", "act", "data", "e_V",
    "e_a", "fid", "int_eV", "int_ea", "k_I", "k_d", "k_null", "lambda_joint", "model", "n",
    "p_T7", "phi_nominal", "phi_true", "qd_r_prev", "qdd_r", "rb", "robot", "use_kernels",
))  # fmt: skip
_TELEMETRY_ATTRS = frozenset(("_tel",))
"""Attributes that only feed telemetry (written per step for ``write_channels``): a batched
session's telemetry is left at its last serial step."""
_NAL_ATTRS = frozenset(
    ("_C", "_L_cache", "_frozen", "_inv_gamma", "_n", "_phi0", "_phi_cache", "clipped")
)  # fmt: skip


def _unknown(obj: Any, known: frozenset[str], what: str) -> str:
    extra = sorted(set(vars(obj)) - known - _TELEMETRY_ATTRS)
    missing = sorted(known - set(vars(obj)))
    if extra or missing:
        return f"{what} state changed (new: {extra}, gone: {missing})"
    return ""


def unsupported_reason(session: Any) -> str:
    """Why ``session`` cannot be stepped by the batch ("" if it can)."""
    ctl, plant, wall = session.controller, session.plant, session.wall
    if session.diverged:
        return "the session has diverged"
    if not isinstance(ctl, VdcController) or not ctl.use_kernels:
        return f"controller {getattr(ctl, 'name', '?')!r} (the batch runs VDC with its kernels)"
    for obj, known, what in (
        (plant, _PLANT_ATTRS, "plant"),
        (wall, _WALL_ATTRS, "wall"),
        (ctl, _VDC_ATTRS, "VDC"),
        (ctl.rb, _NAL_ATTRS, "NAL"),
        (ctl.act, _NAL_ATTRS, "NAL"),
    ):
        why = _unknown(obj, known, what)
        if why:
            return why
    est = getattr(wall, "estimator", "filtered")
    if est not in ("filtered", "accelerometer"):
        return f"acceleration estimator {est!r}"
    if plant._accel != (est == "accelerometer"):
        return "the accelerometer of the plant and of the wall disagree"
    if wall.cfg.element not in ("none", "damping", "mass", "tdpa"):
        return f"element {wall.cfg.element!r}"
    n = np.asarray(wall.n, dtype=float)
    if not (np.count_nonzero(n) == 1 and np.all(np.isin(n, (-1.0, 0.0, 1.0)))):
        return "a wall normal that is not a coordinate axis"
    if wall._delta_prev is None:
        return "a wall never reset with a measurement"
    if plant._comp:
        return "friction compensation"
    if session.record_channels and tuple(session.trace.columns) != TRACE_COLUMNS:
        return "controller trace channels (build sweep sessions with Session(channels=False))"
    if tuple(session.trace.columns) != TRACE_COLUMNS:
        return f"a trace layout other than the {BATCH_DOF}-joint session's"
    if session.robot.n != BATCH_DOF:
        return f"not a {BATCH_DOF}-joint device"
    return ""
