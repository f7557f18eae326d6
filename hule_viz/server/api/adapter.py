"""The sessions as the HTTP API sees them: one protocol, a headless and a live implementation.

Routes never ask which kind of session they hold. :class:`ApiSession` is what a route calls:
the asynchronous face of :class:`hule_viz.commands.SessionProtocol`, which both kinds
implement. :class:`HeadlessHandle` applies each command with
:meth:`hule_viz.session.Session.apply` (or the recorder's ``apply`` while recorded) under the
session's lock in a worker thread (see :mod:`hule_viz.server.jobs`); :class:`LiveHandle`
hands it to :meth:`hule_viz.server.runtime.LiveRuntime.submit_command` and waits for the loop
to apply it. :class:`Sessions` finds either by id.
"""

from __future__ import annotations

import asyncio
import contextlib
import copy
import logging
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hule_viz.commands import Command, RunFor, SetOptions, Step, command_kind
from hule_viz.config import SessionConfig, apply_params
from hule_viz.errors import HuleVizError
from hule_viz.jsonable import to_json
from hule_viz.recording import Recorder, RecordingError
from hule_viz.server.api.errors import ApiError, not_found
from hule_viz.server.api.schemas import LIVE_TIMEOUT_S, MAX_RUN_S
from hule_viz.server.api.traces import check_size, select
from hule_viz.server.jobs import HeadlessSession, SessionPool
from hule_viz.server.runtime import RuntimeStoppedError

__all__ = ["LIVE_ID", "ApiSession", "HeadlessHandle", "LiveHandle", "Sessions", "session_info"]

log = logging.getLogger(__name__)

LIVE_ID = "live"
"""Id of the live page's shared session."""

_NUMBERS = ("t", "t_end", "E_c", "E_min", "eps", "f_c")


def session_info(
    sid: str,
    kind: str,
    status: dict[str, Any],
    *,
    busy: bool = False,
    recording: str | None = None,
) -> dict[str, Any]:
    """The :class:`~hule_viz.server.api.schemas.SessionInfo` of a session from its status
    (:func:`hule_viz.session.session_status`, with the live runtime's keys for a live one)."""
    return {
        "id": sid,
        "kind": kind,
        **{k: to_json(status.get(k, 0.0)) for k in _NUMBERS},
        "diverged": bool(status.get("diverged", False)),
        "reason": str(status.get("reason", "")),
        "passive": bool(status.get("passive", True)),
        "passive_measured": status.get("passive_measured"),
        **{k: to_json(status[k]) for k in ("E_meas", "E_meas_min", "eps_meas") if k in status},
        "safety_cut": to_json(status.get("safety_cut")),
        "light": status.get("light"),
        "in_contact": bool(status.get("in_contact", False)),
        "busy": busy,
        "trace_rows": status.get("trace_rows"),
        "recording": recording,
        "paused": status.get("paused"),
        "realtime_factor": _finite_or_none(status.get("realtime_factor")),
        "lateness_p99_ms": _finite_or_none(status.get("lateness_p99_ms")),
        "model": status.get("model"),
        "params": to_json(status.get("params", {})),
        "device": to_json(status.get("device")),
    }


class ApiSession(Protocol):
    """What a route does with a session, whichever kind it is."""

    @property
    def id(self) -> str: ...

    def info(self) -> dict[str, Any]:
        """State as a :class:`~hule_viz.server.api.schemas.SessionInfo` dict (no waiting)."""
        ...

    async def params(self) -> dict[str, Any]:
        """The live parameters (JSON-ready)."""
        ...

    async def apply(self, cmd: Command) -> dict[str, Any]:
        """Apply one command (:mod:`hule_viz.commands`), recorded if the session is recorded.

        Returns the command's result (JSON-ready); a headless session adds the run summary
        (as ``hule-viz run --json``) under ``"summary"`` to the result of Step and RunFor.
        """
        ...

    async def config(self) -> SessionConfig:
        """The session's configuration now (its start configuration with every change since)."""
        ...

    async def trace(
        self, seconds: float | None, decimate: int, channels: str | None
    ) -> tuple[list[str], np.ndarray]:
        """The trace rows kept (the last ``seconds`` [s]), every ``decimate``-th, ``channels``."""
        ...

    async def start_recording(self, rec: Recorder, target: Path) -> Path:
        """Start recording to ``target`` (the session is reset); the file's path."""
        ...

    async def stop_recording(self) -> Path:
        """Finish the recording; the file's path."""
        ...

    async def delete(self) -> None:
        """Free the session (refused for a live one)."""
        ...


def _finite_or_none(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


# ---------------------------------------------------------------------------- headless
class HeadlessHandle:
    """A pooled headless session; every operation runs under its lock in a worker thread."""

    def __init__(self, pool: SessionPool, hs: HeadlessSession) -> None:
        self.pool = pool
        self.hs = hs

    @property
    def id(self) -> str:
        return self.hs.id

    async def _locked(
        self, fn: Callable[[HeadlessSession], Any], what: str, long: bool = False
    ) -> Any:
        pool, hs = self.pool, self.hs
        try:
            if long:  # runs: on the pool's workers, so that they run in parallel
                fut = pool.executor.submit(pool.locked, hs, fn, what=what, timeout=5.0)
                return await asyncio.wrap_future(fut)
            return await asyncio.to_thread(pool.locked, hs, fn, what=what, timeout=30.0)
        except HuleVizError:  # the tool's own refusals keep their status (422, 409, ...)
            raise
        except Exception as exc:  # a failure inside the session: report it, do not hide it
            log.exception("session %s: %s failed", hs.id, what)
            raise ApiError(
                422, f"{what}: the session could not apply this ({type(exc).__name__}: {exc})"
            ) from exc

    def info(self) -> dict[str, Any]:
        hs = self.hs
        st = hs.status
        return session_info(
            hs.id, "headless", st, busy=bool(hs.busy), recording=st.get("recording")
        )

    async def params(self) -> dict[str, Any]:
        return dict(to_json(await self._locked(lambda h: h.session.params(), "params")))

    async def apply(self, cmd: Command) -> dict[str, Any]:
        trace_rows = self.pool.trace_rows

        def run(h: HeadlessSession) -> dict[str, Any]:
            s = h.session
            rec = h.recorder if h.recorder is not None and h.recorder.active else None
            try:
                result = dict(rec.apply(cmd, source="api") if rec else s.apply(cmd))
            except HuleVizError:
                raise
            except Exception as exc:
                if not isinstance(cmd, (Step, RunFor)):
                    raise
                # a numerical failure the session did not catch: it diverged
                log.warning("session %s failed in a step: %s", h.id, exc)
                s.diverge(f"{type(exc).__name__}: {exc}")
                result = {"t": float(s.plant.time), "diverged": True}
            if isinstance(cmd, SetOptions) and cmd.rebuilds():
                s.trace.max_rows = trace_rows  # a rebuilt session has a new trace
            if isinstance(cmd, (Step, RunFor)):
                result["summary"] = s.summary() if len(s.trace) else None
            return result

        what = command_kind(cmd)
        result = await self._locked(run, what, long=isinstance(cmd, (Step, RunFor)))
        return dict(to_json(result))

    async def config(self) -> SessionConfig:
        cfg: SessionConfig = await self._locked(lambda h: copy.deepcopy(h.session.cfg), "config")
        return cfg

    async def trace(
        self, seconds: float | None, decimate: int, channels: str | None
    ) -> tuple[list[str], np.ndarray]:
        def read(h: HeadlessSession) -> tuple[list[str], np.ndarray]:
            tr = h.session.trace
            cols = list(tr.columns)
            sel = select(cols, channels)
            table = tr.table()
            n = len(table)
            lo = 0
            if seconds is not None:
                lo = max(0, n - math.ceil(seconds / h.session.cfg.plant.T))
            check_size(n - lo, len(sel or cols), decimate)
            # the newest row is always kept, as in the live trace
            lo += (n - 1 - lo) % decimate if n > lo else 0
            block = table[lo::decimate]
            if sel is not None:
                return [cols[i] for i in sel], block[:, sel]
            return cols, block.copy()

        result: tuple[list[str], np.ndarray] = await self._locked(read, "trace")
        return result

    async def start_recording(self, rec: Recorder, target: Path) -> Path:
        def start(h: HeadlessSession) -> Path:
            if h.recorder is not None and h.recorder.active:
                raise ApiError(409, f"session {h.id} is being recorded to {h.recorder.path}")
            p = rec.start(target, h.session, source="api")
            h.recorder = rec
            return p

        path: Path = await self._locked(start, "recording")
        return path

    async def stop_recording(self) -> Path:
        def stop(h: HeadlessSession) -> Path:
            if h.recorder is None or not h.recorder.active:
                raise ApiError(409, f"session {h.id} is not being recorded")
            return h.recorder.stop()

        path: Path = await self._locked(stop, "recording")
        return path

    async def delete(self) -> None:
        pool = self.pool

        def drop(h: HeadlessSession) -> None:
            if h.recorder is not None and h.recorder.active:
                h.recorder.stop()
            with contextlib.suppress(KeyError):
                pool.remove(h.id)

        await self._locked(drop, "delete")


# ---------------------------------------------------------------------------- live
class LiveHandle:
    """The live page's runtime seen as a session (commands go through its queue).

    Args:
        runtime: the :class:`~hule_viz.server.runtime.LiveRuntime`.
        sid: its id in ``/api/sessions``.
    """

    def __init__(self, runtime: Any, sid: str = LIVE_ID) -> None:
        self.rt = runtime
        self._id = sid
        self.recorder: Recorder | None = None

    @property
    def id(self) -> str:
        return self._id

    def _params(self) -> dict[str, Any]:
        return dict(self.rt.params())  # as last published

    async def _command(self, cmd: Command, timeout: float) -> Any:
        if not self.rt.running:
            raise ApiError(503, "the live session is not running")
        kind = command_kind(cmd)
        fut = self.rt.submit_command(cmd)
        seen: dict[str, Any] = {}
        # the state published before the command took effect (read when its result arrives)
        fut.add_done_callback(lambda _: seen.setdefault("state", self.rt.published))
        try:
            result = await asyncio.wait_for(asyncio.wrap_future(fut), timeout)
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 1.0
            while self.rt.published is seen.get("state") and loop.time() < deadline:
                await asyncio.sleep(0.001)  # answer with the state that includes the command
            return result
        except TimeoutError as exc:
            raise ApiError(
                503, f"the live session did not apply '{kind}' within {timeout:g} s"
            ) from exc
        except RuntimeStoppedError as exc:
            raise ApiError(503, f"the live session stopped: {exc}") from exc

    def info(self) -> dict[str, Any]:
        rec = self.recorder
        path = str(rec.path) if rec is not None and rec.active else None
        return session_info(self.id, "live", self.rt.state(), recording=path)

    async def params(self) -> dict[str, Any]:
        return dict(to_json(self._params()))

    async def apply(self, cmd: Command) -> dict[str, Any]:
        timeout = LIVE_TIMEOUT_S
        if isinstance(cmd, RunFor):
            timeout += 20.0 * cmd.duration
        elif isinstance(cmd, Step):
            timeout += 20.0 * cmd.n * float(self.rt.T)
        result = await self._command(cmd, timeout)
        return dict(to_json(result)) if isinstance(result, dict) else {}

    async def config(self) -> SessionConfig:
        # in a process runtime the session object here is the one at start: what changed since
        # is in the published state (live parameters, plant)
        st = self.rt.published
        cfg = apply_params(self.rt.session.cfg, dict(st["params"]))
        return apply_params(cfg, {"plant": st["plant"], "plant_set": dict(st["plant_set"])})

    async def trace(
        self, seconds: float | None, decimate: int, channels: str | None
    ) -> tuple[list[str], np.ndarray]:
        # the live window is a ring of about a minute: always small enough
        window = MAX_RUN_S if seconds is None else seconds
        columns, data = await asyncio.to_thread(self.rt.trace_window, window, decimate)
        columns = list(columns)
        arr = np.asarray(data, dtype=float)
        idx = select(columns, channels)
        if idx is not None:
            arr = arr[:, idx]
            columns = [columns[i] for i in idx]
        return columns, arr

    async def start_recording(self, rec: Recorder, target: Path) -> Path:
        if self.recorder is not None and self.recorder.active:
            raise ApiError(409, f"the live session is being recorded to {self.recorder.path}")
        path: Path = await asyncio.to_thread(rec.start, target, self.rt, source="api")
        self.recorder = rec
        return path

    async def stop_recording(self) -> Path:
        rec = self.recorder
        if rec is None or not rec.active:
            raise ApiError(409, "the live session is not being recorded")
        path: Path = await asyncio.to_thread(rec.stop)
        return path

    async def delete(self) -> None:
        raise ApiError(409, "the live session cannot be deleted")

    def close(self) -> None:
        """Finish an open recording (at shutdown)."""
        if self.recorder is not None and self.recorder.active:
            with contextlib.suppress(RecordingError):
                self.recorder.stop()


# ---------------------------------------------------------------------------- by id
class Sessions:
    """Every session the API serves: the live ones (fixed ids; with per-client sandboxes, one
    per browser, ``live-1``, ``live-2``, ...) and the pooled headless ones.

    Args:
        pool: the headless sessions.
        live: the shared live session's handle(s).
        clients: a :class:`hule_viz.server.clients.ClientSessions` (per-client mode), whose
            ``runtimes()`` are listed as live sessions while their browsers hold them.
    """

    def __init__(
        self, pool: SessionPool, live: list[LiveHandle] | None = None, clients: Any = None
    ) -> None:
        self.pool = pool
        self.live: dict[str, LiveHandle] = {h.id: h for h in live or []}
        self.clients = clients
        self._client_handles: dict[str, LiveHandle] = {}

    def _sandboxes(self) -> dict[str, LiveHandle]:
        """Handles of the per-client sessions that exist now (one handle per runtime)."""
        if self.clients is None:
            return {}
        runtimes = self.clients.runtimes()
        handles = self._client_handles
        for sid in [s for s, h in handles.items() if runtimes.get(s) is not h.rt]:
            del handles[sid]  # freed (or replaced) since it was last listed
        for sid, rt in runtimes.items():
            if sid not in handles:
                handles[sid] = LiveHandle(rt, sid)
        return dict(handles)

    def get(self, sid: str) -> ApiSession:
        """The session ``sid``; :class:`~hule_viz.server.api.errors.NotFound` lists the ids."""
        handle = self.live.get(sid) or self._sandboxes().get(sid)
        if handle is not None:
            return handle
        try:
            return HeadlessHandle(self.pool, self.pool.get(sid))
        except KeyError:
            raise not_found("session", sid, self.ids()) from None

    def ids(self) -> list[str]:
        return [*self.live, *self._sandboxes(), *(h.id for h in self.pool.list())]

    def all(self) -> list[ApiSession]:
        return [
            *self.live.values(),
            *self._sandboxes().values(),
            *(HeadlessHandle(self.pool, h) for h in self.pool.list()),
        ]

    def __len__(self) -> int:
        return len(self.live) + len(self._sandboxes()) + len(self.pool)

    def close(self) -> None:
        """Finish open recordings and stop the headless workers."""
        for handle in self.live.values():
            handle.close()
        self.pool.shutdown()
