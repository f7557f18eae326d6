"""The classroom: its tokens, join code, students and their sandboxes, locks and projector.

:class:`Classroom` is what the API's gate (:mod:`.guard`), the classroom routes, the Viser
page's gate (:mod:`.viser_guard`) and the per-client sandboxes share. A student joins with the
code and a name (:meth:`Classroom.join`) and gets a token and a sandbox of their own, kept
until the teacher frees it; the teacher's token and the projector's are made at the start.
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from hule_viz.server.classroom.audit import AuditLog
from hule_viz.server.classroom.join import JoinDesk
from hule_viz.server.classroom.quotas import Allowance, Quotas, StudentUse
from hule_viz.server.classroom.refusal import Refusal
from hule_viz.server.classroom.roles import Principal, Role
from hule_viz.server.classroom.seat import Seat
from hule_viz.server.classroom.tokens import TokenStore

__all__ = ["COOKIES", "Classroom", "Sandboxes"]

log = logging.getLogger(__name__)

STUDENT_RATES: dict[str, Any] = {
    "scene_hz": 30.0, "trace_hz": 25.0, "subsystems_hz": 5.0, "sync_hz": 6.0, "status_hz": 2.0,
    "trace_points": 300,
}  # fmt: skip
"""A student's page's update rates [Hz] and plot points: what a class of many pages on one
machine can stream (the shared page's defaults: scene 45, traces 40, subsystems 15 Hz, 500
points; docs/classroom.md, "How many students a machine holds")."""

COOKIES: dict[Role, str] = {
    Role.TEACHER: "hule_teacher",
    Role.STUDENT: "hule_student",
    Role.PROJECTOR: "hule_projector",
}
"""The cookie each role's token is kept in by the pages (one per role: a teacher's laptop may
hold the projector's too)."""

_NAME = re.compile(r"^[\w .,'()-]{1,40}$", re.UNICODE)
_OWN_SESSION = re.compile(r"^/api/sessions/([^/]+)(/.*)?$")


class Sandboxes(Protocol):
    """What the classroom needs of the per-client sandboxes
    (:class:`hule_viz.server.clients.ClientSessions`)."""

    def reserve(self, owner: str, label: str) -> str: ...

    def free(self, sid: str) -> bool: ...

    def runtimes(self) -> dict[str, Any]: ...


class Classroom:
    """One class on one server.

    Args:
        join_code: the code students type (default: a new random 6-character one).
        audit_path: the audit log's JSON-lines file (None: in memory only).
        quotas: a student's limits.
        max_wrong: wrong codes from one address before it is locked out.
        lockout_s: how long a lockout lasts [s].
    """

    def __init__(
        self,
        *,
        join_code: str | None = None,
        audit_path: str | Path | None = None,
        quotas: Quotas | None = None,
        max_wrong: int = 10,
        lockout_s: float = 900.0,
    ) -> None:
        self.tokens = TokenStore()
        self.desk = JoinDesk(join_code, max_wrong=max_wrong, lockout_s=lockout_s)
        self.audit = AuditLog(audit_path)
        self.quotas = quotas or Quotas()
        self.use = StudentUse()
        self.teacher = self.tokens.issue(Role.TEACHER, "teacher")
        self.projector = self.tokens.issue(Role.PROJECTOR, "projector")
        self.projected: str | None = None
        """The session on the projector (None: none chosen yet)."""
        self.sandboxes: Sandboxes | None = None
        """Set by the server once the sandboxes exist."""
        self.urls: dict[str, Any] = {}
        """``url``, ``api_url``, ``lan_urls``, ``join_url``, ``teacher_url``, ``projector_url``
        (set by the server once it listens)."""
        self._locked: set[str] = set()
        self._lock = threading.RLock()
        self._on_projected: list[Callable[[str | None], None]] = []

    @property
    def join_code(self) -> str:
        return self.desk.code

    # ------------------------------------------------------------------ students
    def join(self, code: str, name: str, address: str) -> Principal:
        """A student joins: a token and a sandbox of their own.

        Raises:
            Refusal: 403 wrong code, 429 locked out, 422 a bad name, 409 no sandbox free.
        """
        try:
            self.desk.check(code, address)
        except Refusal as exc:
            self.audit.write("join refused", address=address, status=exc.status, name=name[:40])
            raise
        clean = " ".join(str(name).split())
        if not _NAME.match(clean):
            raise Refusal(
                422, "name: 1 to 40 letters, digits, spaces and . , ' ( ) - (the name the "
                "teacher sees)",
            )  # fmt: skip
        p = self.tokens.issue(Role.STUDENT, clean, address=address)
        if self.sandboxes is not None:
            try:
                p.sid = self.sandboxes.reserve(p.key, clean)
            except Exception as exc:
                self.tokens.revoke(p)
                self.audit.write("join refused", address=address, status=409, name=clean)
                raise Refusal(
                    409, f"session: no sandbox is free for {clean!r} ({exc}); the teacher can "
                    "free one on the dashboard",
                ) from exc  # fmt: skip
        self.audit.write("join", who=clean, role="student", key=p.key, session=p.sid,
                         address=address)  # fmt: skip
        return p

    def students(self) -> list[Principal]:
        """The students who joined (oldest first)."""
        return self.tokens.of_role(Role.STUDENT)

    def student_of(self, sid: str) -> Principal | None:
        """The student whose sandbox is ``sid``."""
        return next((p for p in self.students() if p.sid == sid), None)

    def free(self, sid: str, by: Principal | None = None) -> bool:
        """Free sandbox ``sid``: its loop stops, its student's token stops working (they join
        again for a new one). False: no such sandbox."""
        student = self.student_of(sid)
        if student is not None:
            self.tokens.revoke(student)
        freed = bool(self.sandboxes.free(sid)) if self.sandboxes is not None else False
        with self._lock:
            self._locked.discard(sid)
            if self.projected == sid:
                self.set_projected(None)
        self.audit.write("free", who=by.name if by else None, session=sid,
                         student=student.name if student else None)  # fmt: skip
        return freed or student is not None

    # ------------------------------------------------------------------ locks
    def set_locked(self, sids: list[str], locked: bool) -> None:
        """Lock (or unlock) the students' controls of sandboxes ``sids``."""
        with self._lock:
            if locked:
                self._locked.update(sids)
            else:
                self._locked.difference_update(sids)

    def is_locked(self, sid: str | None) -> bool:
        with self._lock:
            return sid in self._locked

    def lock_refusal(self, principal: Principal, path: str) -> Refusal | None:
        """A student's write to their own locked sandbox: 403 (the teacher's are never)."""
        if principal.role is not Role.STUDENT:
            return None
        m = _OWN_SESSION.match(path)
        if m is not None and self.is_locked(m.group(1)):
            return Refusal(403, "locked: the teacher has locked the controls of this sandbox")
        return None

    # ------------------------------------------------------------------ projector
    def set_projected(self, sid: str | None) -> None:
        """Put session ``sid`` on the projector (None: none)."""
        with self._lock:
            self.projected = sid
            callbacks = list(self._on_projected)
        for cb in callbacks:
            try:
                cb(sid)
            except Exception:
                log.exception("projector callback failed")

    def on_projected(self, cb: Callable[[str | None], None]) -> None:
        """Call ``cb(sid)`` whenever the projector's session changes."""
        with self._lock:
            self._on_projected.append(cb)

    # ------------------------------------------------------------------ pages
    def page_principal(self, cookies: dict[str, str], path: str) -> Principal | None:
        """Who opens the live page at ``path`` with ``cookies``: ``/projector`` takes the
        projector's or the teacher's cookie, any other path a student's, else the teacher's."""
        proj = _is_projector(path)
        order = (Role.PROJECTOR, Role.TEACHER) if proj else (Role.STUDENT, Role.TEACHER)
        for role in order:
            p = self.tokens.get(cookies.get(COOKIES[role]))
            if p is not None and p.role is role:
                return p
        return None

    def seat(self, principal: Principal | None, path: str) -> Seat:
        """Where the live page of ``principal`` opened at ``path`` is seated."""
        join = self.urls.get("join_url", "the join page")
        if principal is None:
            return Seat("refuse", label=f"**Join the class first** at {join}.")
        principal.touch()
        if principal.role is Role.PROJECTOR or _is_projector(path):
            return Seat("projector", label="projector")
        if principal.role is Role.TEACHER:
            label = "You drive **the teacher's sandbox** (the students do not see it)."
            return Seat("sandbox", owner=principal.key, label=label)
        sid = principal.sid
        return Seat(
            "sandbox",
            owner=principal.key,
            label=f"**{principal.name}**: you drive your own sandbox **{sid}**; the teacher "
            "sees it on the dashboard.",
            viewer_kw={"zwidth_workers": self.quotas.workers,
                       "allowance": Allowance(self.use, principal.key, self.quotas.jobs),
                       **STUDENT_RATES},
            locked=lambda: self.is_locked(principal.sid),
            on_command=lambda cmd: self._page_command(principal, cmd),
        )

    def _page_command(self, principal: Principal, cmd: Any) -> None:
        """A command from a student's page: their activity, and the audit log (the hand
        target's drags, many a second, only as activity)."""
        from hule_viz.commands import SetHandTarget, command_to_dict

        principal.touch()
        if not isinstance(cmd, SetHandTarget):
            self.audit.write("page " + command_to_dict(cmd)["kind"], who=principal.name,
                             role=str(principal.role), key=principal.key, session=principal.sid,
                             payload=command_to_dict(cmd)["payload"])  # fmt: skip


def _is_projector(path: str) -> bool:
    return path.split("?", 1)[0].rstrip("/").endswith("/projector")
