"""How the sweep's worker processes start: forked from a warm template process.

A spawned worker starts a new interpreter and pays its imports (mujoco, pinocchio, numba and
the scipy.linalg that numba's BLAS check imports), numba's load of the compiled kernels and the
pre-contact snapshot of the trial before its first trial: 1.3-1.9 s on the 2-core test machine,
the same in every worker of every pool. On Linux the pools are made from a fork server instead
(:mod:`multiprocessing`'s ``forkserver`` start method): one process, started once per program
(:func:`start_early`, as soon as a command or the server knows it will sweep), imports all that,
loads the kernels and approaches the wall of the default trial once
(:mod:`._preload`); every worker is then a fork of it, ready in milliseconds, sharing its pages
until it writes them. The template stays single-threaded (it only imports and steps one
session), so forking it is safe, unlike forking a server with its threads.

``HULE_VIZ_WORKERS=spawn`` (or a platform without ``forkserver``) keeps spawned workers. Either
way a trial's numbers are the same: a worker computes from the settings it is sent.
"""

from __future__ import annotations

import logging
import multiprocessing
import multiprocessing.context
import os
import threading

__all__ = ["START_METHOD_ENV", "context", "start_early", "start_method", "wait_ready"]

log = logging.getLogger(__name__)

START_METHOD_ENV = "HULE_VIZ_WORKERS"
"""Environment variable: ``spawn`` for spawned workers, else (default) the fork server."""

_PRELOAD = ["hule_viz.analysis.zwidth._preload"]
_lock = threading.Lock()
_ctx: multiprocessing.context.BaseContext | None = None


def start_method() -> str:
    """``forkserver`` or ``spawn``: how this process's pools start their workers."""
    if os.environ.get(START_METHOD_ENV, "").strip().lower() == "spawn":
        return "spawn"
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def single_thread_env() -> None:
    """One BLAS / OpenMP thread per worker (the machine's cores are the workers); set before
    the template starts, which every worker inherits it from."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context of the sweep's pools (its fork server preloaded)."""
    global _ctx
    with _lock:
        if _ctx is None:
            single_thread_env()
            ctx = multiprocessing.get_context(start_method())
            if ctx.get_start_method() == "forkserver":
                ctx.set_forkserver_preload(_PRELOAD)
            _ctx = ctx
        return _ctx


def wait_ready(timeout: float = 60.0) -> None:
    """Block until the fork server has warmed up (a worker forked from it answers): what a
    benchmark waits for to time a pool as the page's first computation sees it."""
    import concurrent.futures as cf

    start_early()
    with cf.ProcessPoolExecutor(1, mp_context=context()) as pool:
        pool.submit(os.getpid).result(timeout=timeout)


def start_early() -> None:
    """Start the fork server now (it warms up in its own process while this one goes on), so
    that the first pool's workers are ready when it is made. Nothing with spawned workers."""
    ctx = context()
    if ctx.get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    try:
        forkserver.ensure_running()
    except OSError as exc:  # pragma: no cover - a pool made later reports it
        log.warning("the Z-width workers' fork server did not start: %s", exc)
