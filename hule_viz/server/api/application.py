"""The FastAPI app of the HTTP API: its shared state, error handlers and routers.

Endpoints (parameter names as on the command line)::

    GET    /api/health
    GET    /api/sessions                       the sessions; the live page's one is "live"
    POST   /api/sessions                       create a headless session -> {"id": ...}
    GET    /api/sessions/{id}                  state: sim time, diverged, passive, ...
    DELETE /api/sessions/{id}                  free a headless session
    GET    /api/sessions/{id}/params           the live parameters
    PATCH  /api/sessions/{id}/params           change any subset of them
    POST   /api/sessions/{id}/run              {"duration": s}: advance (headless: in a worker)
    POST   /api/sessions/{id}/reset            back to the scenario's start
    GET    /api/sessions/{id}/trace            ?format=json|csv&decimate=N&seconds=S&channels=..
    POST   /api/sessions/{id}/recording        start recording (the session is reset)
    DELETE /api/sessions/{id}/recording        stop; the recording's id
    POST   /api/zwidth                         start a Z-width sweep -> {"job": ...}
    GET    /api/zwidth, /api/zwidth/{job}      progress and result
    GET    /api/jobs, /api/jobs/{job}          every background job; partial results while running
    POST   /api/jobs/{job}/cancel              stop a job
    GET    /api/recordings                     finished recordings
    GET    /api/recordings/{id}                download (a ZIP archive, see hule_viz.recording)
    GET    /api/recordings/{id}/header         its header (JSON)

Classroom (``hule-viz serve --classroom``)::

    POST   /api/classroom/join                 {"code", "name"} -> {"token", "session"} (open)
    GET    /api/classroom/me                   who this token is
    GET    /api/classroom                      join code, URLs, QR code (teacher)
    GET    /api/classroom/students             the dashboard's rows (teacher)
    GET    /api/classroom/projector            the session on the projector
    PUT    /api/classroom/projector            choose it (teacher)
    POST   /api/classroom/push                 a preset or lesson step to one or all (teacher)
    POST   /api/classroom/reset                reset one or all (teacher)
    POST   /api/classroom/lock                 lock or unlock students' controls (teacher)
    DELETE /api/classroom/sandboxes/{id}       free a sandbox (teacher)
    GET    /api/classroom/audit                the audit log's last events (teacher)

Every request passes the gate first (:mod:`hule_viz.server.classroom.guard`): a ``Host`` that
is not one of the server's names is 400, a state-changing request from another site 403, a
body over 64 KiB 413, in classroom mode too many requests from one token or address 429
(``Retry-After``; loopback use has no rate limit). In
classroom mode every route but ``/api/health`` and the join needs a token (``Authorization:
Bearer``): 401 missing, 403 the wrong role.

Input is checked before anything runs: NaN, infinities, out-of-range, wrong types, missing and
unknown fields are answered 422 with the parameter named (``message`` says it in one line;
``detail`` lists each error with its location). JSON has no infinity: ``gamma`` takes the
string ``"inf"`` for "adaptation frozen", and every non-finite number in a response is the
string ``"inf"``, ``"-inf"`` or ``"nan"``. Unknown ids are 404, busy or conflicting states 409,
a live page that is not running 503.

The server binds 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any, Literal

from fastapi import FastAPI

from hule_viz import __version__
from hule_viz.analysis.zwidth import run_zwidth
from hule_viz.config import SessionConfig
from hule_viz.recording import DEFAULT_DIR
from hule_viz.server.api import (
    pages,
    routes_classroom,
    routes_jobs,
    routes_recordings,
    routes_sessions,
)
from hule_viz.server.api.adapter import LiveHandle, Sessions
from hule_viz.server.api.context import ApiContext
from hule_viz.server.api.errors import ERROR_RESPONSES, install_handlers
from hule_viz.server.classroom.guard import ApiGuard
from hule_viz.server.classroom.hosts import HostPolicy
from hule_viz.server.classroom.limits import BODY_LIMIT, RateLimiter
from hule_viz.server.jobs import JobManager, SessionPool

__all__ = ["CLASSROOM_READ_RATE", "CLASSROOM_WRITE_RATE", "create_app"]

#: Classroom mode's rate limits per token or address: (requests per second, burst).
CLASSROOM_WRITE_RATE: tuple[float, int] = (20.0, 40)
CLASSROOM_READ_RATE: tuple[float, int] = (200.0, 400)


def _methods_of(app: FastAPI) -> Callable[[str], list[str]]:
    """``methods_of(path)``: every method the app's routes answer at ``path`` (from its OpenAPI
    paths, read once at the first call)."""
    import re

    table: list[tuple[re.Pattern[str], list[str]]] = []

    def methods_of(path: str) -> list[str]:
        if not table:
            for templ, ops in app.openapi()["paths"].items():
                rx = re.sub(r"\\{[^}]+\\}", "[^/]+", re.escape(templ))
                table.append((re.compile(f"^{rx}$"), sorted(m.upper() for m in ops)))
        found: set[str] = set()
        for rx, methods in table:
            if rx.match(path):
                found.update(methods)
        return sorted(found)

    return methods_of


def create_app(
    runtime: Any = None,
    *,
    recordings_dir: str | Path = DEFAULT_DIR,
    max_sessions: int = 16,
    workers: int = 2,
    trace_rows: int = 200_000,
    zwidth: Callable[..., dict[str, Any]] | None = None,
    jobs: JobManager | None = None,
    base: SessionConfig | None = None,
    clients: Any = None,
    room: Any = None,
    hosts: HostPolicy | None = None,
    write_rate: tuple[float, int] | Literal["auto"] | None = "auto",
    read_rate: tuple[float, int] | Literal["auto"] | None = "auto",
    body_limit: int = BODY_LIMIT,
) -> FastAPI:
    """The FastAPI app.

    Args:
        runtime: the live page's LiveRuntime, listed as session "live" (None: headless only).
        recordings_dir: where recordings are written and listed.
        max_sessions: headless sessions kept at once (least recently used idle one evicted).
        workers: threads that run headless sessions in parallel.
        trace_rows: trace rows each headless session keeps (a rolling window).
        zwidth: the sweep function (default: :func:`hule_viz.analysis.zwidth.run_zwidth`).
        jobs: the job manager (default: a new one, shut down with the app; one handed in is
            shared, e.g. with the live page, and its owner shuts it down).
        base: the configuration new headless sessions start from (default: the defaults;
            ``hule-viz api --plant ...`` sets its plant); a body's parameters apply on top.
        clients: the per-client sandboxes (:class:`hule_viz.server.clients.ClientSessions`),
            listed as live sessions ``live-1``, ``live-2``, ... (``hule-viz serve --per-client``).
        room: the classroom (:class:`hule_viz.server.classroom.Classroom`): tokens and roles
            on every route (None: no tokens, for loopback use).
        hosts: the server's own names (default: the loopback names).
        write_rate: (requests per second, burst) of state-changing requests per token or
            address (None: no limit; "auto": 20/s in bursts of 40 in classroom mode, no limit
            for loopback use, where a script's sweep must not be throttled).
        read_rate: the same for the other requests ("auto": 200/s in bursts of 400 in
            classroom mode, no limit otherwise).
        body_limit: largest request body [bytes] (413 beyond).
    """
    if write_rate == "auto":
        write_rate = CLASSROOM_WRITE_RATE if room is not None else None
    if read_rate == "auto":
        read_rate = CLASSROOM_READ_RATE if room is not None else None
    pool = SessionPool(max_sessions=max_sessions, workers=workers, trace_rows=trace_rows)
    own_jobs = jobs is None
    manager = JobManager(workers=1) if jobs is None else jobs
    sessions = Sessions(pool, [LiveHandle(runtime)] if runtime is not None else [], clients)
    ctx = ApiContext(
        sessions=sessions,
        jobs=manager,
        recordings_dir=Path(recordings_dir),
        zwidth=run_zwidth if zwidth is None else zwidth,
        max_sessions=max_sessions,
        base=(base or SessionConfig()).validate(),
        room=room,
    )

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        yield
        await asyncio.to_thread(sessions.close)
        if own_jobs:
            manager.shutdown()

    app = FastAPI(
        title="hule_viz",
        version=__version__,
        description=(__doc__ or "").split("\n\n", 1)[1].replace("::", ":"),
        lifespan=lifespan,
        responses=ERROR_RESPONSES,
    )
    app.state.ctx = ctx
    install_handlers(app)
    for module in (routes_sessions, routes_recordings, routes_jobs, routes_classroom, pages):
        app.include_router(module.router)
    app.add_middleware(
        ApiGuard,
        methods_of=_methods_of(app),
        hosts=hosts or HostPolicy.for_bind("127.0.0.1"),
        room=room,
        writes=RateLimiter(*write_rate) if write_rate else None,
        reads=RateLimiter(*read_rate) if read_rate else None,
        body_limit=body_limit,
    )
    return app
