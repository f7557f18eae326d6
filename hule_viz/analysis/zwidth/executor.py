"""Where trials run: this process, or a pool of worker processes (forked from a warm template:
:mod:`.workers`).

An executor takes trials (settings, element, value, k_e, the verdicts needed) and returns a
:class:`concurrent.futures.Future` of the :class:`~.trial.TrialResult`. Each value's search
depends only on its own trials, so the results are identical whatever the executor and the
number of workers. With ``batch`` the trials are queued and run by the lockstep engine
(:mod:`.batched`, :mod:`hule_viz.batch`) when the sweep calls ``flush()``: in this process, the
queued trials as one batch; in a pool, one trial per free worker, the most urgent first (a
search's trial before an interval check, a check before a look-ahead). The engine's fused mode
costs the same CPU per trial at any batch size (``docs/zwidth.md``), so a worker gains nothing
by waiting for a batch to fill and every result comes back as soon as its trial ends.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import logging
import os
import sys
import threading
from typing import Any, Protocol

from .batched import TrialQueue, batch_job, on_done, run_trials
from .settings import ZwidthSettings
from .trial import TrialResult, precontact_session, run_trial, settings_key
from .workers import context as workers_context
from .workers import lower_priority, start_early

__all__ = ["Executor", "LocalExecutor", "trial_job", "warm_job"]


class Executor(Protocol):
    """Runs trials; :meth:`close` cancels what has not started and releases the workers.

    An executor with a true ``prioritized`` attribute also takes ``priority`` (keyword) in
    :meth:`submit`: 0 for a trial a search waits for, 1 an interval check, 2 a look-ahead.
    """

    workers: int

    def submit(
        self, s: ZwidthSettings, element: str, value: float, k_e: float, need: frozenset[str]
    ) -> cf.Future[TrialResult]:
        """A trial of resolved settings ``s`` at ``k_e`` [N/m] for the verdicts ``need``."""
        ...

    def close(self) -> None: ...


def _thread_nice() -> int:
    """Nice level of the calling thread (Linux: threads have their own; else the process's)."""
    try:
        who = threading.get_native_id() if sys.platform.startswith("linux") else 0
        return int(os.getpriority(os.PRIO_PROCESS, who))
    except (AttributeError, OSError):  # no getpriority (Windows)
        return 0


def _worker_init(nice: int = 0) -> None:
    logging.basicConfig(level=logging.WARNING)
    lower_priority(nice)


def trial_job(
    sd: dict[str, Any], element: str, value: float, k_e: float, need: frozenset[str]
) -> TrialResult:
    """One trial from plain data (picklable for any worker process or cluster node)."""
    return run_trial(ZwidthSettings.from_data(sd), element, value, k_e, need)


def warm_job(sd: dict[str, Any]) -> None:
    """A worker's start on settings ``sd`` (plain data): the imports, the compiled kernels and
    the pre-contact snapshot (:func:`.trial.precontact_session`, kept by the process), which
    the worker's first trial pays otherwise."""
    s = ZwidthSettings.from_data(sd)
    if s.model == "hule7" and s.snapshot:
        precontact_session(s)


class LocalExecutor:
    """Trials in this process (workers <= 1) or in a pool of worker processes (:mod:`.workers`).

    batch: queue the trials and run them through the lockstep engine at :meth:`flush` (the
    same results; ``mode``: the engine's mode, ``threads``: MuJoCo threads of its threads
    mode). Trials are handed out by ``priority`` (``submit``), so a worker never idles while a
    search waits.
    """

    prioritized = True
    """``submit`` takes ``priority`` (the sweep's scheduler passes it)."""

    @property
    def lookahead(self) -> int:
        """Look-ahead depth a sweep uses by default here: 1 on a pool (a look-ahead trial only
        takes a worker nothing else wants, and one a search then asks for while it is still
        queued runs at the search's priority), 0 in this process (no worker to spare)."""
        return 1 if self.pool is not None else 0

    def __init__(
        self, workers: int = 1, *, batch: bool = False, threads: int = 1, mode: str = "auto"
    ) -> None:
        self.workers = max(1, int(workers))
        self.batch = batch
        self.threads = max(1, int(threads))
        self.mode = mode  # the lockstep engine's mode (hule_viz.batch.run_sessions)
        self._queue = TrialQueue()
        self._jobs: list[cf.Future[Any]] = []  # jobs handed to the pool, maybe unfinished
        self.pool: cf.ProcessPoolExecutor | None = None
        self._warmed: str | None = None  # settings key of the last :meth:`prepare`
        if self.workers > 1:
            # the workers run no higher than the thread that makes the pool (the page's sweep
            # thread lowers its own) nor than the template they are forked from (docs/zwidth.md)
            start_early()
            self.pool = cf.ProcessPoolExecutor(
                self.workers, mp_context=workers_context(), initializer=_worker_init,
                initargs=(_thread_nice(),),
            )  # fmt: skip

    def prepare(self, s: ZwidthSettings) -> None:
        """Start every free worker on resolved settings ``s`` now (:func:`warm_job`).

        A pool starts its processes on demand: the second worker would only start once a
        second trial can run, and then make its settings' snapshot (0.35 s) before its first
        trial (a spawned one would also pay the imports and the kernels, about a second).
        Nothing happens if the pool was last prepared for the same settings (its processes
        keep the snapshot).
        """
        if self.pool is None:
            return
        key = settings_key(s)
        if key == self._warmed:
            return
        self._warmed = key
        sd = dataclasses.asdict(s)
        busy = sum(1 for j in self._jobs if not j.done())
        for _ in range(self.workers - busy):  # the trials handed out next queue behind them
            self.pool.submit(warm_job, sd)

    def submit(
        self,
        s: ZwidthSettings,
        element: str,
        value: float,
        k_e: float,
        need: frozenset[str],
        priority: float = 0,
    ) -> cf.Future[TrialResult]:
        """A trial; ``priority`` orders the queue of the batch mode (lower: more urgent)."""
        if self.batch:
            return self._queue.add(s, (element, value, k_e, need), priority)
        if self.pool is None:
            fut: cf.Future[TrialResult] = cf.Future()
            try:
                fut.set_result(run_trial(s, element, value, k_e, need))
            except Exception as exc:  # pragma: no cover - surfaced by .result()
                fut.set_exception(exc)
            return fut
        sd = dataclasses.asdict(s)
        return self.pool.submit(trial_job, sd, element, value, k_e, need)

    def flush(self) -> None:
        """Run the queued trials (in this process: all, as one batch) or hand the most urgent
        to the free workers (one trial each)."""
        if self.pool is None:
            self._queue.flush(
                1, _no_pool, lambda s, specs: run_trials(s, specs, self.threads, self.mode)
            )
            return
        self._jobs = [j for j in self._jobs if not j.done()]
        free = self.workers - len(self._jobs)
        for s, spec, fut in self._queue.take(max(0, free)):
            if not fut.set_running_or_notify_cancel():  # running: no longer cancellable
                continue
            sd = dataclasses.asdict(s)
            job = self.pool.submit(batch_job, sd, [spec], self.threads, self.mode)
            job.add_done_callback(functools.partial(on_done, [fut]))
            self._jobs.append(job)

    def close(self) -> None:
        if self.pool is not None:  # trials under way (look-ahead ones) finish in the background
            self.pool.shutdown(wait=False, cancel_futures=True)


def _no_pool(_s: ZwidthSettings, _specs: list[Any]) -> None:
    return None
