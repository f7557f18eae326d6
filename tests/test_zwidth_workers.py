"""The sweep's worker processes: forked from a warm template (docs/zwidth.md, "Speed"), at the
priority of the thread that makes the pool, and spawned where asked."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from hule_viz.analysis.zwidth import (
    MAP_CRITERIA,
    LocalExecutor,
    ZwidthSettings,
    settings_for_session,
    workers,
)
from hule_viz.analysis.zwidth.trial import snapshot_key
from hule_viz.config import SessionConfig

forkserver = pytest.mark.skipif(
    workers.start_method() != "forkserver", reason="no fork server on this platform"
)


def _snapshot_keys() -> list[str]:
    """In a worker: the settings keys of the pre-contact snapshots it holds."""
    from hule_viz.analysis.zwidth import trial

    return list(trial._SNAPSHOTS)


def test_the_start_method_follows_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(workers.START_METHOD_ENV, "spawn")
    assert workers.start_method() == "spawn"
    monkeypatch.delenv(workers.START_METHOD_ENV)
    linux = sys.platform.startswith("linux")
    assert workers.start_method() == ("forkserver" if linux else "spawn")


def test_one_snapshot_serves_the_page_the_command_line_and_the_defaults() -> None:
    """The approach to the wall depends on the trial's configuration, not on the search: the
    page's map (its criterion alone, its session's configuration), ``hule-viz zwidth`` and the
    defaults share the template's snapshot."""
    default = snapshot_key(ZwidthSettings().resolved())
    page = settings_for_session(SessionConfig().validate(), ZwidthSettings(criteria=MAP_CRITERIA))
    cli = settings_for_session(SessionConfig().validate(), ZwidthSettings())
    assert snapshot_key(page.resolved()) == snapshot_key(cli.resolved()) == default
    other = SessionConfig().validate()
    other.t_f = 2.0
    assert snapshot_key(settings_for_session(other, ZwidthSettings()).resolved()) != default


@forkserver
def test_a_forked_worker_starts_warm() -> None:
    """The template approached the default trial's wall: a worker has its snapshot before it
    has run anything (the paper grid's trials, and the page's on its default configuration)."""
    ex = LocalExecutor(2, batch=True)
    try:
        assert ex.pool is not None
        keys = ex.pool.submit(_snapshot_keys).result(timeout=120)
    finally:
        ex.close()
    assert snapshot_key(ZwidthSettings().resolved()) in keys


def _worker_nice(ex: LocalExecutor) -> int:
    assert ex.pool is not None
    job = functools.partial(os.getpriority, os.PRIO_PROCESS, 0)
    return int(ex.pool.submit(job).result(timeout=120))


def test_workers_run_at_the_priority_of_the_thread_that_makes_the_pool() -> None:
    """The page's sweep thread lowers its priority so that the live loop stays on time; the
    workers must follow it whoever forks them (a fork server runs at its own priority, which
    may itself be lowered: a server starts it at the sweeps' level)."""
    ex = LocalExecutor(2, batch=True)
    try:
        floor = _worker_nice(ex)  # this thread's, or the template's if that is lower
    finally:
        ex.close()
    want = max(floor, os.getpriority(os.PRIO_PROCESS, 0)) + 3
    if want > 19:  # pragma: no cover - a test run at nice 17 or more
        pytest.skip("no lower priority left to ask for")
    out: dict[str, int] = {}

    def make() -> None:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), want)
        ex = LocalExecutor(2, batch=True)
        try:
            out["nice"] = _worker_nice(ex)
        finally:
            ex.close()

    t = threading.Thread(target=make)
    t.start()
    t.join()
    assert out["nice"] == want


@forkserver
@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads /proc")
def test_the_template_stays_single_threaded() -> None:
    """A fork copies only the forking thread: a lock another thread of the template held at that
    moment would stay locked in the worker forever. Its warm-up must start no thread."""
    from multiprocessing import forkserver as fs

    workers.wait_ready()
    pid = getattr(getattr(fs, "_forkserver", None), "_forkserver_pid", None)
    if pid is None:  # pragma: no cover - another Python's internals
        pytest.skip("this Python does not expose the fork server's process")
    with open(f"/proc/{pid}/status") as f:
        threads = next(int(line.split()[1]) for line in f if line.startswith("Threads:"))
    assert threads == 1


SCRIPT = """
import sys
import hule_viz
from hule_viz.analysis.zwidth import LocalExecutor


def where():
    return sys.modules["hule_viz"].__file__


if __name__ == "__main__":
    ex = LocalExecutor(2, batch=True)
    try:
        print(hule_viz.__file__)
        print(ex.pool.submit(where).result(timeout=120))
    finally:
        ex.close()
"""


@forkserver
def test_the_template_runs_this_programs_code_whatever_the_directory(tmp_path: Path) -> None:
    """Run from a folder that holds another ``hule_viz`` (an old checkout), the workers must
    still run this program's code: the template must not put the current folder on its path."""
    other = tmp_path / "elsewhere" / "hule_viz"
    other.mkdir(parents=True)
    (other / "__init__.py").write_text("OTHER = True\n")
    script = tmp_path / "script" / "run.py"
    script.parent.mkdir()
    script.write_text(SCRIPT)
    out = subprocess.run(
        [sys.executable, str(script)], cwd=other.parent, capture_output=True, text=True,
        timeout=300, check=True,
    )  # fmt: skip
    mine, theirs = out.stdout.split()
    assert theirs == mine and "elsewhere" not in theirs
