"""Per-client mode: a sandbox per student, each browser driving its own live session.

:class:`ClientSessions` gives every browser that connects to the Viser server its own
:class:`~hule_viz.session.Session` in its own :class:`~hule_viz.server.runtime.LiveRuntime`
(its own real-time loop: a child process in the default process mode) and its own page
(:class:`~hule_viz.server.viewer.LiveViewer` built on that client's GUI and scene). At most
``max_clients`` sessions exist at once: a browser beyond them is told so on its page (and gets a
session as soon as one is freed), instead of every loop getting slower. When a browser leaves,
its page stops at once and its session is freed ``grace_s`` later; a browser that connects while
every place is taken and a session waits out its grace takes that session over (a reload keeps
its session when the server is full). The sessions are ``live-1``, ``live-2``, ... (never
reused), listed by :meth:`ClientSessions.sessions` with kind ``live`` and reachable by id with
:meth:`ClientSessions.get` (what ``GET /api/sessions`` serves in per-client mode).

In classroom mode (``hule-viz serve --classroom``) a ``seat`` callable decides where each
browser goes (:class:`~hule_viz.server.classroom.seat.Seat`): the sandbox its token owns
(:meth:`ClientSessions.reserve` makes it at the join; it is kept, browser or not, until
:meth:`ClientSessions.free`), the projector's read-only view, or a message. A student's page
drives its sandbox through :class:`~hule_viz.server.classroom.lock.LockableRuntime`, so the
teacher can lock its controls.

The shared session (one runtime, one page for every browser, ``hule-viz serve`` without
``--per-client``) stays the default; this module is used only when asked for.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import viser

from hule_viz.errors import ParamError
from hule_viz.server.classroom.lock import LockableRuntime
from hule_viz.server.classroom.seat import Seat
from hule_viz.server.jobs import PoolFullError
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer import LiveViewer

__all__ = ["ClientSessions", "SessionSlot"]

log = logging.getLogger(__name__)

REAP_PERIOD_S = 0.5
"""How often sessions past their grace are looked for [s]."""


@dataclass
class SessionSlot:
    """One per-client session: its runtime, the browser driving it and its page."""

    sid: str
    runtime: LiveRuntime
    client_id: int | None
    viewer: LiveViewer | None = None
    created: float = field(default_factory=time.time)
    left_at: float | None = None
    """When its browser left [time.monotonic s] (None: a browser drives it, or it is owned)."""
    owner: str | None = None
    """The key of the token that owns it (classroom mode; kept until freed), else None."""
    label: str = ""
    """Who drives it (a student's name)."""


class ClientSessions:
    """One live session per browser, at most ``max_clients``, freed ``grace_s`` after it leaves.

    Args:
        server: the Viser server whose clients get sessions.
        make_session: builds a new :class:`~hule_viz.session.Session` (``live=True``) for each,
            on its own configuration (a Session changes its ``cfg`` in place: sessions built on
            one shared SessionConfig would share their parameters; deep-copy it).
        max_clients: most sessions at once (1-64).
        grace_s: how long a session outlives its browser [s] (0-3600).
        realtime: step against the wall clock (False: as fast as possible, for tests).
        start_paused: new sessions start paused.
        runtime_kw: extra keyword arguments for :class:`LiveRuntime` (``process``, ...).
        viewer_kw: extra keyword arguments for :class:`LiveViewer` (``jobs``, rates, ...).
        seat: classroom mode: ``seat(client) -> Seat``, where a browser goes (None: a sandbox
            per browser).
        projector: classroom mode: ``projector(client) -> view`` builds the read-only view of
            the projector's session on that browser (the view has ``stop()``).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        make_session: Callable[[], Any],
        *,
        max_clients: int = 4,
        grace_s: float = 30.0,
        realtime: bool = True,
        start_paused: bool = False,
        runtime_kw: dict[str, Any] | None = None,
        viewer_kw: dict[str, Any] | None = None,
        seat: Callable[[viser.ClientHandle], Seat] | None = None,
        projector: Callable[[viser.ClientHandle], Any] | None = None,
    ) -> None:
        if not (1 <= int(max_clients) <= 64):
            raise ParamError("max_clients", f"{max_clients} out of range [1, 64]")
        if not (0.0 <= float(grace_s) <= 3600.0):
            raise ParamError("grace_s", f"{grace_s:g} s out of range [0, 3600]")
        self.server = server
        self.make_session = make_session
        self.max_clients = int(max_clients)
        self.grace_s = float(grace_s)
        self.realtime = realtime
        self.start_paused = start_paused
        self.runtime_kw = {"loop_scenario": True, **(runtime_kw or {})}
        self.viewer_kw = dict(viewer_kw or {})
        self._slots: dict[str, SessionSlot] = {}
        self._by_client: dict[int, str] = {}
        self._waiting: dict[int, tuple[viser.ClientHandle, Any]] = {}
        self._building = 0
        self._next = 0
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._reaper: threading.Thread | None = None
        self.seat = seat
        self.projector = projector
        self._projectors: dict[int, Any] = {}
        self.refused = 0
        """Browsers told that every place was taken (since start)."""

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> ClientSessions:
        """Listen for browsers (clients already connected get sessions too)."""
        self._stop.clear()
        self._reaper = threading.Thread(target=self._reap_loop, name="hule-clients", daemon=True)
        self._reaper.start()
        self.server.on_client_disconnect(self._on_disconnect)
        self.server.on_client_connect(self._on_connect)
        return self

    def stop(self) -> None:
        """Stop every page and session (idempotent)."""
        self._stop.set()
        if self._reaper is not None:
            self._reaper.join(timeout=5.0)
            self._reaper = None
        with self._lock:
            slots = list(self._slots.values())
            self._slots.clear()
            self._by_client.clear()
            self._waiting.clear()
            views = list(self._projectors.values())
            self._projectors.clear()
        for view in views:
            with contextlib.suppress(Exception):
                view.stop()
        for slot in slots:
            self._free(slot)

    # ------------------------------------------------------------------ listing
    def sessions(self) -> list[dict[str, Any]]:
        """The live sessions: ``{"id", "kind": "live", "client" (the Viser client id driving
        it, or None while it waits out its grace), "state" ("driven" or "leaving"),
        "free_in_s" (seconds until it is freed, or None), "created" [Unix s], "t" [s],
        "controller", "paused"}``, in creation order."""
        now = time.monotonic()
        with self._lock:
            slots = list(self._slots.values())
        out = []
        for s in slots:
            st = s.runtime.published
            left = s.left_at
            out.append({
                "id": s.sid,
                "kind": "live",
                "client": s.client_id,
                "state": "driven" if left is None else "leaving",
                "free_in_s": None if left is None else max(0.0, left + self.grace_s - now),
                "created": s.created,
                "t": float(st["t"]),
                "controller": st["params"]["controller"],
                "paused": bool(st["paused"]),
                "owner": s.owner,
                "label": s.label,
            })  # fmt: skip
        return out

    def get(self, sid: str) -> LiveRuntime | None:
        """The runtime of session ``sid`` (None: no such session)."""
        with self._lock:
            slot = self._slots.get(sid)
        return None if slot is None else slot.runtime

    def runtimes(self) -> dict[str, LiveRuntime]:
        """Every session's runtime by id."""
        with self._lock:
            return {sid: s.runtime for sid, s in self._slots.items()}

    def session_of(self, client_id: int) -> str | None:
        """The id of the session client ``client_id`` drives (None: none, or waiting)."""
        with self._lock:
            return self._by_client.get(client_id)

    @property
    def waiting(self) -> int:
        """Browsers waiting for a place."""
        with self._lock:
            return len(self._waiting)

    # ------------------------------------------------------------------ owned sandboxes
    def reserve(self, owner: str, label: str = "") -> str:
        """The sandbox of ``owner`` (made now if it has none; kept until :meth:`free`).

        Raises:
            PoolFullError: every place is taken.
        """
        with self._lock:
            mine = self._owned(owner)
            if mine is not None:
                return mine.sid
            if len(self._slots) + self._building >= self.max_clients:
                raise PoolFullError(
                    f"every sandbox is in use ({self.max_clients} of {self.max_clients})"
                )
            self._building += 1
        try:
            slot = self._new_slot(None)
        finally:
            with self._lock:
                self._building -= 1
        slot.owner, slot.label = owner, label
        with self._lock:
            self._slots[slot.sid] = slot
        log.info("sandbox %s made for %s", slot.sid, label or owner)
        return slot.sid

    def free(self, sid: str) -> bool:
        """Stop sandbox ``sid`` now (its page says so). False: no such sandbox."""
        with self._lock:
            slot = self._slots.pop(sid, None)
            if slot is None:
                return False
            cid = slot.client_id
            if cid is not None:
                self._by_client.pop(cid, None)
        client = None
        if cid is not None:
            client = self.server.get_clients().get(cid)
        self._free(slot)
        if client is not None:
            with contextlib.suppress(Exception):
                client.gui.reset()
                client.gui.add_markdown(
                    f"**Your sandbox {sid} was freed by the teacher.** Join the class again "
                    "for a new one."
                )
        self._admit_waiting()
        return True

    def _owned(self, owner: str | None) -> SessionSlot | None:
        if owner is None:
            return None
        return next((s for s in self._slots.values() if s.owner == owner), None)

    def _seat_client(self, client: viser.ClientHandle) -> None:
        cid = int(client.client_id)
        try:
            seat = self.seat(client) if self.seat is not None else Seat("refuse")
        except Exception:
            log.exception("could not seat client %d", cid)
            seat = Seat("refuse", label="**This page could not be seated**: see the server's log.")
        if seat.kind == "refuse":
            client.gui.add_markdown(seat.label or "**This page is not admitted.**")
            return
        if seat.kind == "projector":
            if self.projector is None:
                client.gui.add_markdown("**This server has no projector view.**")
                return
            view = self.projector(client)
            with self._lock:
                self._projectors[cid] = view
            return
        try:
            sid = self.reserve(str(seat.owner), seat.label)
        except PoolFullError as exc:
            client.gui.add_markdown(f"**{exc}**: the teacher can free one on the dashboard.")
            return
        with self._lock:
            slot = self._slots.get(sid)
            if slot is None:
                return
            old = slot.viewer if slot.client_id is not None else None
            if slot.client_id is not None:
                self._by_client.pop(slot.client_id, None)
            slot.viewer = None
            slot.client_id = cid
            slot.left_at = None
            self._by_client[cid] = sid
        if old is not None:
            old.stop()  # the same token's other page stops following the sandbox
        self._attach(slot, client, label=seat.label, locked=seat.locked,
                     on_command=seat.on_command, **seat.viewer_kw)  # fmt: skip

    # ------------------------------------------------------------------ browsers
    def _on_connect(self, client: viser.ClientHandle) -> None:
        if self._stop.is_set():
            return
        if self.seat is not None:
            self._seat_client(client)
            return
        cid = int(client.client_id)
        with self._lock:
            adopt: SessionSlot | None = None
            if len(self._slots) + self._building >= self.max_clients:
                leaving = [s for s in self._slots.values() if s.left_at is not None]
                if not leaving:
                    self._refuse(client)
                    return
                adopt = min(leaving, key=lambda s: s.left_at or 0.0)
                adopt.left_at = None
                adopt.client_id = cid
                self._by_client[cid] = adopt.sid
            else:
                self._building += 1
        if adopt is not None:
            self._attach(adopt, client)
            return
        note = client.gui.add_markdown("Starting your own session...")
        try:
            slot = self._new_slot(cid)
        except Exception:
            log.exception("could not start a session for client %d", cid)
            with self._lock:
                self._building -= 1
            note.content = "**Could not start a session for this page**: see the server's log."
            return
        note.remove()
        with self._lock:
            self._building -= 1
            self._slots[slot.sid] = slot
            self._by_client[cid] = slot.sid
        self._attach(slot, client)

    def _new_slot(self, cid: int | None) -> SessionSlot:
        with self._lock:
            self._next += 1
            sid = f"live-{self._next}"
        rt = LiveRuntime(
            self.make_session(),
            realtime=self.realtime,
            start_paused=self.start_paused,
            **self.runtime_kw,
        )
        rt.start()
        return SessionSlot(sid, rt, cid)

    def _attach(
        self,
        slot: SessionSlot,
        client: viser.ClientHandle,
        *,
        label: str | None = None,
        locked: Callable[[], bool] | None = None,
        on_command: Callable[[Any], None] | None = None,
        **viewer_kw: Any,
    ) -> None:
        label = label or (
            f"You drive your own session **{slot.sid}** (per-client mode: each browser has its "
            f"own, at most {self.max_clients}; it is freed {self.grace_s:g} s after you leave)."
        )
        runtime: Any = slot.runtime
        if locked is not None:
            runtime = LockableRuntime(slot.runtime, locked, on_command)
        try:
            viewer = LiveViewer(
                runtime, self.server, client=client, session_label=label,
                **{**self.viewer_kw, **viewer_kw},
            )  # fmt: skip
            viewer.start()
        except Exception:
            log.exception("could not build the page of session %s", slot.sid)
            return
        with self._lock:
            if slot.client_id == int(client.client_id) and slot.sid in self._slots:
                slot.viewer = viewer
                return
        viewer.stop()  # the browser left while its page was being built

    def _refuse(self, client: viser.ClientHandle) -> None:
        self.refused += 1
        handle = client.gui.add_markdown(
            f"**Every sandbox on this server is in use** ({self.max_clients} of "
            f"{self.max_clients}). Each browser gets its own real-time session, and a server "
            "runs at most this many so that none of them runs late. This page gets a session "
            f"as soon as one is freed (a session is freed {self.grace_s:g} s after its browser "
            "leaves)."
        )
        self._waiting[int(client.client_id)] = (client, handle)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        cid = int(client.client_id)
        with self._lock:
            self._waiting.pop(cid, None)
            view = self._projectors.pop(cid, None)
            sid = self._by_client.pop(cid, None)
            slot = self._slots.get(sid) if sid is not None else None
            viewer = None
            if slot is not None and slot.client_id == cid:
                slot.client_id = None
                if slot.owner is None:  # an owned sandbox waits for its owner, unreaped
                    slot.left_at = time.monotonic()
                viewer, slot.viewer = slot.viewer, None
        if viewer is not None:
            viewer.stop()
        if view is not None:
            with contextlib.suppress(Exception):
                view.stop()

    # ------------------------------------------------------------------ freeing
    def _reap_loop(self) -> None:
        while not self._stop.wait(REAP_PERIOD_S):
            try:
                self.reap()
            except Exception:
                log.exception("freeing sessions failed")

    def reap(self, now: float | None = None) -> list[str]:
        """Free the sessions whose grace is over; give waiting browsers the places freed.
        Returns the ids freed."""
        now = time.monotonic() if now is None else now
        with self._lock:
            done = [
                s
                for s in self._slots.values()
                if s.left_at is not None and now - s.left_at >= self.grace_s
            ]
            for s in done:
                del self._slots[s.sid]
        for s in done:
            self._free(s)
            log.info("session %s freed", s.sid)
        self._admit_waiting()
        return [s.sid for s in done]

    def _admit_waiting(self) -> None:
        while True:
            with self._lock:
                if not self._waiting or len(self._slots) + self._building >= self.max_clients:
                    return
                cid = next(iter(self._waiting))
                client, handle = self._waiting.pop(cid)
            with contextlib.suppress(Exception):
                handle.remove()
            self._on_connect(client)

    def _free(self, slot: SessionSlot) -> None:
        if slot.viewer is not None:
            slot.viewer.stop()
            slot.viewer = None
        slot.runtime.stop()
