"""One Z-width trial: the wall trial at one k_e for one element value, and its verdicts.

The trial (Sec. V-VI of the paper; ``SCENARIO_GEOMETRY["wall"]`` of :mod:`hule_viz.session`):
joint regulator to the start pose, a 5th-order approach into the wall over t_f, contact,
settle. Verdicts (:mod:`hule_viz.analysis.metrics`): passive when min_t E_c(t) >= -eps
(eq. 27, eps = max(eps_min, eps_fraction x peak stored spring energy)); stable when the contact
settles and nothing diverged.

Speed: every trial of a sweep shares the approach (the wall force is 0 until contact), so the
session is run once to just before contact (true penetration -0.5 mm; no sample in contact
yet) and each trial starts from a deep copy of that whole Session (MuJoCo data, encoder
history, controller and adaptation state, wall filters, trace); the resumed trial equals a
full run bit for bit (``tests/test_zwidth.py``).

On the paddle (:mod:`hule_viz.analysis.paddle`): passivity from a single bounce at 0.1 m/s
(E_c port), stability from the growth of the contact oscillation under a 1 N push.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

from hule_viz.config import EnvConfig, SessionConfig
from hule_viz.errors import ParamError
from hule_viz.verdicts import judge

from .settings import ELEMENT_PARAM, ZwidthSettings

__all__ = [
    "PADDLE_PUSH_S",
    "PER_TRIAL",
    "TrialResult",
    "apply_element",
    "branch_memo",
    "decided_early",
    "delivers",
    "passive_verdict",
    "precontact_session",
    "run_trial",
    "session_config",
    "settings_key",
    "share_robot",
    "snapshot_key",
    "trial_result",
    "trial_session",
]

log = logging.getLogger(__name__)

PADDLE_PUSH_S = 2.0
"""Duration of the paddle's push experiment [s] (about 30 oscillation periods at 2000 N/m;
:data:`hule_viz.analysis.paddle.wall_trial.PADDLE_PUSH_S`)."""


@dataclass(slots=True)
class TrialResult:
    """One trial at wall stiffness k_e [N/m] for one element value."""

    element: str
    value: float
    k_e: float
    passive: bool | None
    """E_c verdict (None: not evaluated; the paddle runs only the experiments asked for)."""
    stable: bool | None
    """Stability verdict (None: not evaluated)."""
    E_c_min: float
    """min_t E_c [J]."""
    E_spring_peak: float
    """Peak stored spring energy [J] (eps is a fraction of it)."""
    eps: float
    """Passivity tolerance of this trial [J]."""
    diverged: bool
    reason: str
    """Stability verdict's reason (or the divergence)."""
    wall_time_s: float
    extra: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_SNAPSHOTS: dict[str, tuple[Any, dict[str, Any]]] = {}
"""Per-process cache: :func:`snapshot_key` -> (pre-contact Session, info)."""


def settings_key(s: ZwidthSettings) -> str:
    """SHA-256 of the settings (a batch's group; a pool's last prepared settings)."""
    return hashlib.sha256(json.dumps(dataclasses.asdict(s), sort_keys=True).encode()).hexdigest()


def snapshot_key(s: ZwidthSettings, margin: float = 5e-4) -> str:
    """SHA-256 of what the approach to the wall depends on: the trial's configuration
    (:func:`session_config`) and the margin [m], not the search's settings (criteria, bisection
    resolution, start). A page's map, ``hule-viz zwidth`` and a sweep of the defaults then share
    one snapshot for one configuration (the workers' template makes the default one)."""
    cfg = session_config(s).to_dict()
    return hashlib.sha256(json.dumps([cfg, margin], sort_keys=True).encode()).hexdigest()


PER_TRIAL = ("k_e", "element", "b_e", "m_d", "tdpa_alpha_max", "z_e")
"""EnvConfig fields every trial sets itself (k_e, the element and its value) or that the
trial's geometry fixes (z_e: the wall 3 cm below the start): the base configuration's values are
reset to the defaults, so they do not split the cache."""


def session_config(s: ZwidthSettings) -> SessionConfig:
    """The trial's SessionConfig for resolved settings ``s`` (k_e and the element set later).

    ``s.session`` (the user's configuration) or the defaults, with the scenario ``wall``, the
    settings' model, controller, t_f and passivity tolerance, and the per-trial wall fields at
    their defaults.
    """
    ctrl = "vdc" if s.controller == "render" else s.controller  # the paddle's session maps it
    if s.session is None:
        cfg = SessionConfig(model=s.model, scenario="wall", controller=ctrl, t_f=s.t_f)  # type: ignore[arg-type]
    else:
        cfg = SessionConfig.from_dict(copy.deepcopy(s.session))
        cfg.model, cfg.scenario, cfg.controller = s.model, "wall", ctrl  # type: ignore[assignment]
        cfg.t_f = s.t_f
        defaults = EnvConfig()  # z_e None: the wall trial's geometry
        for name in PER_TRIAL:
            setattr(cfg.env, name, getattr(defaults, name))
    cfg.env.eps_fraction = s.eps_fraction
    cfg.env.eps_min = s.eps_min
    return cfg.validate()


def _new_session(s: ZwidthSettings) -> Any:
    from hule_viz.session import Session

    return Session(session_config(s), channels=False)  # a sweep judges E_c: no telemetry


def share_robot(session: Any) -> dict[int, Any]:
    """deepcopy memo that shares the read-only robot model (MuJoCo + Pinocchio) between copies."""
    robot = session.robot
    memo: dict[int, Any] = {id(robot): robot}
    for name in ("mj_model", "pin_model", "pin_nominal"):
        obj = getattr(robot, name, None)
        if obj is not None:
            memo[id(obj)] = obj
    return memo


def precontact_session(s: ZwidthSettings, margin: float = 5e-4) -> tuple[Any, dict[str, Any]]:
    """The trial session advanced to just before contact, and how it got there.

    Steps the Z-width trial (any k_e: no force before contact) until the TRUE penetration is
    above -``margin`` [m]. Returns (session, info) with info: t_snapshot [s], wall_time_s, and
    ``contact_free`` (no sample had touched the wall; if False, trials must run in full).
    """
    key = snapshot_key(s, margin)
    hit = _SNAPSHOTS.get(key)
    if hit is not None:
        return hit
    t0 = time.perf_counter()
    session = _to_contact(_new_session(s), margin)
    wall, plant = session.wall, session.plant
    info = {
        "t_snapshot": float(plant.time),
        "wall_time_s": time.perf_counter() - t0,
        "contact_free": bool(wall.delta_max <= 0.0 and wall.f_max == 0.0 and not session.diverged),
    }
    _SNAPSHOTS[key] = (session, info)
    log.info("pre-contact snapshot at t = %.3f s (%.2f s)", info["t_snapshot"], info["wall_time_s"])
    return session, info


def _to_contact(session: Any, margin: float) -> Any:
    """The serial approach ``while t < t_end - 1.5 T: stop if the true penetration is above
    -margin [m], else step (stop once diverged)``, in chunks of :data:`APPROACH_CHUNK` periods
    run by the lockstep engine (to the bit as ``Session.step``, ``tests/test_batch.py``).

    Before each chunk the session is copied; if a row of the chunk (the true position after
    its period) meets the stop condition, the copy is advanced to exactly that period instead.
    Returns the session in the state the serial loop leaves (possibly a copy of the one given).
    """
    from hule_viz.batch import run_sessions

    T = session.cfg.plant.T
    t_end = session.t_end
    while True:
        wall, plant = session.wall, session.plant
        if plant.time >= t_end - 1.5 * T or session.diverged:
            return session
        if wall.penetration(plant.ee_position()) > -margin:
            return session
        n = min(APPROACH_CHUNK, int((t_end - 1.5 * T - plant.time) / T) - 2)
        if n < 8 or session.trace.max_rows:  # the last few periods: the serial loop itself
            if not session.step():
                return session
            continue
        start = copy.deepcopy(session, share_robot(session))
        rows = len(session.trace)
        _advance(session, n, run_sessions)
        x = session.trace.table()[rows:, session.trace.channels["x"]]
        hit = [j for j in range(len(x)) if wall.penetration(x[j]) > -margin]
        if hit:  # the serial loop stops after period hit[0] + 1: redo the chunk up to there
            session = start
            _advance(session, hit[0] + 1, run_sessions)
            return session


APPROACH_CHUNK = 512
"""Periods per lockstep chunk of the approach to the wall (:func:`precontact_session`)."""

def _advance(session: Any, n: int, run_sessions: Any) -> None:
    """Step ``session`` ``n`` periods (fewer if it diverges) with the lockstep engine."""
    t_end = session.t_end
    session.t_end = session.plant.time + n * session.cfg.plant.T
    try:
        run_sessions([session], threads=1)
    finally:
        session.t_end = t_end


def apply_element(session: Any, element: str, value: float, k_e: float) -> None:
    """Set the wall stiffness ``k_e`` [N/m] and the element's value on ``session``."""
    param, _ = ELEMENT_PARAM[element]
    if param == "tdpa_alpha_max":
        session.set_params(k_e=k_e, element=element)
        session.cfg.env.tdpa_alpha_max = float(value)
    else:
        session.set_params(k_e=k_e, element=element, **{param: float(value)})


def run_trial(
    s: ZwidthSettings,
    element: str,
    value: float,
    k_e: float,
    need: frozenset[str] = frozenset(("passive", "stable")),
) -> TrialResult:
    """One Z-width trial at wall stiffness ``k_e`` [N/m] (settings already resolved).

    need: the verdicts wanted. A hule7 trial always gives both; the paddle runs the bounce
    (passive) and the push (stable) experiments only when asked.
    """
    if s.model == "paddle":
        return _paddle_trial(s, element, value, k_e, need)
    t0, c0 = time.perf_counter(), time.process_time()
    base, info = precontact_session(s) if s.snapshot else (None, {"contact_free": False})
    session = trial_session(s, element, value, k_e, base if info["contact_free"] else None)
    early = decided_early(s, need)
    try:
        r = _run_until_not_passive(session) if early else session.run()
    except (ValueError, ArithmeticError) as exc:
        # a controller that gives up (e.g. an adaptation step overflowing) is a divergence
        log.info("trial %s=%g k_e=%g: %s", element, value, k_e, exc)
        session.diverged = True
        session.reason = f"controller error: {exc}"
        r = session.summary()
    out = trial_result(
        session, r, element, value, k_e, time.perf_counter() - t0, time.process_time() - c0, s
    )
    stopped = session.plant.time < session.t_end - 1.5 * session.cfg.plant.T
    if early and stopped and not session.diverged:
        out.stable = None  # stopped before the end: stability not judged (a divergence is)
        out.extra["stopped_s"] = float(session.plant.time)
    return out


def decided_early(s: ZwidthSettings, need: frozenset[str]) -> bool:
    """Can a trial for ``need`` stop before its end without changing its verdicts?

    A divergence ends every trial (both verdicts false). Beyond that only passivity can be
    decided early, and only with a fixed tolerance: E_min(t) is non-increasing, so once it is
    below -eps the run is not passive; but eps = max(eps_min, eps_fraction x the PEAK spring
    energy) grows with the peak until the end, so with eps_fraction > 0 a dip below the current
    eps can still be passive at the end (measured on the hule7 at m_d = 1.4-1.68 kg, where the
    first touch dips and the peak grows up to 55-fold later: ``docs/zwidth.md``). Hence: only
    trials that serve passivity alone, with eps_fraction = 0 (eps = eps_min, the tolerance
    study's first rows, ``--eps 0``), on the port energy (the one whose minimum is watched).
    Stability is judged on the last second: never early.
    """
    return (
        s.early_stop
        and need == frozenset(("passive",))
        and s.eps_fraction == 0.0
        and s.energy == "port"
    )


def delivers(s: ZwidthSettings, need: frozenset[str]) -> frozenset[str]:
    """The verdicts a trial asked for ``need`` gives: both on the hule7 unless it may stop early
    (:func:`decided_early`); on the paddle only the experiments asked for."""
    if s.model == "hule7" and not decided_early(s, need):
        return frozenset(("passive", "stable"))
    return frozenset(need)


def _run_until_not_passive(session: Any, chunk: int = 10) -> dict[str, Any]:
    """``session.run()`` that stops once the wall is certainly not passive (fixed eps); the
    verdicts (:func:`hule_viz.verdicts.judge`)."""
    T = session.cfg.plant.T
    steps = max(0, round((session.t_end - 1e-9 - session.plant.time) / T + 0.5))
    wall = session.wall
    while steps > 0 and not session.diverged:
        n = min(chunk, steps)
        session.advance(n)
        steps -= n
        if wall.E_min < -wall.eps:
            break
    return judge(session)


def trial_session(s: ZwidthSettings, element: str, value: float, k_e: float, base: Any) -> Any:
    """The trial's session, ready to run: a copy of the pre-contact ``base`` (None: a new
    session from the start) with k_e [N/m] and the element's value set."""
    session = copy.deepcopy(base, branch_memo(base)) if base is not None else _new_session(s)
    apply_element(session, element, value, k_e)
    return session


def branch_memo(base: Any) -> dict[int, Any]:
    """deepcopy memo for a trial's copy of the snapshot ``base``: :func:`share_robot`, and the
    plant's drawing model (``device.visual``: nothing steps or reads it in a trial, a sweep
    draws nothing) shared rather than copied. The copy's numbers are those of a full deep copy
    (the trace copies its rows only by itself: ``Trace.__deepcopy__``)."""
    memo = share_robot(base)
    visual = getattr(getattr(base.plant, "device", None), "visual", None)
    if visual is not None:
        memo[id(visual)] = visual
    return memo


def passive_verdict(s: ZwidthSettings, r: dict[str, Any]) -> bool:
    """A trial's passivity criterion from its verdicts ``r`` (:func:`hule_viz.verdicts.judge`):
    the verdict of the settings' energy (``port``: E_c, ``passive``; ``measured``: E_meas,
    ``passive_measured``; eq. 27) holds and the device's safety layer did not cut the drive.

    Raises:
        ParamError: ``energy`` is ``measured`` and the verdicts have no measured-energy verdict.
    """
    key = "passive" if s.energy == "port" else "passive_measured"
    ok = r.get(key)
    if ok is None:
        raise ParamError("energy", f"{s.energy!r}: this simulation gives no {key} verdict")
    return bool(ok) and r.get("safety_cut") is None


def trial_result(
    session: Any,
    r: dict[str, Any],
    element: str,
    value: float,
    k_e: float,
    wall_s: float,
    cpu_s: float,
    s: ZwidthSettings | None = None,
) -> TrialResult:
    """The :class:`TrialResult` of a session that has run (``r``: its verdicts; the time [s];
    ``s``: the settings, whose ``energy`` picks the passivity verdict, :func:`passive_verdict`;
    None: the port energy)."""
    passive = passive_verdict(s or ZwidthSettings(), r)
    return TrialResult(
        element=element, value=float(value), k_e=float(k_e), passive=passive,
        stable=bool(r["stable"]), E_c_min=float(r["E_c_min"]),
        E_spring_peak=float(session.wall.E_spring_peak), eps=float(r["eps"]),
        diverged=bool(r["diverged"]), reason=str(r["diverge_reason"] or r["stability"]),
        wall_time_s=wall_s, extra={"f_max": float(r["f_max"]), "cpu_s": cpu_s},
    )  # fmt: skip


def _paddle_trial(
    s: ZwidthSettings, element: str, value: float, k_e: float, need: frozenset[str]
) -> TrialResult:
    """The paddle's wall trial (:func:`hule_viz.analysis.paddle.paddle_wall_trial`) of the
    settings' configuration (its plant: T, delay, encoder, ...) at k_e [N/m] and the value."""
    from hule_viz.analysis.paddle.wall_trial import paddle_wall_trial

    t0, c0 = time.perf_counter(), time.process_time()
    if element == "tdpa":
        raise ParamError("element", "tdpa is not available on the paddle model")
    cfg = session_config(s)
    param, _ = ELEMENT_PARAM[element]
    cfg.env.k_e, cfg.env.element = float(k_e), element  # type: ignore[assignment]
    setattr(cfg.env, param, float(value))
    v = paddle_wall_trial(cfg, need=need, push_s=PADDLE_PUSH_S)
    passive = None
    if "passive" in need:
        passive = passive_verdict(s, v)
    r = TrialResult(
        element=element, value=float(value), k_e=float(k_e), passive=passive,
        stable=v["stable"], E_c_min=float(v["E_c_min"]), E_spring_peak=float(v["E_spring_peak"]),
        eps=float(v["eps"]), diverged=bool(v["diverged"]), reason=str(v["stability"]),
        wall_time_s=0.0,
    )  # fmt: skip
    if "passive" in need:
        r.extra["E_c_end_bounce"] = float(v["E_c_end"])
        if math.isfinite(v["E_meas_min"]):
            r.extra["E_meas_min"] = float(v["E_meas_min"])
    if "stable" in need:
        r.extra["sigma"] = float(v["sigma"])
    r.wall_time_s = time.perf_counter() - t0
    r.extra["cpu_s"] = time.process_time() - c0
    return r
