"""Which role may call which route of the API (classroom mode): the one table.

====================================================  ==========================================
route                                                 who
====================================================  ==========================================
``GET /api/health``, ``POST /api/classroom/join``,    anyone (the join page and the join itself)
``GET /join``
``GET /teacher``, ``GET /projector``                  the page checks the token it is given
``/api/sessions/{id}/...``                            teacher: any; student: their own sandbox
                                                      (not DELETE); projector: GET of the
                                                      session on the projector
``GET /api/sessions``, ``/api/jobs``, ``/api/zwidth``  any token (a student sees their own)
``GET /api/recordings...``, ``GET /api/plant``,
``GET /api/classroom/me``, ``/openapi.json``, docs
``POST /api/zwidth``, ``POST /api/jobs/{id}/cancel``  teacher; student on their own sandbox
                                                      and jobs (checked by the route)
anything else (``POST /api/sessions``, the            teacher
``/api/classroom/...`` controls, ...)
====================================================  ==========================================

A missing or unknown token is 401, a token of the wrong role 403; each message says what is
needed. A path not in the table needs the teacher (closed by default).
"""

from __future__ import annotations

import re

from hule_viz.server.classroom.refusal import Refusal
from hule_viz.server.classroom.roles import Principal, Role

__all__ = ["OPEN", "PAGES", "decide"]

OPEN: frozenset[tuple[str, str]] = frozenset({
    ("GET", "/api/health"),
    ("HEAD", "/api/health"),
    ("POST", "/api/classroom/join"),
    ("GET", "/join"),
})  # fmt: skip
"""(method, path) anyone may call."""
PAGES: frozenset[str] = frozenset({"/teacher", "/projector"})
"""Pages that take their token as ``?token=`` and check it themselves (GET)."""

_ANY_GET = re.compile(
    r"^/(api/(sessions|jobs|jobs/[^/]+|zwidth|zwidth/[^/]+|recordings|recordings/[^/]+|"
    r"recordings/[^/]+/header|plant|classroom/me|classroom/projector)|openapi\.json|docs|"
    r"docs/oauth2-redirect|redoc)$"
)
_STUDENT_POST = re.compile(r"^/api/(zwidth|jobs/[^/]+/cancel)$")
_SESSION = re.compile(r"^/api/sessions/([^/]+)(/.*)?$")

_NEED_TOKEN = (
    "Authorization: a token is needed (Authorization: Bearer <token>): students get one from "
    "POST /api/classroom/join with the class's code, the teacher's is printed at the start"
)


def decide(
    method: str, path: str, principal: Principal | None, projected: str | None
) -> Refusal | None:
    """None if ``principal`` may call ``method path``, else the refusal (401 or 403).

    Args:
        method: the HTTP method.
        path: the request path.
        principal: the token's holder (None: no valid token).
        projected: the session on the projector (None: none chosen).
    """
    m = "GET" if method == "HEAD" else method
    if (m, path) in OPEN or (m == "GET" and path in PAGES):
        return None
    if principal is None:
        return Refusal(401, _NEED_TOKEN)
    role = principal.role
    if role is Role.TEACHER:
        return None
    sm = _SESSION.match(path)
    if sm is not None:
        sid, rest = sm.group(1), sm.group(2) or ""
        if role is Role.PROJECTOR:
            if m == "GET" and sid == projected:
                return None
            return Refusal(
                403,
                f"session: the projector token reads only the session on the projector "
                f"({projected or 'none chosen'}), with GET; {method} {path} needs the teacher",
            )
        if sid != principal.sid:
            return Refusal(
                403,
                f"session: {sid!r} is not yours; a student drives only their own sandbox "
                f"({principal.sid or 'none'}); other sessions need the teacher's token",
            )
        if m == "DELETE" and not rest:
            return Refusal(403, "session: freeing a sandbox needs the teacher's token")
        return None
    if m == "GET" and _ANY_GET.match(path):
        return None
    if role is Role.STUDENT and m == "POST" and _STUDENT_POST.match(path):
        return None
    return Refusal(403, f"{method} {path} needs the teacher's token (this one is a {role}'s)")
