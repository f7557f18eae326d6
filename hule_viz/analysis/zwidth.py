"""Z-width sweeps: the largest wall stiffness k_e rendered passively per damping-element value.

The paper's Fig. 4a (Sec. V-VI, THEORY section 8): for virtual damping b_e = 0..60 Ns/m (step 5)
and varying virtual mass m_d = 0..1.68 kg (step 0.14), the largest k_e [N/m] the HULE renders
passively in the Z-width trial (joint regulator to the start pose, a 5th-order approach into the
wall over t_f, contact, settle; ``SCENARIO_GEOMETRY["wall"]``), with K_d = 100 diag(2,2,1,1,1,1),
B_d = 40 I, t_f = 5 s.

Verdicts per trial (:mod:`hule_viz.analysis.metrics`): passive when min_t E_c(t) >= -eps (eq.
27, eps = max(eps_min, eps_fraction x peak stored spring energy)); stable when the contact
settles (no chatter or growth in the last second) and nothing diverged. For each value the
search brackets k_e geometrically (x 2 from ``k_start``) and bisects (geometric mid-point)
until the bracket [k_ok, k_bad] satisfies k_bad / k_ok - 1 <= ``rel_tol`` (2 %); ``k_max`` is
k_ok, the largest k_e verified passive (``k_max_stable`` likewise for stability). Bisection
assumes the passive set in k_e is an interval [0, k_max]; :func:`check_interval` tests that at
a few values.

Speed: every trial of a sweep shares the approach (the wall force is 0 until contact), so the
session is run once to just before contact (true penetration -0.5 mm; no sample in contact
yet) and each trial starts from a deep copy of that whole Session (MuJoCo data, encoder
history, controller and adaptation state, wall filters, trace). ``tests/test_zwidth.py`` shows
the resumed trial's verdicts and trace equal a full run's bit for bit. Trials run in worker
processes (``workers``); each value's search depends only on its own trials, so the results
are identical whatever the number of workers.

``--model paddle``: the same search on the 1-DoF device (:mod:`hule_viz.analysis.paddle`):
passivity from a single bounce at 0.1 m/s (E_c port), stability from the growth of the contact
oscillation under a 1 N push; the closed forms of THEORY section 5 are given beside each point.

Results are cached under ``assets/zwidth/cache/`` keyed by every parameter that affects them
(settings, values, the session defaults, the model file, and a hash of the simulation code).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import copy
import csv
import dataclasses
import hashlib
import json
import logging
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz.config import EnvConfig, SessionConfig
from hule_viz.jsonable import to_json
from hule_viz.params import ParamError

__all__ = [
    "ELEMENT_PARAM",
    "PAPER_VALUES",
    "Searcher",
    "TrialResult",
    "ZwidthSettings",
    "cache_dir",
    "check_interval",
    "cli_zwidth",
    "default_controller",
    "eps_sensitivity",
    "load_zwidth_curve",
    "parse_values",
    "run_sweeps",
    "run_trial",
    "run_zwidth",
    "write_outputs",
]

log = logging.getLogger(__name__)

PAPER_VALUES: dict[str, list[float]] = {
    "damping": [round(5.0 * i, 10) for i in range(13)],  # b_e [Ns/m]
    "mass": [round(0.14 * i, 10) for i in range(13)],  # m_d [kg]
    "tdpa": [round(5.0 * i, 10) for i in range(13)],  # alpha_max [Ns/m]
}
"""The paper's grids (Sec. VI-A): b_e 0..60 Ns/m step 5, m_d 0..1.68 kg step 0.14. For TDPA
(not in the paper) the value is the passivity controller's damping saturation alpha_max."""

ELEMENT_PARAM: dict[str, tuple[str, str]] = {
    "damping": ("b_e", "Ns/m"),
    "mass": ("m_d", "kg"),
    "tdpa": ("tdpa_alpha_max", "Ns/m"),
}
"""The EnvConfig field each element's value sets, and its unit."""

K_CAP = 1e5
"""Largest k_e searched [N/m] (the upper end of the k_e parameter range)."""

_CODE_FILES = (
    "config.py", "params.py", "model.py", "spatial.py", "trace.py", "session.py", "sim/*.py",
    "control/*.py", "analysis/metrics.py",
)  # fmt: skip
"""Sources (globs in the package) whose content is part of the cache key: the simulation
(plus ``analysis/paddle.py`` for the paddle)."""

SEARCH_VERSION = 3
"""Version of the search (bracketing, bisection, prediction) in this module, part of the
cache key: bump it when a change here changes which k_e are tried."""


def default_controller(model: str = "hule7") -> str:
    """The paper's ``vdc`` when it is available, else ``impedance`` (``render`` on the paddle)."""
    if model == "paddle":
        return "render"
    from hule_viz.control import available_controllers

    return "vdc" if "vdc" in available_controllers() else "impedance"


@dataclass(frozen=True, kw_only=True)
class ZwidthSettings:
    """Everything besides the element and its values that a sweep's result depends on."""

    model: str = "hule7"
    controller: str = ""
    """Controller name; empty = :func:`default_controller`."""
    t_f: float = 5.0
    """Approach duration [s]."""
    eps_fraction: float = -1.0
    """Passivity tolerance as a fraction of the peak stored spring energy [-]; < 0 = default
    (the session default 0.02 on hule7; 0.005 on the paddle, where the bounce stores ~1 mJ)."""
    eps_min: float = EnvConfig().eps_min
    """Floor of the passivity tolerance [J]."""
    rel_tol: float = 0.02
    """Bisection resolution: k_bad / k_ok - 1 <= rel_tol [-]."""
    k_start: float = 1000.0
    """First k_e tried for every value [N/m]."""
    k_floor: float = 10.0
    """Below this k_e [N/m] a value is reported as k_max = 0."""
    snapshot: bool = True
    """Start every trial from a saved pre-contact session (hule7)."""
    criteria: tuple[str, ...] = ("passive", "stable")
    """Which k_max to search: ``passive`` (E_c test) and/or ``stable``."""

    def resolved(self) -> ZwidthSettings:
        """Defaults filled in (controller, eps_fraction)."""
        ctrl = self.controller or default_controller(self.model)
        eps = self.eps_fraction
        if eps < 0:
            eps = 0.005 if self.model == "paddle" else EnvConfig().eps_fraction
        return dataclasses.replace(self, controller=ctrl, eps_fraction=eps)

    def validate(self) -> ZwidthSettings:
        if self.model not in ("hule7", "paddle"):
            raise ParamError("model", f"must be one of hule7, paddle; got {self.model!r}")
        if not (0.2 <= self.t_f <= 120.0):
            raise ParamError("t_f", f"{self.t_f:g} s out of range [0.2, 120]")
        if not (0.001 <= self.rel_tol <= 0.5):
            raise ParamError("rel_tol", f"{self.rel_tol:g} out of range [0.001, 0.5]")
        if not (self.k_floor < self.k_start <= K_CAP):
            raise ParamError("k_start", f"must be in ({self.k_floor:g}, {K_CAP:g}] N/m")
        if not self.criteria or not set(self.criteria) <= {"passive", "stable"}:
            raise ParamError("criteria", "a non-empty subset of passive, stable")
        return self


# --------------------------------------------------------------------------- trials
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
"""Per-process cache: settings key -> (pre-contact Session, info)."""


def _session_config(s: ZwidthSettings) -> SessionConfig:
    ctrl = "vdc" if s.controller == "render" else s.controller  # the paddle's session maps it
    cfg = SessionConfig(model=s.model, scenario="wall", controller=ctrl, t_f=s.t_f)  # type: ignore[arg-type]
    cfg.env.eps_fraction = s.eps_fraction
    cfg.env.eps_min = s.eps_min
    return cfg.validate()


def _new_session(s: ZwidthSettings) -> Any:
    from hule_viz.session import Session

    return Session(_session_config(s))


def _share_robot(session: Any) -> dict[int, Any]:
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
    key = _settings_key(s)
    hit = _SNAPSHOTS.get(key)
    if hit is not None:
        return hit
    t0 = time.perf_counter()
    session = _new_session(s)
    wall, plant = session.wall, session.plant
    T = session.cfg.plant.T
    t_end = session.t_end
    while plant.time < t_end - 1.5 * T:
        if wall.penetration(plant.ee_position()) > -margin:
            break
        if not session.step():
            break
    info = {
        "t_snapshot": float(plant.time),
        "wall_time_s": time.perf_counter() - t0,
        "contact_free": bool(wall.delta_max <= 0.0 and wall.f_max == 0.0 and not session.diverged),
    }
    _SNAPSHOTS[key] = (session, info)
    log.info("pre-contact snapshot at t = %.3f s (%.2f s)", info["t_snapshot"], info["wall_time_s"])
    return session, info


def _apply_element(session: Any, element: str, value: float, k_e: float) -> None:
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
    if base is not None and info["contact_free"]:
        session = copy.deepcopy(base, _share_robot(base))
    else:
        session = _new_session(s)
    _apply_element(session, element, value, k_e)
    try:
        r = session.run()
    except (ValueError, ArithmeticError) as exc:
        # a controller that gives up (e.g. an adaptation step overflowing) is a divergence
        log.info("trial %s=%g k_e=%g: %s", element, value, k_e, exc)
        session.diverged = True
        session.reason = f"controller error: {exc}"
        r = session.summary()
    return TrialResult(
        element=element, value=float(value), k_e=float(k_e), passive=bool(r["passive"]),
        stable=bool(r["stable"]), E_c_min=float(r["E_c_min"]),
        E_spring_peak=float(session.wall.E_spring_peak), eps=float(r["eps"]),
        diverged=bool(r["diverged"]), reason=str(r["diverge_reason"] or r["stability"]),
        wall_time_s=time.perf_counter() - t0,
        extra={"f_max": float(r["f_max"]), "cpu_s": time.process_time() - c0},
    )  # fmt: skip


def _paddle_trial(
    s: ZwidthSettings, element: str, value: float, k_e: float, need: frozenset[str]
) -> TrialResult:
    from hule_viz.analysis import paddle

    t0, c0 = time.perf_counter(), time.process_time()
    B = float(value) if element == "damping" else 0.0
    m_d = float(value) if element == "mass" else 0.0
    if element == "tdpa":
        raise ParamError("element", "tdpa is not available on the paddle model")
    r = TrialResult(
        element=element, value=float(value), k_e=float(k_e), passive=None, stable=None,
        E_c_min=math.nan, E_spring_peak=math.nan, eps=math.nan, diverged=False, reason="",
        wall_time_s=0.0,
    )  # fmt: skip
    if "passive" in need:
        b = paddle.bounce_energy(
            k_e, B, element=element, m_d=m_d, eps_fraction=s.eps_fraction, eps_min=s.eps_min
        )
        r.passive, r.E_c_min, r.E_spring_peak, r.eps = b.passive, b.E_c_min, b.E_spring_peak, b.eps
        r.extra["E_c_end_bounce"] = b.E_c_end
    if "stable" in need:
        g = paddle.push_growth_rate(k_e, B, element=element, m_d=m_d, duration=PADDLE_PUSH_S)
        r.stable = bool(g.sigma < 0.0)
        r.diverged = g.diverged
        trend = "decays" if r.stable else "grows"
        r.reason = (
            "diverged" if g.diverged else "left the wall" if g.left_contact
            else f"contact oscillation {trend}: sigma = {g.sigma:.3g} 1/s"
        )  # fmt: skip
        r.extra["sigma"] = g.sigma
    r.wall_time_s = time.perf_counter() - t0
    r.extra["cpu_s"] = time.process_time() - c0
    return r


PADDLE_PUSH_S = 2.0
"""Duration of the paddle's push experiment [s] (about 30 oscillation periods at 2000 N/m)."""


# --------------------------------------------------------------------------- search
CRITERIA = ("passive", "stable")


@dataclass
class _Bracket:
    lo: float | None = None
    """Largest k_e [N/m] verified ok."""
    hi: float | None = None
    """Smallest k_e [N/m] verified not ok."""
    start: float | None = None
    """First k_e to try [N/m] (the prediction); None until the criterion is activated."""
    step: float = 2.0
    """Current expansion factor while only one side is known (squared after each use)."""
    expand_k: float | None = None
    """The expansion k_e [N/m] this criterion asked for last (its result squares ``step``)."""


def _round_k(k: float) -> float:
    """k_e rounded to 6 significant digits: readable, and identical in every process."""
    return float(f"{k:.6g}")


class Searcher:
    """Bracketing + geometric bisection of k_e for one element value, both criteria at once.

    Each criterion keeps a bracket [lo, hi] (largest k_e verified ok, smallest verified not ok)
    and asks for the next k_e: its start (a prediction from the neighbouring value, or
    ``k_start``), then expansions by a factor that squares at each step while only one side is
    known (x 1.04, 1.08, 1.17, ... after a prediction; x 2, 4, 16 from ``k_start``), then
    geometric bisection until hi / lo - 1 <= rel_tol. A trial narrows the bracket of each
    criterion that asked for its k_e (one trial serves both when they ask for the same k_e),
    never that of a criterion that did not: the k_e sequence of a criterion then depends only
    on its own verdicts and its start, never on which trials finished first, so sweeps are
    identical whatever the number of workers and the machine's load.
    """

    PREDICTED_STEP = 1.04

    def __init__(self, element: str, value: float, s: ZwidthSettings) -> None:
        self.element = element
        self.value = value
        self.s = s
        self.trials: dict[float, TrialResult] = {}
        """k_e -> this value's trial result (verdicts of several runs at one k_e merged)."""
        self.brackets = {c: _Bracket() for c in CRITERIA}
        self._asked: dict[str, set[float]] = {c: set() for c in CRITERIA}
        """k_e each criterion asked for: only those narrow its bracket."""

    def activate(self, c: str, prediction: float | None) -> None:
        """Let criterion ``c`` start, at ``prediction`` [N/m] (None: ``k_start``, step x 2)."""
        b = self.brackets[c]
        if b.start is not None:
            return
        if prediction is None:
            b.start, b.step = self.s.k_start, 2.0
        else:
            b.start = min(max(prediction, self.s.k_floor), K_CAP)
            b.step = self.PREDICTED_STEP

    def active(self, c: str) -> bool:
        return self.brackets[c].start is not None

    def done_c(self, c: str) -> bool:
        b, s = self.brackets[c], self.s
        if b.lo is not None and b.lo >= K_CAP:
            return True
        if b.hi is not None and b.hi <= s.k_floor:
            return True
        return b.lo is not None and b.hi is not None and b.hi / b.lo - 1.0 <= s.rel_tol

    @property
    def done(self) -> bool:
        return all(self.done_c(c) for c in self.s.criteria)

    def _next(self, c: str) -> float | None:
        b, s = self.brackets[c], self.s
        if self.done_c(c) or b.start is None:
            return None
        if b.lo is not None and b.hi is not None:
            return _round_k(math.sqrt(b.lo * b.hi))
        if b.lo is None and b.hi is None:
            return _round_k(b.start)
        if b.hi is None:
            assert b.lo is not None
            k = max(b.lo * b.step, b.start) if b.start > b.lo else b.lo * b.step
            b.expand_k = _round_k(min(k, K_CAP))
        else:
            k = min(b.hi / b.step, b.start) if b.start < b.hi else b.hi / b.step
            b.expand_k = _round_k(max(k, s.k_floor))
        return b.expand_k

    def requests(self) -> dict[float, frozenset[str]]:
        """k_e [N/m] -> the criteria that need a verdict there now."""
        out: dict[float, set[str]] = {}
        for c in self.s.criteria:
            while True:
                k = self._next(c)
                if k is None:
                    break
                self._asked[c].add(k)
                have = self.trials.get(k)
                if have is not None and getattr(have, c) is not None:
                    self._apply(c, have)  # another criterion's trial already answers it
                    continue
                out.setdefault(k, set()).add(c)
                break
        return {k: frozenset(v) for k, v in out.items()}

    def tell(self, r: TrialResult) -> None:
        """Record a trial; it narrows the bracket of each criterion that asked for its k_e.

        A criterion learns only from the k_e it asked for itself, never from a trial another
        criterion happened to have finished by then: its sequence of k_e (and so its result,
        and the next value's prediction) does not depend on the order in which trials finish.
        """
        old = self.trials.get(r.k_e)
        if old is not None:  # merge the verdicts of another run at the same k_e
            r = dataclasses.replace(r)
            for c in CRITERIA:
                if getattr(r, c) is None:
                    setattr(r, c, getattr(old, c))
            r.extra = {**old.extra, **r.extra}
        self.trials[r.k_e] = r
        for c in CRITERIA:
            if r.k_e in self._asked[c] and getattr(r, c) is not None:
                self._apply(c, r)

    def _apply(self, c: str, r: TrialResult) -> None:
        """Narrow criterion ``c``'s bracket with verdict ``r`` (idempotent)."""
        ok = getattr(r, c)
        b = self.brackets[c]
        expanding = b.lo is None or b.hi is None
        if ok:
            if (b.lo is None or r.k_e > b.lo) and (b.hi is None or r.k_e < b.hi):
                b.lo = r.k_e
        elif (b.hi is None or r.k_e < b.hi) and (b.lo is None or r.k_e > b.lo):
            b.hi = r.k_e
        if expanding and r.k_e == b.expand_k:
            b.step = b.step * b.step
            b.expand_k = None

    def remaining_estimate(self) -> int:
        """Trials still expected (for the progress bar)."""
        n = 0
        tol = math.log1p(self.s.rel_tol)
        for c in self.s.criteria:
            if self.done_c(c):
                continue
            b = self.brackets[c]
            if b.lo is None or b.hi is None:
                n += 2 + math.ceil(math.log2(max(math.log(b.step), tol) / tol))
            else:
                n += max(1, math.ceil(math.log2(math.log(max(b.hi / b.lo, 1.0001)) / tol)))
        return n

    def anomalies(self, c: str) -> list[float]:
        """k_e of this value's trials whose verdict on ``c`` contradicts the final bracket
        (ok above its hi, or not ok below its lo): the passive set is not an interval there."""
        b = self.brackets[c]
        out = []
        for k, r in self.trials.items():
            ok = getattr(r, c)
            if ok is None:
                continue
            if (ok and b.hi is not None and k > b.hi) or (not ok and b.lo is not None and k < b.lo):
                out.append(k)
        return sorted(out)

    def k_of(self, c: str) -> float:
        """The criterion's result: the largest k_e [N/m] verified ok (0 if none)."""
        lo = self.brackets[c].lo
        return 0.0 if lo is None else lo

    def result(self) -> dict[str, Any]:
        """The point of the ``--json`` output for this value."""
        out: dict[str, Any] = {"value": self.value}
        for c, key in (("passive", "k_max"), ("stable", "k_max_stable")):
            b = self.brackets[c]
            if c not in self.s.criteria:
                out[key] = None
                out[f"{key}_bracket"] = [None, None]
                continue
            out[key] = self.k_of(c)
            out[f"{key}_bracket"] = [self.k_of(c), b.hi]
            anomalies = self.anomalies(c)
            if anomalies:
                out[f"{key}_anomalies"] = anomalies
        out["capped"] = any((out[k] or 0.0) >= K_CAP for k in ("k_max", "k_max_stable"))
        out["trials"] = len(self.trials)
        return out


def _predict(history: list[float]) -> float | None:
    """Next k_max [N/m] of a chain from its previous results: log-linear extrapolation of the
    last two (ratio clipped to [1/2, 2]), the last one if only one is known or one is 0."""
    if not history:
        return None
    last = history[-1]
    if last <= 0.0:
        return 0.0
    if len(history) >= 2 and history[-2] > 0.0:
        return last * min(max(last / history[-2], 0.5), 2.0)
    return last


# --------------------------------------------------------------------------- execution
def _settings_key(s: ZwidthSettings) -> str:
    return hashlib.sha256(json.dumps(dataclasses.asdict(s), sort_keys=True).encode()).hexdigest()


def _worker_init() -> None:
    logging.basicConfig(level=logging.WARNING)


def _worker_trial(
    sd: dict[str, Any], element: str, value: float, k_e: float, need: frozenset[str]
) -> TrialResult:
    return run_trial(ZwidthSettings(**sd), element, value, k_e, need)


class _Runner:
    """Runs trials in this process (workers <= 1) or in a pool of spawned processes."""

    def __init__(self, s: ZwidthSettings, workers: int) -> None:
        self.s = s
        self.workers = max(1, int(workers))
        self.pool: cf.ProcessPoolExecutor | None = None
        if self.workers > 1:
            # one BLAS thread per worker: the machine's cores are the workers
            for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
                os.environ.setdefault(var, "1")
            self.pool = cf.ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_worker_init,
            )  # fmt: skip

    def submit(
        self, element: str, value: float, k_e: float, need: frozenset[str]
    ) -> cf.Future[TrialResult]:
        if self.pool is None:
            fut: cf.Future[TrialResult] = cf.Future()
            try:
                fut.set_result(run_trial(self.s, element, value, k_e, need))
            except Exception as exc:  # pragma: no cover - surfaced by .result()
                fut.set_exception(exc)
            return fut
        sd = dataclasses.asdict(self.s)
        return self.pool.submit(_worker_trial, sd, element, value, k_e, need)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


def _physical(element: str, value: float) -> tuple[str, float]:
    """Trials of every element at value 0 are the same experiment (no element): share them."""
    return ("none", 0.0) if value == 0.0 else (element, value)


def run_sweeps(
    s: ZwidthSettings,
    jobs: Mapping[str, Sequence[float]],
    *,
    workers: int = 1,
    progress: Callable[[float], None] | None = None,
    interval_points: int = 0,
) -> dict[str, dict[str, Any]]:
    """Search every (element, value) of ``jobs`` in one pool; results per element (no cache).

    The values of each element form a chain in the given order: each criterion of a value
    starts from the prediction of the previous values' results (:func:`_predict`), so its
    search begins once the previous value's search of that criterion is done. Trials at value
    0 are shared by all elements. interval_points: for that many values per element (first,
    last, evenly between) also run the :func:`check_interval` trials once the search is done.
    """
    s = s.resolved().validate()
    t0 = time.perf_counter()
    chains = {el: [Searcher(el, float(v), s) for v in vals] for el, vals in jobs.items()}
    searchers = [x for chain in chains.values() for x in chain]
    check_values = {
        el: _pick([float(v) for v in vals], interval_points) for el, vals in jobs.items()
    }
    checks: dict[tuple[str, float], dict[str, Any]] = {}
    known: dict[tuple[str, float, float], TrialResult] = {}  # physical trial -> merged result
    runner = _Runner(s, workers)
    # future -> (physical trial key, criteria asked, subscribers: a Searcher or a check key)
    Key = tuple[str, float, float]
    flying: dict[cf.Future[TrialResult], tuple[Key, set[str], list[Any]]] = {}
    done_trials = 0
    shown = 0.0

    def report() -> None:
        nonlocal shown
        if progress is None:
            return
        remaining = sum(x.remaining_estimate() for x in searchers) + len(flying)
        frac = done_trials / max(1, done_trials + remaining)
        shown = max(shown, min(frac, 0.999))
        progress(shown)

    def ask(sub: Any, el: str, val: float, k: float, need: frozenset[str]) -> TrialResult | None:
        """The known result if it answers ``need``; else subscribe to a trial (submitting one
        for what no trial in flight evaluates)."""
        key = (*_physical(el, val), k)
        have = known.get(key)
        if have is not None:
            need = frozenset(c for c in need if getattr(have, c) is None)
            if not need:
                return have
        for _fut, (k2, asked, subs) in flying.items():
            if k2 == key and asked & need:
                if sub not in subs:
                    subs.append(sub)
                need = frozenset(need - asked)
        if need:
            flying[runner.submit(el, val, k, need)] = (key, set(need), [sub])
        return None

    def activate(chain: list[Searcher], i: int) -> None:
        for c in s.criteria:
            if chain[i].active(c):
                continue
            prev = chain[:i]
            if all(x.done_c(c) for x in prev):
                chain[i].activate(c, _predict([x.k_of(c) for x in prev]))

    def feed(x: Searcher) -> None:
        while True:
            progressed = False
            for k, need in x.requests().items():
                r = ask(x, x.element, x.value, k, need)
                if r is not None:
                    x.tell(dataclasses.replace(r, element=x.element, value=x.value))
                    progressed = True
            if not progressed:
                break
        key = (x.element, x.value)
        if x.done and x.value in check_values[x.element] and key not in checks:
            res = x.result()
            checks[key] = {"value": x.value, "trials": {}, "missing": set()}
            for k in _interval_ks(res["k_max"], res["k_max_stable"], s):
                have = x.trials.get(k)
                if have is not None and None not in (have.passive, have.stable):
                    checks[key]["trials"][k] = have
                    continue
                r = ask(key, x.element, x.value, k, frozenset(CRITERIA))
                if r is None:
                    checks[key]["missing"].add(k)
                else:
                    checks[key]["trials"][k] = r

    def advance_all() -> None:
        for chain in chains.values():
            for i, x in enumerate(chain):
                activate(chain, i)
                feed(x)

    try:
        advance_all()
        report()
        while flying:
            finished, _ = cf.wait(list(flying), return_when=cf.FIRST_COMPLETED)
            # a fixed order within a batch (the results do not depend on it)
            for fut in sorted(finished, key=lambda f: (flying[f][0], sorted(flying[f][1]))):
                key, _, subs = flying.pop(fut)
                r = fut.result()
                done_trials += 1
                log.info(
                    "trial %s=%g k_e=%g: passive %s stable %s (E_c_min %.3g J, eps %.3g J, %s)"
                    " %.2f s", r.element, r.value, r.k_e, r.passive, r.stable, r.E_c_min, r.eps,
                    r.reason, r.wall_time_s,
                )  # fmt: skip
                old = known.get(key)
                if old is not None:
                    for c in CRITERIA:
                        if getattr(r, c) is None:
                            setattr(r, c, getattr(old, c))
                    r.extra = {**old.extra, **r.extra}
                known[key] = r
                for sub in subs:
                    if isinstance(sub, Searcher):
                        sub.tell(dataclasses.replace(r, element=sub.element, value=sub.value))
                    else:
                        checks[sub]["trials"][r.k_e] = r
                        checks[sub]["missing"].discard(r.k_e)
            advance_all()
            report()
    finally:
        runner.close()
    wall = time.perf_counter() - t0
    out: dict[str, dict[str, Any]] = {}
    for el, chain in chains.items():
        points = [x.result() for x in chain]
        if s.model == "paddle":
            for p in points:
                p.update(_closed_forms(el, p["value"]))
        by_value = {p["value"]: p for p in points}
        interval = [
            _interval_verdict(checks[(el, v)], by_value[v])
            for v in check_values[el]
            if (el, v) in checks
        ]
        values = [float(v) for v in jobs[el]]
        out[el] = _result_dict(s, el, values, points, interval, chain, wall)
        out[el]["physical_trials"] = len(known)
    if progress is not None:
        progress(1.0)
    return out


def _pick(values: list[float], n: int) -> list[float]:
    if n <= 0 or not values:
        return []
    if n >= len(values):
        return list(values)
    idx = sorted({round(i * (len(values) - 1) / max(1, n - 1)) for i in range(n)})
    return [values[i] for i in idx]


def _interval_ks(k_max: float | None, k_max_stable: float | None, s: ZwidthSettings) -> list[float]:
    ks: set[float] = set()
    for k in (k_max, k_max_stable):
        if k is None or k <= s.k_floor or k >= K_CAP:
            continue
        for f in (0.1, 0.3, 0.6, 0.9, 1.5):
            kk = k * f
            if s.k_floor < kk < K_CAP:
                ks.add(float(np.float64(f"{kk:.6g}")))
    return sorted(ks)


def _interval_verdict(check: dict[str, Any], point: dict[str, Any]) -> dict[str, Any]:
    """Is each criterion's ok set an interval [0, k_max]? (verdicts below and above k_max)."""
    trials: dict[float, TrialResult] = check["trials"]
    out: dict[str, Any] = {"value": check["value"], "k_e": sorted(trials)}
    for c, key in (("passive", "k_max"), ("stable", "k_max_stable")):
        k_ok, k_bad = point[f"{key}_bracket"]
        if k_ok is None:
            continue
        above = math.inf if k_bad is None else k_bad
        bad = [
            k
            for k, r in sorted(trials.items())
            if (k <= k_ok and not getattr(r, c)) or (k >= above and getattr(r, c))
        ]
        out[c] = {
            "verdicts": [bool(getattr(trials[k], c)) for k in sorted(trials)],
            "is_interval": not bad and not point.get(f"{key}_anomalies"),
            "violations": bad + list(point.get(f"{key}_anomalies", [])),
        }
    return out


def _closed_forms(element: str, value: float) -> dict[str, Any]:
    from hule_viz.analysis import paddle

    T = SessionConfig().plant.T
    d = SessionConfig().plant.delay
    if element != "damping":
        return {"k_stability": None, "k_passivity": None, "k_passivity_device": None}
    pp = paddle.paddle_params()
    return {
        "k_stability": paddle.k_stability(pp.b, value, T, d),
        "k_passivity": paddle.k_passivity_port(value, T, d),
        "k_passivity_device": paddle.k_passivity_device(pp.b, value, T, d),
    }


def _result_dict(
    s: ZwidthSettings,
    element: str,
    values: list[float],
    points: list[dict[str, Any]],
    interval: list[dict[str, Any]],
    searchers: list[Searcher],
    wall: float,
) -> dict[str, Any]:
    param, unit = ELEMENT_PARAM[element]
    crit, source = _critical_value(values, points)
    trial_time = [r.wall_time_s for x in searchers for r in x.trials.values()]
    trial_cpu = [r.extra.get("cpu_s", math.nan) for x in searchers for r in x.trials.values()]
    return {
        "element": element,
        "model": s.model,
        "controller": s.controller,
        "t_f": s.t_f,
        "param": param,
        "unit": unit,
        "points": points,
        "eps": {"fraction": s.eps_fraction, "min_J": s.eps_min,
                "rule": "eps = max(min_J, fraction x peak stored spring energy) [J]"},
        "resolution": s.rel_tol,
        "critical_value": crit,
        "critical_source": source,
        "interval_checks": interval,
        "trials": sum(len(x.trials) for x in searchers),
        "trial_time_s": float(np.mean(trial_time)) if trial_time else 0.0,
        "trial_cpu_s": float(np.mean(trial_cpu)) if trial_cpu else 0.0,
        "wall_time_s": wall,
        "settings": dataclasses.asdict(s),
    }  # fmt: skip


def _critical_value(values: list[float], points: list[dict[str, Any]]) -> tuple[float, str]:
    """The element value at which the rendered k_max falls to 0 (the paper's critical value).

    The first value after a non-zero k_max where k_max is 0 again; if the grid never gets
    there, its largest value (and the source says so).
    """
    seen = False
    for v, p in zip(values, points, strict=True):
        if (p["k_max"] or 0.0) > 0:
            seen = True
        elif seen and v > 0:
            return v, "first value with k_max = 0"
    return (max(values) if values else 1.0), "largest value of the grid (k_max > 0 throughout)"


# --------------------------------------------------------------------------- checks
def check_interval(
    element: str,
    value: float,
    ks: Iterable[float],
    s: ZwidthSettings | None = None,
) -> list[TrialResult]:
    """Trials at each k_e of ``ks`` [N/m] (in this process): to check the interval assumption."""
    st = (s or ZwidthSettings()).resolved().validate()
    return [run_trial(st, element, float(value), float(k)) for k in ks]


def eps_sensitivity(
    jobs: Mapping[str, Sequence[float]],
    tolerances: Sequence[tuple[float, float]],
    *,
    workers: int = 1,
    settings: ZwidthSettings | None = None,
) -> list[dict[str, Any]]:
    """k_max (E_c criterion only) for each passivity tolerance (eps_fraction [-], eps_min [J]).

    Returns rows {element, value, param, unit, eps_fraction, eps_min, k_max, bracket}.
    """
    base = settings or ZwidthSettings()
    rows: list[dict[str, Any]] = []
    for frac, floor in tolerances:
        st = dataclasses.replace(base, eps_fraction=frac, eps_min=floor, criteria=("passive",))
        out = run_sweeps(st, jobs, workers=workers)
        for el, r in out.items():
            for p in r["points"]:
                rows.append({
                    "element": el, "value": p["value"], "param": r["param"], "unit": r["unit"],
                    "eps_fraction": frac, "eps_min": floor, "k_max": p["k_max"],
                    "bracket": p["k_max_bracket"],
                })  # fmt: skip
    return rows


# --------------------------------------------------------------------------- cache
def _repo_root() -> Path:
    return Path(__file__).resolve().parent.parent.parent


def cache_dir() -> Path:
    """``assets/zwidth/cache`` of the repository."""
    return _repo_root() / "assets" / "zwidth" / "cache"


_CONTROLLER_FILES = {
    "vdc": "vdc.py", "impedance": "impedance.py", "nabic": "nabic.py", "mfai": "mfai.py",
    "render": "render.py",
}  # fmt: skip
"""The module of each controller: the others' modules are left out of a sweep's code hash."""


def code_hash(paddle: bool = False, controller: str = "") -> str:
    """SHA-256 over the simulation's source files (a change invalidates cached results).

    paddle: include ``analysis/paddle.py`` (paddle sweeps); controller:
    leave the modules of the other controllers out.
    """
    pkg = Path(__file__).resolve().parent.parent
    skip = {f"control/{f}" for c, f in _CONTROLLER_FILES.items() if controller and c != controller}
    h = hashlib.sha256()
    for pattern in (*_CODE_FILES, "analysis/paddle.py") if paddle else _CODE_FILES:
        for p in sorted(pkg.glob(pattern)):
            if p.relative_to(pkg).as_posix() in skip:
                continue
            h.update(p.relative_to(pkg).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def params_key(s: ZwidthSettings, element: str, values: Sequence[float]) -> dict[str, Any]:
    """Every parameter that affects a sweep's result (the cache key before hashing)."""
    from hule_viz.model import model_file_hash

    s = s.resolved()
    cfg = _session_config(s)
    return {
        "settings": dataclasses.asdict(s),
        "element": element,
        "values": [float(v) for v in values],
        "session": cfg.to_dict(),
        "model_file": model_file_hash(s.model),
        "search_version": SEARCH_VERSION,
    }


def _key_hash(key: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]


def _cache_path(key: dict[str, Any]) -> Path:
    k = key["settings"]
    return cache_dir() / f"{k['model']}_{key['element']}_{_key_hash(key)}.json"


def _cache_load(key: dict[str, Any], *, strict: bool = True) -> dict[str, Any] | None:
    path = _cache_path(key)
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        log.warning("unreadable Z-width cache file %s", path)
        return None
    if data.get("key") != json.loads(json.dumps(key)):
        return None
    if data.get("code_hash") != _code_hash_for(key):
        if strict:
            return None
        log.warning("Z-width cache %s was computed by another version of the simulation code", path)
    result: dict[str, Any] = data["result"]
    return result


def _code_hash_for(key: dict[str, Any]) -> str:
    st = key["settings"]
    paddle = st["model"] == "paddle"
    return code_hash(paddle=paddle, controller=st["controller"])


def _cache_store(key: dict[str, Any], result: dict[str, Any]) -> Path:
    path = _cache_path(key)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial")
    data = {"key": key, "code_hash": _code_hash_for(key), "result": to_json(result)}
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)
    return path


def load_zwidth_curve(element: str) -> list[tuple[float, float]] | None:
    """(value, k_max [N/m]) of the cached sweep with the default settings, or None.

    Default settings: model hule7, the default controller, t_f = 5 s, the paper's grid. A cache
    computed by an older version of the simulation code is still returned (with a warning).
    """
    if element not in PAPER_VALUES:
        return None
    try:
        key = params_key(ZwidthSettings(), element, PAPER_VALUES[element])
    except (OSError, ValueError):
        return None
    result = _cache_load(key, strict=False)
    if result is None:
        return None
    return [(float(p["value"]), float(p["k_max"])) for p in result["points"]]


# --------------------------------------------------------------------------- API
def parse_values(text: str | None, element: str) -> list[float]:
    """``paper`` (or None) -> the paper's grid; ``START:STOP:STEP`` (STOP included) or ``a,b,c``."""
    if text is None or text == "paper":
        return list(PAPER_VALUES[element])
    try:
        if ":" in text:
            a, b, c = (float(x) for x in text.split(":"))
            if c <= 0 or b < a:
                raise ValueError
            n = math.floor((b - a) / c + 1e-9) + 1
            vals = [round(a + i * c, 10) for i in range(n)]
        else:
            vals = [float(x) for x in text.split(",")]
    except ValueError as exc:
        raise ParamError(
            "values", f"expected 'paper', START:STOP:STEP or a,b,c; got {text!r}"
        ) from exc
    if not vals or len(vals) > 200 or any(not math.isfinite(v) or v < 0 for v in vals):
        raise ParamError("values", "need 1..200 finite values >= 0")
    param, _ = ELEMENT_PARAM[element]
    from hule_viz.params import PARAMS

    spec = PARAMS.get(param)
    if spec is not None and any(v > spec.hi for v in vals):
        raise ParamError("values", f"{param} must be <= {spec.hi:g} {spec.unit}")
    return vals


def run_zwidth(
    element: str,
    values: list[float] | None = None,
    model: str = "hule7",
    t_f: float = 5.0,
    workers: int = 1,
    progress: Callable[[float], None] | None = None,
    *,
    controller: str = "",
    use_cache: bool = True,
    interval_points: int = 3,
    settings: ZwidthSettings | None = None,
) -> dict[str, Any]:
    """The ``hule-viz zwidth --json`` object (DESIGN.md), from the cache when possible.

    element: damping, mass or tdpa; values: element values (b_e [Ns/m], m_d [kg], alpha_max
    [Ns/m]; None = the paper's grid); t_f: approach duration [s]; workers: processes;
    progress: called with the fraction done in [0, 1].

    Raises:
        ParamError: a bad element, model, value list or t_f.
    """
    if element not in ELEMENT_PARAM:
        raise ParamError("element", f"must be one of {', '.join(ELEMENT_PARAM)}; got {element!r}")
    if model == "paddle" and element == "tdpa":
        raise ParamError("element", "tdpa is not available on the paddle model")
    if not isinstance(workers, int) or not (1 <= workers <= 64):
        raise ParamError("workers", f"must be an integer in [1, 64]; got {workers!r}")
    vals = list(PAPER_VALUES[element]) if values is None else [float(v) for v in values]
    base = settings or ZwidthSettings()
    s = dataclasses.replace(
        base, model=model, t_f=float(t_f), controller=controller or base.controller
    )
    s = s.resolved().validate()
    key = params_key(s, element, vals)
    t0 = time.perf_counter()
    if use_cache:
        hit = _cache_load(key)
        if hit is not None:
            hit = dict(hit)
            hit["cache"] = "hit"
            hit["compute_wall_time_s"] = hit.get("wall_time_s")
            hit["wall_time_s"] = time.perf_counter() - t0
            hit["workers"] = workers
            if progress is not None:
                progress(1.0)
            return hit
    result = run_sweeps(
        s, {element: vals}, workers=workers, progress=progress, interval_points=interval_points
    )[element]
    result["cache"] = "miss"
    result["workers"] = workers
    path = _cache_store(key, result)
    root = _repo_root()
    result["cache_file"] = str(path.relative_to(root) if path.is_relative_to(root) else path)
    return result


# --------------------------------------------------------------------------- outputs
def write_outputs(result: dict[str, Any], out_dir: Path) -> dict[str, str]:
    """JSON, CSV and PNG of one sweep into ``out_dir``; returns the paths written."""
    from hule_viz.analysis.plots import plot_zwidth

    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"zwidth_{result['model']}_{result['element']}"
    paths = {"json": out_dir / f"{stem}.json", "csv": out_dir / f"{stem}.csv",
             "png": out_dir / f"{stem}.png"}  # fmt: skip
    tmp = paths["json"].with_suffix(".json.partial")
    tmp.write_text(json.dumps(to_json(result), indent=1))
    tmp.replace(paths["json"])
    _write_csv(result, paths["csv"])
    plot_zwidth({result["element"]: result}, paths["png"])
    return {k: str(v) for k, v in paths.items()}


def _write_csv(result: dict[str, Any], path: Path) -> None:
    param, unit = result["param"], result["unit"]
    cols = [f"{param} [{unit}]", "k_max [N/m]", "k_max_bad [N/m]", "k_max_stable [N/m]",
            "k_max_stable_bad [N/m]", "trials"]  # fmt: skip
    paddle = result["model"] == "paddle"
    if paddle:
        cols += ["k_stability [N/m]", "k_passivity [N/m]"]
    tmp = path.with_suffix(".csv.partial")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for p in result["points"]:
            row = [p["value"], p["k_max"], p["k_max_bracket"][1], p["k_max_stable"],
                   p["k_max_stable_bracket"][1], p["trials"]]  # fmt: skip
            if paddle:
                row += [p.get("k_stability"), p.get("k_passivity")]
            w.writerow(["" if v is None else v for v in row])
    tmp.replace(path)


def _format(result: dict[str, Any]) -> str:
    param, unit = result["param"], result["unit"]
    paddle = result["model"] == "paddle"
    head = (
        f"Z-width, {result['model']} / {result['controller']}, element {result['element']}, "
        f"t_f {result['t_f']:g} s, eps = max({result['eps']['min_J']:g} J, "
        f"{result['eps']['fraction']:g} x peak spring energy), resolution "
        f"{100 * result['resolution']:g} %"
    )
    cols = f"{param + ' [' + unit + ']':>14} {'k_max [N/m]':>12} {'k_max_stable':>13}"
    if paddle:
        cols += f" {'k_passivity':>12} {'k_stability':>12}"
    lines = [head, cols]
    for p in result["points"]:
        line = f"{p['value']:>14g} {_g(p['k_max']):>12} {_g(p['k_max_stable']):>13}"
        if paddle:
            kp, ks = p.get("k_passivity"), p.get("k_stability")
            line += f" {_g(kp):>12} {_g(ks):>12}"
        lines.append(line)
    for c in result.get("interval_checks", []):
        for crit in CRITERIA:
            v = c.get(crit)
            if v is not None and not v["is_interval"]:
                lines.append(f"  NOT an interval ({crit}) at {param} = {c['value']:g}: "
                             f"k_e {v['violations']}")  # fmt: skip
    if result.get("interval_checks"):
        lines.append(
            f"  interval checks at {param} = "
            f"{', '.join(format(c['value'], 'g') for c in result['interval_checks'])}"
        )
    lines.append(f"  {result['trials']} trials, {result['wall_time_s']:.1f} s wall"
                 f" ({result.get('cache', 'miss')} cache)")  # fmt: skip
    return "\n".join(lines)


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.5g}"


class _Bar:
    """A one-line progress bar on stderr (only on a terminal)."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.tty = sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, frac: float) -> None:
        if not self.tty:
            return
        n = int(30 * frac)
        el = time.perf_counter() - self.t0
        sys.stderr.write(
            f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f} % {el:6.1f} s"
        )
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()


def cli_zwidth(args: argparse.Namespace) -> int:
    """``hule-viz zwidth``: sweep, print (or ``--json``), write ``--out DIR``."""
    element = args.element
    model = getattr(args, "model", "hule7")
    values = parse_values(getattr(args, "values", "paper"), element)
    controller = getattr(args, "controller", "") or ""
    if model == "paddle" or (controller == "vdc" and "vdc" not in _available()):
        controller = ""  # the default: render on the paddle; impedance until vdc exists
    workers = int(getattr(args, "workers", 1) or 1)
    bar = _Bar(f"zwidth {element}") if not getattr(args, "json", False) else _Bar("")
    eps = getattr(args, "eps", None)  # optional flags (--eps, --checks, --no-cache)
    settings = ZwidthSettings(eps_fraction=-1.0 if eps is None else float(eps))
    checks = getattr(args, "checks", None)
    result = run_zwidth(
        element, values, model=model, t_f=float(getattr(args, "tf", 5.0)), workers=workers,
        progress=bar, controller=controller, use_cache=not getattr(args, "no_cache", False),
        interval_points=3 if checks is None else int(checks), settings=settings,
    )  # fmt: skip
    out = getattr(args, "out", None)
    if out:
        result["files"] = write_outputs(result, Path(out))
    if getattr(args, "json", False):
        print(json.dumps(to_json(result)))
    else:
        print(_format(result))
    return 0


def _available() -> list[str]:
    from hule_viz.control import available_controllers

    return available_controllers()
