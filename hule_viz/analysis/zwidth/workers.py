"""How the sweep's worker processes start: forked from a warm template process.

A spawned worker starts a new interpreter and pays its imports (mujoco, pinocchio, numba and
the scipy.linalg that numba's BLAS check imports), numba's load of the compiled kernels and the
pre-contact snapshot of its trial before its first trial, the same in every worker of every
pool (``docs/zwidth.md``, "Speed", has the figures). On Linux the pools are made from a fork
server instead (:mod:`multiprocessing`'s ``forkserver`` start method): one process per program,
started by :func:`start_early` (by the web server at its launch, else by the first pool), that
imports all that, loads the kernels and approaches the wall of the default trial once
(:mod:`._preload`); every worker is then a fork of it, ready in milliseconds, sharing its pages
until it writes them. The template stays single-threaded (it only imports and steps one
session, with one BLAS thread), so forking it is safe, unlike forking a server with its threads.

The template is started with this program's ``hule_viz`` first on its path and without the
current directory (``PYTHONSAFEPATH``), so it runs the same code as the program, whatever the
directory. ``HULE_VIZ_WORKERS=spawn`` (read when the first pool is made), or a platform other
than Linux, keeps spawned workers. Either way a trial's numbers are the same: a worker computes
from the settings it is sent.
"""

from __future__ import annotations

import logging
import multiprocessing
import multiprocessing.context
import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = [
    "NICE_ENV",
    "START_METHOD_ENV",
    "context",
    "lower_priority",
    "start_early",
    "start_method",
    "wait_ready",
]

log = logging.getLogger(__name__)

START_METHOD_ENV = "HULE_VIZ_WORKERS"
"""Environment variable: ``spawn`` for spawned workers, else (default) the fork server."""

NICE_ENV = "HULE_VIZ_TEMPLATE_NICE"
"""Environment variable the template reads at its start: the nice level it lowers itself to."""

_PRELOAD = ["hule_viz.analysis.zwidth._preload"]
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_lock = threading.Lock()
_ctx: multiprocessing.context.BaseContext | None = None
_started = False


def lower_priority(nice: int) -> None:
    """Lower this process's priority to nice level ``nice`` if it runs higher (never raise it:
    that needs privileges); nothing where there are no priorities."""
    try:
        if nice > os.getpriority(os.PRIO_PROCESS, 0):
            os.setpriority(os.PRIO_PROCESS, 0, nice)
    except (AttributeError, OSError):  # pragma: no cover - no priorities here (Windows)
        pass


def start_method() -> str:
    """``forkserver`` (Linux) or ``spawn``: how this process's pools start their workers."""
    if os.environ.get(START_METHOD_ENV, "").strip().lower() == "spawn":
        return "spawn"
    linux = sys.platform.startswith("linux")
    return (
        "forkserver"
        if linux and "forkserver" in multiprocessing.get_all_start_methods()
        else "spawn"
    )


def context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context of the sweep's pools, chosen once per program."""
    global _ctx
    with _lock:
        if _ctx is None:
            ctx = multiprocessing.get_context(start_method())
            if ctx.get_start_method() == "forkserver":
                ctx.set_forkserver_preload(_PRELOAD)
            else:  # one BLAS thread per spawned worker: the machine's cores are the workers
                for var in _THREAD_VARS:
                    os.environ.setdefault(var, "1")
            _ctx = ctx
        return _ctx


def _on_default_path(folder: str) -> bool:
    """Is ``folder`` one of the site-packages a fresh interpreter searches? (Put on
    ``PYTHONPATH`` it would come before the standard library.)"""
    import site

    dirs = [*site.getsitepackages(), site.getusersitepackages()]
    return any(os.path.realpath(d) == os.path.realpath(folder) for d in dirs)


@contextmanager
def _template_env(nice: int) -> Iterator[None]:
    """The environment the template starts with (restored after): this program's package root
    first on the path (unless installed), not the current directory; one BLAS thread; its nice
    level."""
    root = str(Path(__file__).resolve().parents[3])
    old = {k: os.environ.get(k) for k in ("PYTHONPATH", "PYTHONSAFEPATH", NICE_ENV, *_THREAD_VARS)}
    if not _on_default_path(root):  # a source tree; an installed package is found anyway
        path = os.environ.get("PYTHONPATH")
        os.environ["PYTHONPATH"] = root if not path else os.pathsep.join([root, path])
    os.environ["PYTHONSAFEPATH"] = "1"
    os.environ[NICE_ENV] = str(int(nice))
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def start_early(nice: int = 0) -> None:
    """Start the template now unless it runs (it warms up in its own process while this one
    goes on), at nice level ``nice`` (its workers run at that level or lower). Call it from the
    main thread before other threads read the environment; nothing with spawned workers."""
    global _started
    if context().get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    with _lock:
        if _started:
            forkserver.ensure_running()  # started again if it died
            return
        with _template_env(nice):
            forkserver.ensure_running()
        _started = True


def wait_ready(timeout: float = 60.0) -> None:
    """Block until the template has warmed up (a worker forked from it answers): what a
    benchmark waits for to time a pool as the page's first computation sees it."""
    import concurrent.futures as cf

    start_early()
    with cf.ProcessPoolExecutor(1, mp_context=context()) as pool:
        pool.submit(os.getpid).result(timeout=timeout)
