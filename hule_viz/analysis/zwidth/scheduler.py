"""The sweep's event loop: every (element, value) search of a job list over one executor.

The values of each element form a chain in the given order: a value's criteria start together,
from the predictions of the previous values' results (:func:`.search.predict`), once every
previous value's search is done (coarse to fine: done at the coarse resolution; the
refinement then runs every value at once). Trials at value 0 are the same experiment for every
element (no element) and are shared. Trials that finish together are handled in a fixed order,
and a search narrows its brackets once a round of its own trials is in, so the results do not
depend on the executor, the number of workers or the machine's load."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from hule_viz.errors import HuleVizError

from .checks import interval_ks, interval_verdict, nearby, pick
from .executor import Executor, LocalExecutor
from .report import closed_forms, result_dict
from .search import Searcher, predict, predicted_step
from .settings import CRITERIA, ZwidthSettings
from .trial import TrialResult
from .trial import delivers as trial_delivers

__all__ = ["CancelFlag", "SweepCancelled", "physical", "run_sweeps"]

log = logging.getLogger(__name__)

UNSTARTED = 6
"""Search trials expected of a criterion's search that has not started (for :func:`urgency`)."""

_Key = tuple[str, float, float]
"""A physical trial: (element or "none", value, k_e)."""


class CancelFlag(Protocol):
    """Anything with ``is_set()`` (a :class:`threading.Event`)."""

    def is_set(self) -> bool: ...


class SweepCancelled(HuleVizError):
    """The sweep was cancelled through its cancel flag before it finished."""


def _coincide(x: Searcher, s: ZwidthSettings) -> bool:
    """Are ``x``'s passive and stable limits one (within two resolution steps, both > 0)?"""
    kp, ks = x.k_of("passive"), x.k_of("stable")
    if not (x.done_c("passive") and x.done_c("stable")) or kp <= 0.0 or ks <= 0.0:
        return False
    return max(kp / ks, ks / kp) <= (1.0 + max(x.tol, s.rel_tol)) ** 2


def physical(element: str, value: float) -> tuple[str, float]:
    """Trials of every element at value 0 are the same experiment (no element): share them."""
    return ("none", 0.0) if value == 0.0 else (element, value)


def run_sweeps(
    s: ZwidthSettings,
    jobs: Mapping[str, Sequence[float]],
    *,
    workers: int = 1,
    progress: Callable[[float], None] | None = None,
    interval_points: int = 0,
    on_trial: Callable[[TrialResult], None] | None = None,
    on_point: Callable[[str, dict[str, Any]], None] | None = None,
    on_band: Callable[[str, dict[str, Any]], None] | None = None,
    cancel: CancelFlag | None = None,
    executor: Executor | None = None,
    batch: bool = True,
    lookahead: int | None = None,
) -> dict[str, dict[str, Any]]:
    """Search every (element, value) of ``jobs`` in one executor; results per element (no cache).

    progress: called with the fraction done in [0, 1] after every finished trial; on_trial:
    called with each finished trial; on_point: called with (element, point) when a value's
    search is done (its k_max and k_max_stable final; interval checks may still run);
    on_band: called with (element, point) each time a value's brackets reach a pass's
    resolution (coarse to fine, ``s.coarse``: first every value at ``coarse``, then each at
    ``rel_tol``; the point's ``resolution`` says which; its brackets are the band lo..hi);
    cancel: checked between trials, :class:`SweepCancelled` when set; executor: where trials
    run (default: a :class:`.executor.LocalExecutor` of ``workers`` processes, running lockstep
    batches unless ``batch`` is False; closed here).
    interval_points: for that many values per element (first, last, evenly between) also run
    the interval-check trials (:mod:`.checks`) once the search is done. lookahead: while a
    criterion waits for its verdict at k_e, also run the k_e it would ask next after either
    verdict, that many levels deep (:meth:`.search.Searcher.lookahead`; None: the executor's
    ``lookahead``, 1 on a pool or a cluster, 0 in this process). It changes no result: a
    criterion learns only from the k_e it asks for, and a trial's verdicts do not depend on
    when it ran. A look-ahead trial that a search or a check asks for while it is still queued
    is submitted again at the asker's priority (``docs/zwidth.md``, "Look-ahead trials").
    With an executor that takes priorities (``prioritized``), a search's trials go first (the
    one with the longest chain of search trials still ahead of it first: :func:`urgency`),
    then the interval checks, then the look-ahead ones, and queued look-ahead trials that no
    search will ask for any more are dropped. An executor with ``prepare`` is handed the
    settings first, to start its workers on them.
    """
    s = s.resolved().validate()
    t0 = time.perf_counter()
    chains = {el: [Searcher(el, float(v), s) for v in vals] for el, vals in jobs.items()}
    searchers = [x for chain in chains.values() for x in chain]
    check_values = {
        el: pick([float(v) for v in vals], interval_points) for el, vals in jobs.items()
    }
    checks: dict[tuple[str, float], dict[str, Any]] = {}
    known: dict[_Key, TrialResult] = {}  # physical trial -> merged result
    reported: set[int] = set()  # searchers whose point went to on_point
    banded: set[tuple[int, float]] = set()  # (searcher, resolution) that went to on_band
    coarse_pass = [s.coarse > s.rel_tol]  # every value is searched to s.coarse first
    runner = executor if executor is not None else LocalExecutor(workers, batch=batch)
    prepare = getattr(runner, "prepare", None)  # start the workers on these settings now
    if prepare is not None:
        prepare(s)
    if lookahead is None:  # the executor's choice: 1 on a pool or a cluster, 0 in this process
        lookahead = int(getattr(runner, "lookahead", 0))
    ranked = bool(getattr(runner, "prioritized", False))  # submit takes a priority
    wanted: set[tuple[_Key, str]] = set()  # look-ahead trials the searches still want

    def submit(el: str, val: float, k: float, need: frozenset[str], priority: float) -> Any:
        """A trial for the executor: priority in [0, 1) for a search (:func:`urgency`), 1 a
        check, 2 a look-ahead."""
        if ranked:
            return runner.submit(s, el, val, k, need, priority=priority)  # type: ignore[call-arg]
        return runner.submit(s, el, val, k, need)

    # future -> (physical trial key, criteria asked, subscribers: a Searcher or a check key)
    flying: dict[cf.Future[TrialResult], tuple[_Key, set[str], list[Any]]] = {}
    done_trials = 0
    shown = 0.0

    def delivers(need: frozenset[str]) -> set[str]:
        """The verdicts a trial asked for ``need`` gives (:func:`.trial.delivers`)."""
        return set(trial_delivers(s, need))

    def report() -> None:
        nonlocal shown
        if progress is None:
            return
        waited = sum(1 for _, _, subs in flying.values() if subs)
        remaining = sum(x.remaining_estimate() for x in searchers) + waited
        frac = done_trials / max(1, done_trials + remaining)
        shown = max(shown, min(frac, 0.999))
        progress(shown)

    def ask(sub: Any, el: str, val: float, k: float, need: frozenset[str]) -> TrialResult | None:
        """The known result if it answers ``need``; else subscribe to a trial (submitting one
        for what no trial in flight evaluates)."""
        key = (*physical(el, val), k)
        have = known.get(key)
        if have is not None:
            need = frozenset(c for c in need if getattr(have, c) is None)
            if not need:
                return have
        for fut, (k2, asked, subs) in list(flying.items()):
            if k2 == key and asked & need:
                if not subs and ranked and fut.cancel():
                    # a look-ahead trial still queued, at the look-ahead's priority: submit it
                    # again below at this one's (a search or a check must not wait behind
                    # every other search and check)
                    del flying[fut]
                    continue
                if sub not in subs:
                    subs.append(sub)
                need = frozenset(need - asked)
        if need:
            priority = urgency(sub, need) if isinstance(sub, Searcher) else 1
            flying[submit(el, val, k, need, priority)] = (key, delivers(need), [sub])
        return None

    def urgency(x: Searcher, need: frozenset[str]) -> float:
        """A search trial's priority in [0, 1): the longer the chain still ahead of it (the
        trials its criteria's searches at this and the later values still expect), the smaller
        (the sooner it runs): the longest chain bounds when the map is complete."""
        chain = chains[x.element]
        left = 0
        for c in need:
            n = 0
            for y in chain[chain.index(x) :]:
                n += y.remaining_estimate((c,)) if y.active(c) else UNSTARTED
            left = max(left, n)
        return 1.0 / (2.0 + left)

    def speculate(el: str, val: float, k: float, c: str) -> None:
        """Run a trial nobody asked for yet (a look-ahead k_e), unless known or in flight."""
        key = (*physical(el, val), k)
        wanted.add((key, c))
        have = known.get(key)
        if have is not None and getattr(have, c) is not None:
            return
        if any(k2 == key and c in asked for k2, asked, _ in flying.values()):
            return
        need = frozenset((c,))
        flying[submit(el, val, k, need, 2)] = (key, delivers(need), [])

    def activate(chain: list[Searcher], i: int) -> None:
        """Start the criteria of value ``i`` once every previous value is done (at the pass's
        resolution), all at once (so its first round holds both, whatever finished first):
        from the prediction of their results, stepping by the chain's last prediction's miss
        (:func:`.search.predicted_step`); where the previous value's two limits coincided,
        both from one prediction (their trials are then shared)."""
        x, prev = chain[i], chain[:i]
        if x.active(s.criteria[0]) or not all(y.done for y in prev):
            return  # both criteria start together, in one round: when every previous value is in
        ready = list(s.criteria)
        guess = {c: predict([y.k_of(c) for y in prev]) for c in ready}
        step = {c: predicted_step([y.prediction_error(c) for y in prev], s.rel_tol)
                for c in ready}  # fmt: skip
        if len(ready) == 2 and prev and _coincide(prev[-1], s):
            p = [guess[c] for c in ready]
            if all(g is not None and g > 0.0 for g in p):
                shared = float(np.sqrt(p[0] * p[1]))  # type: ignore[operator]
                guess = {c: shared for c in ready}
                step = {c: max(step.values()) for c in ready}
        for c in ready:
            x.activate(c, guess[c], step[c] if guess[c] is not None else None)

    def feed(x: Searcher) -> None:
        while True:
            progressed = False
            for k, need in x.requests().items():
                r = ask(x, x.element, x.value, k, need)
                if r is not None:
                    x.tell(dataclasses.replace(r, element=x.element, value=x.value))
                    progressed = True
                    continue
                for c in need:
                    for k2 in x.lookahead(c, k, lookahead):
                        speculate(x.element, x.value, k2, c)
            if not progressed:
                break
        key = (x.element, x.value)
        band(x)
        if x.final and on_point is not None and id(x) not in reported:
            reported.add(id(x))
            on_point(x.element, x.result())
        if x.final and x.value in check_values[x.element] and key not in checks:
            res = x.result()
            checks[key] = {"value": x.value, "trials": {}, "missing": set()}
            for k in interval_ks(res["k_max"], res["k_max_stable"], s):
                both = [k2 for k2 in x.trials if None not in (x.verdict(k2, c) for c in CRITERIA)]
                near = nearby(k, both)  # a search trial close enough serves the check
                if near is not None:
                    checks[key]["trials"][near] = x.trials[near]
                    continue
                r = ask(key, x.element, x.value, k, frozenset(CRITERIA))
                if r is None:
                    checks[key]["missing"].add(k)
                else:
                    checks[key]["trials"][k] = r

    def band(x: Searcher) -> None:
        """on_band once per value and resolution, when its brackets reach it."""
        if x.done and on_band is not None and (id(x), x.tol) not in banded:
            banded.add((id(x), x.tol))
            on_band(x.element, {**x.result(), "resolution": x.tol})

    def advance_all() -> None:
        wanted.clear()
        if coarse_pass[0] and all(x.done for x in searchers):
            coarse_pass[0] = False  # every value at the coarse resolution: refine them all
            for x in searchers:
                band(x)
                x.refine()
        for chain in chains.values():
            for i, x in enumerate(chain):
                activate(chain, i)
                feed(x)
        if ranked:  # drop the queued look-ahead trials no search will ask for any more
            for fut, (key, asked, subs) in list(flying.items()):
                if not subs and not any((key, c) in wanted for c in asked) and fut.cancel():
                    del flying[fut]

    def finish(fut: cf.Future[TrialResult]) -> None:
        nonlocal done_trials
        key, _, subs = flying.pop(fut)
        r = fut.result()
        done_trials += 1
        log.info(
            "trial %s=%g k_e=%g: passive %s stable %s (E_c_min %.3g J, eps %.3g J, %s) %.2f s",
            r.element, r.value, r.k_e, r.passive, r.stable, r.E_c_min, r.eps, r.reason,
            r.wall_time_s,
        )  # fmt: skip
        old = known.get(key)
        if old is not None:
            for c in CRITERIA:
                if getattr(r, c) is None:
                    setattr(r, c, getattr(old, c))
            r.extra = {**old.extra, **r.extra}
        known[key] = r
        if on_trial is not None:
            on_trial(r)
        for sub in subs:
            if isinstance(sub, Searcher):
                sub.tell(dataclasses.replace(r, element=sub.element, value=sub.value))
            else:
                checks[sub]["trials"][r.k_e] = r
                checks[sub]["missing"].discard(r.k_e)

    timeout = None if cancel is None else 0.2
    flush = getattr(runner, "flush", None)  # a batching executor runs its queue here
    try:
        advance_all()
        report()
        while any(subs for _, _, subs in flying.values()):  # a search waits for a trial
            if flush is not None:
                flush()
            if cancel is not None and cancel.is_set():
                raise SweepCancelled("the Z-width sweep was cancelled")
            finished, _ = cf.wait(list(flying), timeout=timeout, return_when=cf.FIRST_COMPLETED)
            if not finished:
                continue
            # a fixed order within a batch (the results do not depend on it)
            for fut in sorted(finished, key=lambda f: (flying[f][0], sorted(flying[f][1]))):
                finish(fut)
            advance_all()
            report()
    finally:
        for fut in flying:  # look-ahead trials no search needed, or a cancelled sweep's
            fut.cancel()
        if executor is None:
            runner.close()
    wall = time.perf_counter() - t0
    # the physical trials the searches and checks used (not the look-ahead ones no search
    # asked for: how many ran depends on the timing)
    used = {(*physical(x.element, x.value), k) for x in searchers for k in x.trials}
    used |= {(*physical(el, v), k) for (el, v), c in checks.items() for k in c["trials"]}
    out: dict[str, dict[str, Any]] = {}
    for el, chain in chains.items():
        points = [x.result() for x in chain]
        if s.model == "paddle":
            for p in points:
                p.update(closed_forms(el, p["value"], s))
        by_value = {p["value"]: p for p in points}
        interval = [
            interval_verdict(checks[(el, v)], by_value[v])
            for v in check_values[el]
            if (el, v) in checks
        ]
        values = [float(v) for v in jobs[el]]
        out[el] = result_dict(s, el, values, points, interval, chain, wall)
        out[el]["physical_trials"] = len(used)
    if progress is not None:
        progress(1.0)
    return out
