"""The classroom's plain pages served by the API: the join form, the teacher's dashboard and
the projector's door (it keeps the token in a cookie and opens the live page's read-only view).

``GET /teacher?token=T`` and ``GET /projector?token=T`` check the token they are given (401
missing or unknown, 403 another role's); the page then keeps it (the teacher's in the tab's
``sessionStorage`` for ``Authorization: Bearer``, and each role's in an HttpOnly,
SameSite=Strict cookie the live page reads).
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from hule_viz.server.api.context import Ctx
from hule_viz.server.api.errors import ApiError
from hule_viz.server.api.pages_html import JOIN_HTML, TEACHER_HTML
from hule_viz.server.api.routes_classroom import _room, set_cookie
from hule_viz.server.classroom.hosts import split_host
from hule_viz.server.classroom.roles import Role

__all__ = ["page_url", "router"]

router = APIRouter(tags=["pages"], include_in_schema=False)

Token = Annotated[str | None, Query(max_length=256, description="the role's token")]
Code = Annotated[str | None, Query(max_length=16, description="the join code")]
_HEADERS = {"Cache-Control": "no-store", "Referrer-Policy": "no-referrer",
            "X-Frame-Options": "DENY"}  # fmt: skip


def page_url(request: Request, port: int | None, path: str = "/") -> str:
    """The live page on the host the browser used to reach the API, Viser's port."""
    host = split_host(request.headers.get("host", "127.0.0.1"))
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}{path}" if port else path


def _page(text: str, values: dict[str, Any]) -> str:
    for k, v in values.items():
        text = text.replace("{{" + k + "}}", json.dumps(v).replace("<", "\\u003c"))
    return text


@router.get("/join", response_class=HTMLResponse)
async def join_page(ctx: Ctx, request: Request, code: Code = None) -> Response:
    """The join form: the class's code (pre-filled from the QR code's URL) and a name."""
    room = _room(ctx)
    live = page_url(request, room.urls.get("viser_port"))
    body = _page(JOIN_HTML, {"code": code or "", "live": live})
    return HTMLResponse(body, headers=_HEADERS)


def _check(ctx: Any, token: str | None, roles: tuple[Role, ...]) -> Any:
    room = _room(ctx)
    p = room.tokens.get(token)
    if p is None:
        raise ApiError(401, "token: this page needs its token (?token=...): the teacher's URL "
                       "is printed when the server starts")  # fmt: skip
    if p.role not in roles:
        raise ApiError(403, f"token: this page needs the {' or '.join(map(str, roles))}'s "
                       f"token (this one is a {p.role}'s)")  # fmt: skip
    return room, p


@router.get("/teacher", response_class=HTMLResponse)
async def teacher_page(ctx: Ctx, request: Request, token: Token = None) -> Response:
    """The teacher's dashboard."""
    room, p = _check(ctx, token, (Role.TEACHER,))
    live = page_url(request, room.urls.get("viser_port"))
    body = _page(TEACHER_HTML, {"live": live, "projector": "/projector"})
    resp = HTMLResponse(body, headers=_HEADERS)
    set_cookie(resp, Role.TEACHER, p.token)
    set_cookie(resp, Role.PROJECTOR, room.projector.token)
    return resp


@router.get("/projector")
async def projector_page(ctx: Ctx, request: Request, token: Token = None) -> Response:
    """Keeps the projector's token in its cookie and opens the read-only live view."""
    room, _ = _check(ctx, token, (Role.PROJECTOR, Role.TEACHER))
    resp = RedirectResponse(page_url(request, room.urls.get("viser_port"), "/projector"), 303)
    set_cookie(resp, Role.PROJECTOR, room.projector.token)
    for k, v in _HEADERS.items():
        resp.headers[k] = v
    return resp
