"""Trials in lockstep batches (:mod:`hule_viz.batch`): the same results as one by one.

:func:`run_trials` runs several trials of one setting together: each is the pre-contact
snapshot's copy with its k_e and element value (:func:`.trial.trial_session`), and
:func:`hule_viz.batch.run_sessions` steps them in one compiled call per control period, to the
bit as the serial path (``tests/test_batch.py``; ``tests/test_zwidth_batch.py`` compares whole
sweeps). Trials the batch does not support (another controller, some device models) run
serially inside it; paddle trials and trials without a snapshot run by
:func:`.trial.run_trial`.

:class:`TrialQueue` collects the trials a sweep submits between two waits so that an executor
can hand them out as batches (``flush``).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from typing import Any

from hule_viz.verdicts import judge

from .settings import ZwidthSettings
from .trial import (
    TrialResult,
    decided_early,
    precontact_session,
    run_trial,
    settings_key,
    trial_result,
    trial_session,
)

__all__ = ["Spec", "TrialQueue", "batch_job", "on_done", "run_trials"]

Spec = tuple[str, float, float, frozenset[str]]
"""A trial of a batch: (element, value, k_e [N/m], verdicts needed)."""


def run_trials(
    s: ZwidthSettings, specs: Sequence[Spec], threads: int = 1, mode: str = "auto"
) -> list[TrialResult]:
    """The trials ``specs`` of resolved settings ``s``, batched where they can be.

    threads: MuJoCo threads of the batch's threads mode; mode: the engine's mode
    (:func:`hule_viz.batch.run_sessions`: auto, fused, threads; the same results). Each
    result's ``wall_time_s`` and ``cpu_s`` are its batch's divided by the batch size.
    """
    if s.model == "paddle" or not s.snapshot:
        return [run_trial(s, *spec) for spec in specs]
    base, info = precontact_session(s)
    if not info["contact_free"]:
        return [run_trial(s, *spec) for spec in specs]
    early = [i for i, spec in enumerate(specs) if decided_early(s, spec[3])]
    if early:  # these stop early one by one; the rest run as a batch
        rest = [spec for i, spec in enumerate(specs) if i not in early]
        done = dict(zip(early, (run_trial(s, *specs[i]) for i in early), strict=True))
        batched = iter(run_trials(s, rest, threads, mode) if rest else [])
        return [done[i] if i in done else next(batched) for i in range(len(specs))]
    from hule_viz.batch import run_sessions

    t0 = time.perf_counter()
    sessions = [trial_session(s, el, v, k, base) for el, v, k, _ in specs]
    setup = (time.perf_counter() - t0) / max(1, len(specs))
    outcomes = run_sessions(sessions, threads=threads, mode=mode)
    out = []
    for x, o, (el, v, k, _) in zip(sessions, outcomes, specs, strict=True):
        r = trial_result(x, judge(x), el, v, k, o.wall_time_s + setup, o.cpu_s, s)
        r.extra["batched"] = float(o.batched)  # 0: the batch ran it serially (o.fallback)
        out.append(r)
    return out


def batch_job(
    sd: dict[str, Any], specs: list[Spec], threads: int = 1, mode: str = "auto"
) -> list[TrialResult]:
    """:func:`run_trials` from plain data (picklable for a worker process or a cluster node)."""
    return run_trials(ZwidthSettings.from_data(sd), specs, threads, mode)


class TrialQueue:
    """Trials submitted and not yet handed out: in batches by settings (:meth:`flush`), or the
    most urgent first (:meth:`take`: by priority, then in the order submitted)."""

    def __init__(self) -> None:
        self._items: list[tuple[ZwidthSettings, Spec, cf.Future[TrialResult]]] = []
        self._rank: dict[int, tuple[float, int]] = {}  # id(future) -> (priority, sequence)
        self._seq = 0

    def __len__(self) -> int:
        return len(self._items)

    def add(self, s: ZwidthSettings, spec: Spec, priority: float = 0) -> cf.Future[TrialResult]:
        """Queue a trial; priority: lowest first (below 1: a search waits for it)."""
        fut: cf.Future[TrialResult] = cf.Future()
        self._items.append((s, spec, fut))
        self._rank[id(fut)] = (priority, self._seq)
        self._seq += 1
        return fut

    def take(self, k: int) -> list[tuple[ZwidthSettings, Spec, cf.Future[TrialResult]]]:
        """Remove and return the ``k`` most urgent trials still wanted (not cancelled)."""
        self._items = [it for it in self._items if not it[2].cancelled()]
        self._items.sort(key=lambda it: self._rank[id(it[2])])
        out, self._items = self._items[:k], self._items[k:]
        for it in out:
            del self._rank[id(it[2])]
        return out

    def flush(
        self,
        n_chunks: int,
        run: Callable[[ZwidthSettings, list[Spec]], cf.Future[list[TrialResult]] | None],
        run_now: Callable[[ZwidthSettings, list[Spec]], list[TrialResult]] | None = None,
    ) -> None:
        """Hand the queued trials out: per settings, in up to ``n_chunks`` chunks, each to
        ``run`` (a future of the chunk's results) or, when given, ``run_now`` (in this thread).
        """
        items = [it for it in self._items if not it[2].cancelled()]
        self._items = []
        self._rank.clear()
        groups: dict[str, list[tuple[ZwidthSettings, Spec, cf.Future[TrialResult]]]] = {}
        for it in items:
            groups.setdefault(settings_key(it[0]), []).append(it)
        for group in groups.values():
            s = group[0][0]
            n = max(1, min(n_chunks, len(group)))
            for chunk in (group[i::n] for i in range(n)):
                specs = [spec for _, spec, _ in chunk]
                futs = [f for _, _, f in chunk]
                if run_now is not None:
                    _deliver(futs, _capture(run_now, s, specs))
                    continue
                job = run(s, specs)
                assert job is not None
                job.add_done_callback(functools.partial(on_done, futs))


def on_done(futs: list[cf.Future[TrialResult]], job: cf.Future[list[TrialResult]]) -> None:
    """Hand a finished batch job's results (or its error) to the trials' futures."""
    _deliver(futs, _outcome(job))


def _capture(
    fn: Callable[[ZwidthSettings, list[Spec]], list[TrialResult]],
    s: ZwidthSettings,
    specs: list[Spec],
) -> list[TrialResult] | BaseException:
    try:
        return fn(s, specs)
    except Exception as exc:  # surfaced through each trial's future
        return exc


def _outcome(job: cf.Future[list[TrialResult]]) -> list[TrialResult] | BaseException:
    if job.cancelled():
        return cf.CancelledError()
    exc = job.exception()
    return exc if exc is not None else job.result()


def _deliver(futs: list[cf.Future[TrialResult]], out: list[TrialResult] | BaseException) -> None:
    for i, f in enumerate(futs):
        if f.done():
            continue
        try:
            if isinstance(out, BaseException):
                f.set_exception(out)
            else:
                f.set_result(dataclasses.replace(out[i]))
        except cf.InvalidStateError:  # cancelled meanwhile
            pass
