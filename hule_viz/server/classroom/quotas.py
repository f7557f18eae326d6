"""What one student may use: run length, recordings, the recordings folder's size, jobs."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hule_viz.server.classroom.refusal import Refusal

__all__ = ["Allowance", "Quotas", "StudentUse", "folder_bytes"]


def folder_bytes(path: Path) -> int:
    """Bytes of the files directly in ``path`` (0 if it does not exist)."""
    total = 0
    try:
        for f in path.iterdir():
            try:
                if f.is_file():
                    total += f.stat().st_size
            except OSError:
                continue
    except OSError:
        return 0
    return total


@dataclass(frozen=True)
class Quotas:
    """A student's limits (the teacher has none).

    Args:
        run_s: longest run a student may ask for at once (``run``, ``run_for``, ``step``) [s].
        recordings: recordings a student may have open at once.
        recordings_mb: the recordings folder's size beyond which no student may start one [MB].
        jobs: background jobs (Z-width) a student may have queued or running at once.
        workers: worker processes of a student's Z-width sweep.
    """

    run_s: float = 30.0
    recordings: int = 1
    recordings_mb: float = 500.0
    jobs: int = 1
    workers: int = 1

    def check_run(self, duration_s: float) -> None:
        """Refuse a run longer than :attr:`run_s` (403)."""
        if duration_s > self.run_s:
            raise Refusal(
                403,
                f"duration: a student's run is at most {self.run_s:g} s at once (asked "
                f"{duration_s:g} s); the teacher's token has no such limit",
            )

    def check_folder(self, folder: Path) -> None:
        """Refuse a new student recording once the folder holds :attr:`recordings_mb` (409)."""
        used = folder_bytes(folder) / 1e6
        if used >= self.recordings_mb:
            raise Refusal(
                409,
                f"recording: the recordings folder holds {used:.0f} MB, the classroom's limit "
                f"is {self.recordings_mb:g} MB; the teacher can delete old recordings",
            )


@dataclass
class StudentUse:
    """What students use now: open recordings and jobs, by principal key (thread-safe)."""

    recordings: dict[str, set[str]] = field(default_factory=dict)
    jobs: dict[str, set[str]] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, kind: str, key: str, item: str) -> None:
        with self._lock:
            getattr(self, kind).setdefault(key, set()).add(item)

    def drop(self, kind: str, key: str, item: str) -> None:
        with self._lock:
            getattr(self, kind).get(key, set()).discard(item)

    def of(self, kind: str, key: str) -> set[str]:
        with self._lock:
            return set(getattr(self, kind).get(key, set()))

    def owner(self, kind: str, item: str) -> str | None:
        """The key holding ``item`` (None: no student's)."""
        with self._lock:
            for key, items in getattr(self, kind).items():
                if item in items:
                    return str(key)
        return None


@dataclass(frozen=True)
class Allowance:
    """One student's share of the class, as their live page applies it: the recordings they
    see (their own) and their Z-width jobs (at most ``jobs`` at a time, page and API alike).

    Args:
        use: the class's :class:`StudentUse`.
        key: the student's principal key.
        jobs: their jobs at a time (the class's ``Quotas.jobs``).
    """

    use: StudentUse
    key: str
    jobs: int = 1

    def recordings(self) -> set[str]:
        """The ids of the student's recordings."""
        return self.use.of("recordings", self.key)

    def job_refusal(self, jobs: Any) -> str | None:
        """Why the student may not start a job now (None: they may); ``jobs`` the server's
        :class:`~hule_viz.server.jobs.JobManager`."""

        def active(jid: str) -> bool:
            try:
                return bool(jobs.get(jid).active)
            except KeyError:  # forgotten by the manager: done long ago
                return False

        running = sorted(j for j in self.use.of("jobs", self.key) if active(j))
        if len(running) < self.jobs:
            return None
        return f"a student runs {self.jobs} sweep at a time; {running[0]} is still running"

    def job_started(self, job_id: str) -> None:
        """Note the student's new job."""
        self.use.add("jobs", self.key, job_id)
