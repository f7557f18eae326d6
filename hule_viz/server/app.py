"""``hule-viz serve`` / ``python app.py``: the live page (Viser) and the HTTP API in one process.

:class:`ServeApp` wires the pieces: one live :class:`~hule_viz.session.Session` (the defaults:
start pose, wall in front of the hand, the paper's gains, VDC, m_d = 0.14 kg), its
:class:`~hule_viz.server.runtime.LiveRuntime`, a Viser server with the
:class:`~hule_viz.server.viewer.LiveViewer` page, the FastAPI app of
:mod:`hule_viz.server.api` under uvicorn in a thread on the API port, and one
:class:`~hule_viz.server.jobs.JobManager` that the page and the API share (a Z-width map
started on the page is listed by ``GET /api/jobs``). :meth:`ServeApp.stop` stops all of them
and frees both ports.

In every mode both servers check the ``Host`` header against the server's own names, the
``Origin`` of state-changing requests and websockets, cap request bodies and rate-limit, and
Viser's share tunnel is refused (:mod:`hule_viz.server.classroom`). Binding beyond loopback
needs ``classroom=True`` (a join code, tokens and roles on every route; per-client sandboxes):
without it the server refuses to start and says so.
"""

from __future__ import annotations

import contextlib
import copy
import logging
import sys
import threading
from collections.abc import Callable
from typing import Any

from hule_viz.errors import ParamError
from hule_viz.server.api import ApiServer, create_app
from hule_viz.server.classroom.hosts import HostPolicy, is_loopback, lan_addresses
from hule_viz.server.classroom.viser_guard import ViserGuard, guarded_viser
from hule_viz.server.jobs import JobManager

__all__ = ["ServeApp"]

log = logging.getLogger(__name__)


class ServeApp:
    """The live page and the API around one real-time session.

    Args:
        host: address both servers bind (127.0.0.1 unless asked otherwise).
        port: Viser page port (Viser takes the next free one if it is taken).
        api_port: HTTP API port; 0 or None = no API.
        session: the session to serve (default: the configuration defaults: start pose, wall in
            front of the hand, the paper's gains, VDC, m_d = 0.14 kg).
        api_factory: ``factory(runtime) -> ASGI app``; default:
            :func:`hule_viz.server.api.create_app` with the shared job manager.
        realtime: step against the wall clock (False: as fast as possible, for tests).
        start_paused: start paused instead of playing.
        viewer_kw: extra keyword arguments for :class:`LiveViewer`.
        runtime_kw: extra keyword arguments for :class:`LiveRuntime` (``process``,
            ``rt_priority``, ...).
        per_client: a sandbox per browser (:class:`hule_viz.server.clients.ClientSessions`):
            each gets its own live session and real-time loop on a copy of ``session``'s
            configuration, instead of all sharing one.
        max_clients: most sandboxes at once (per-client mode; 1-64).
        grace_s: how long a sandbox outlives its browser [s] (per-client mode).
        classroom: a class on the LAN (:class:`hule_viz.server.classroom.Classroom`): per-client
            sandboxes, a join code, the teacher's, students' and projector's tokens; required
            to bind beyond loopback.
        room: the classroom to serve (default: a new one, with ``classroom``).
        allow_hosts: more names the servers answer to (a reverse proxy's).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        api_port: int | None = 8000,
        *,
        session: Any = None,
        api_factory: Callable[[Any], Any] | None = None,
        realtime: bool = True,
        start_paused: bool = False,
        viewer_kw: dict[str, Any] | None = None,
        runtime_kw: dict[str, Any] | None = None,
        per_client: bool = False,
        max_clients: int = 4,
        grace_s: float = 30.0,
        classroom: bool = False,
        room: Any = None,
        allow_hosts: tuple[str, ...] = (),
    ) -> None:
        self.host = host
        self.port = port
        self.api_port = api_port
        self._session = session
        self._api_factory = api_factory
        self.realtime = realtime
        self.start_paused = start_paused
        self.viewer_kw = viewer_kw or {}
        self.runtime_kw = runtime_kw or {}
        self.runtime: Any = None
        self.server: Any = None
        self.viewer: Any = None
        self.api: ApiServer | None = None
        self.per_client = per_client
        self.max_clients = max_clients
        self.grace_s = grace_s
        self.clients: Any = None
        """The per-client sandboxes (per-client mode), else None."""
        self.jobs = JobManager(workers=1)
        """The job manager of the page and the API (Z-width maps)."""
        self._stopped = threading.Event()
        self.classroom = bool(classroom or room is not None)
        if self.classroom:
            from hule_viz.server.classroom import Classroom

            self.room = room if room is not None else Classroom()
            self.per_client = True
        else:
            self.room = None
        self.hosts = HostPolicy.for_bind(host, tuple(allow_hosts))
        self.guard = ViserGuard(self.hosts, self.room)
        """The live page's gate (Host, Origin, the page's token, the share tunnel refused)."""

    def check_bind(self) -> None:
        """Refuse a bind beyond loopback without the classroom's tokens (ParamError "host")."""
        if not is_loopback(self.host) and not self.classroom:
            raise ParamError(
                "host",
                f"{self.host!r} would expose the page and the API to the network without any "
                "token: add --classroom (a join code, tokens and roles for every route), or "
                "keep the default --host 127.0.0.1",
            )
        if self.classroom and not self.api_port:
            raise ParamError("api_port", "classroom mode needs the API (its join page and "
                             "dashboard): give --api-port a port, not 0")  # fmt: skip

    @property
    def lan_urls(self) -> list[str]:
        """The page's addresses on the room's network (empty on a loopback bind)."""
        if is_loopback(self.host):
            return []
        port = self.server.get_port() if self.server else self.port
        hosts = lan_addresses() if self.host in ("0.0.0.0", "::", "") else [self.host]
        return [f"http://{f'[{h}]' if ':' in h else h}:{port}" for h in hosts]

    @property
    def url(self) -> str:
        """The page's address."""
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.server.get_port() if self.server else self.port}"

    @property
    def api_url(self) -> str | None:
        """The API's address (None without an API)."""
        if self.api is None:
            return None
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.api.port}"

    def start(self) -> ServeApp:
        """Build the session, start the runtime, the page and the API."""
        self.check_bind()
        if self.per_client:
            return self._start_per_client()

        from hule_viz.config import SessionConfig
        from hule_viz.server.runtime import LiveRuntime
        from hule_viz.server.viewer import LiveViewer
        from hule_viz.session import Session

        session = self._session
        if session is None:
            session = Session(SessionConfig().validate(), live=True)
        kw: dict[str, Any] = {"loop_scenario": True, **self.runtime_kw}
        self.runtime = LiveRuntime(
            session, realtime=self.realtime, start_paused=self.start_paused, **kw
        )
        try:
            # the runtime first: in process mode it forks, best before any server thread exists
            self.runtime.start()
            self._warm_sweep_workers()
            self.server = self._viser()
            viewer_kw = {"jobs": self.jobs, **self.viewer_kw}
            self.viewer = LiveViewer(self.runtime, self.server, **viewer_kw)
            self._start_api(self.runtime)
            self.viewer.start()
        except BaseException:
            self.stop()
            raise
        log.info("page at %s, API at %s", self.url, self.api_url)
        return self

    def _start_per_client(self) -> ServeApp:
        """Per-client mode: no shared session; a sandbox per browser, listed by the API."""
        from hule_viz.config import SessionConfig
        from hule_viz.server.clients import ClientSessions
        from hule_viz.session import Session

        cfg = (
            copy.deepcopy(self._session.cfg)
            if self._session is not None
            else SessionConfig().validate()
        )
        seat = projector = None
        if self.room is not None:
            seat, projector = self._seat, self._projector
        try:
            self._warm_sweep_workers()
            self.server = self._viser()
            self.clients = ClientSessions(
                self.server,
                lambda: Session(copy.deepcopy(cfg), live=True),
                max_clients=self.max_clients,
                grace_s=self.grace_s,
                realtime=self.realtime,
                start_paused=self.start_paused,
                runtime_kw={"loop_scenario": True, **self.runtime_kw},
                viewer_kw={"jobs": self.jobs, **self.viewer_kw},
                seat=seat,
                projector=projector,
            )
            if self.room is not None:
                self.room.sandboxes = self.clients
            self._start_api(None)
            self._room_urls()
            self.clients.start()
        except BaseException:
            self.stop()
            raise
        log.info("per-client page at %s (at most %d), API at %s", self.url, self.max_clients,
                 self.api_url)  # fmt: skip
        return self

    def _warm_sweep_workers(self) -> None:
        """The Z-width tab's worker template, at a lowered priority, from this (main) thread."""
        from hule_viz.server.viewer.zwidth_panel import warm_sweep_workers

        warm_sweep_workers(int(self.viewer_kw.get("zwidth_workers", 2)))

    def _viser(self) -> Any:
        return guarded_viser(self.host, self.port, self.guard)

    def _seat(self, client: Any) -> Any:
        principal, path = self.guard.principal_of(self.server, int(client.client_id))
        return self.room.seat(principal, path)

    def _projector(self, client: Any) -> Any:
        from hule_viz.server.viewer.classroom_panel import ProjectorView

        room, clients = self.room, self.clients

        def pick() -> tuple[str | None, Any, str]:
            sid = room.projected
            rt = clients.get(sid) if sid else None
            student = room.student_of(sid) if sid else None
            return sid, rt, f"{student.name} ({sid})" if student else str(sid or "")

        return ProjectorView(self.server, client, pick)

    def _room_urls(self) -> None:
        """The classroom's addresses, once both servers listen."""
        room = self.room
        if room is None or self.api is None:
            return
        api_port = self.api.port
        lan = lan_addresses() if self.host in ("0.0.0.0", "::", "") else []
        if not is_loopback(self.host) and self.host not in ("0.0.0.0", "::", ""):
            lan = [self.host]
        base = lan[0] if lan else "127.0.0.1"
        shown = f"[{base}]" if ":" in base else base
        api = f"http://{shown}:{api_port}"
        room.urls.update(
            url=self.url,
            api_url=self.api_url,
            lan_urls=self.lan_urls,
            viser_port=self.server.get_port(),
            join_url=f"{api}/join?code={room.join_code}",
            teacher_url=f"{api}/teacher?token={room.teacher.token}",
            projector_url=f"{api}/projector?token={room.projector.token}",
        )

    def _start_api(self, runtime: Any) -> None:
        if not self.api_port:
            return
        if self._api_factory is not None:
            app = self._api_factory(runtime)
        else:
            app = create_app(
                runtime, jobs=self.jobs, clients=self.clients, room=self.room, hosts=self.hosts
            )
        self.api = ApiServer(app, self.host, self.api_port)
        self.api.start()

    def stop(self) -> None:
        """Stop the page, the API and the runtime; both ports are free afterwards (idempotent)."""
        if self.viewer is not None:
            self.viewer.stop()
        if self.clients is not None:
            self.clients.stop()
        if self.api is not None:
            self.api.stop()
        if self.server is not None:
            with contextlib.redirect_stdout(sys.stderr):
                self.server.stop()
        if self.runtime is not None:
            self.runtime.stop()
        self.jobs.shutdown()
        self._stopped.set()

    def request_stop(self) -> None:
        """Make :meth:`wait` return (from a signal handler); :meth:`stop` does the work."""
        self._stopped.set()

    def wait(self) -> None:
        """Block until :meth:`stop` (or Ctrl-C)."""
        while not self._stopped.wait(0.5):
            pass

    def __enter__(self) -> ServeApp:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
