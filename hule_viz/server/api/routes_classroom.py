"""Routes of the classroom (``hule-viz serve --classroom``): the join, and the teacher's controls.

``POST /api/classroom/join`` is open (the code is the key; ten wrong codes lock an address
out); the rest needs the teacher's token except ``GET /api/classroom/me`` and
``GET /api/classroom/projector`` (any token). Who may call what is the table of
:mod:`hule_viz.server.classroom.access`, applied by the API's gate before a route runs.
"""

from __future__ import annotations

import asyncio
import math
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from fastapi import Path as PathParam

from hule_viz.commands import Command, parse_command
from hule_viz.server.api.adapter import LiveHandle
from hule_viz.server.api.context import ApiContext, Ctx, principal_of
from hule_viz.server.api.errors import ApiError, not_found
from hule_viz.server.api.schemas_classroom import (
    JoinRequest,
    JoinResult,
    LockRequest,
    Me,
    ProjectorChoice,
    PushRequest,
    PushResult,
    SessionsChoice,
    StudentRow,
)
from hule_viz.server.classroom.push import lesson_commands, preset_commands
from hule_viz.server.classroom.roles import Role
from hule_viz.server.classroom.room import COOKIES, Classroom

__all__ = ["router", "set_cookie"]

router = APIRouter(tags=["classroom"])

SandboxId = Annotated[str, PathParam(max_length=64, description="a sandbox id (live-N)")]


def _room(ctx: ApiContext) -> Classroom:
    if ctx.room is None:
        raise ApiError(404, "classroom: this server is not in classroom mode (serve --classroom)")
    room: Classroom = ctx.room
    return room


def set_cookie(response: Response, role: Role, token: str) -> None:
    """Keep ``token`` in the role's cookie for the live page (HttpOnly, SameSite=Strict)."""
    response.set_cookie(
        COOKIES[role], token, httponly=True, samesite="strict", path="/", max_age=12 * 3600
    )


def _num(x: Any) -> float | str | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else str(v)


def _runtimes(room: Classroom) -> dict[str, Any]:
    return dict(room.sandboxes.runtimes()) if room.sandboxes is not None else {}


def _targets(room: Classroom, sessions: list[str] | None) -> dict[str, Any]:
    """The runtimes of ``sessions`` (None: every student's sandbox); 404 for an unknown id."""
    runtimes = _runtimes(room)
    if sessions is None:
        return {p.sid: runtimes[p.sid] for p in room.students() if p.sid in runtimes}
    for sid in sessions:
        if sid not in runtimes:
            raise not_found("sandbox", sid, list(runtimes))
    return {sid: runtimes[sid] for sid in sessions}


async def _apply_all(targets: dict[str, Any], make: Any) -> dict[str, Any]:
    """Apply ``make(rt) -> [Command]`` to each target in parallel: {"applied", "failed"}."""

    async def one(sid: str, rt: Any) -> tuple[str, str | None]:
        try:
            cmds: list[Command] = make(rt)
            handle = LiveHandle(rt, sid)
            for cmd in cmds:
                await handle.apply(cmd)
        except Exception as exc:  # one student's refusal must not stop the others'
            return sid, str(getattr(exc, "message", exc))
        return sid, None

    results = await asyncio.gather(*(one(s, rt) for s, rt in targets.items()))
    return {
        "applied": [s for s, err in results if err is None],
        "failed": {s: err for s, err in results if err is not None},
    }


@router.post("/api/classroom/join", response_model=JoinResult)
async def join(ctx: Ctx, request: Request, response: Response, body: JoinRequest) -> Any:
    """A student joins with the code: their token (also kept in a cookie for the live page)
    and their own sandbox. 403 wrong code, 429 after ten wrong ones from this address."""
    room = _room(ctx)
    address = request.client.host if request.client else ""
    p = await asyncio.to_thread(room.join, body.code, body.name, address)
    set_cookie(response, Role.STUDENT, p.token)
    return {"token": p.token, "session": p.sid, "name": p.name, "page_url": room.urls.get("url")}


@router.get("/api/classroom/me", response_model=Me)
async def me(ctx: Ctx, request: Request) -> Any:
    """Who this token is: role, name, sandbox, whether the teacher locked it."""
    room = _room(ctx)
    p = principal_of(request)
    sid = p.sid if p is not None else None
    return {"role": str(p.role), "name": p.name, "session": sid,
            "locked": room.is_locked(sid), "projected": room.projected}  # fmt: skip


@router.get("/api/classroom", tags=["classroom"])
async def info(ctx: Ctx) -> dict[str, Any]:
    """The join code, the URLs (join, LAN, projector), the QR code of the join URL (SVG)."""
    from hule_viz.lessons import load_lessons
    from hule_viz.presets import load_presets
    from hule_viz.server.classroom.qr import qr_svg

    room = _room(ctx)
    join_url = room.urls.get("join_url") or ""
    return {
        "join_code": room.join_code,
        **{k: v for k, v in room.urls.items() if k != "teacher_url"},
        "projected": room.projected,
        "qr_svg": qr_svg(join_url) if join_url else None,
        "presets": [{"id": pr.get("id"), "name": pr.get("name")} for pr in load_presets()],
        "lessons": [{"id": ls.get("id"), "name": ls.get("title")} for ls in load_lessons()],
        "quotas": room.quotas.__dict__,
    }


@router.get("/api/classroom/students", response_model=list[StudentRow])
async def students(ctx: Ctx) -> list[dict[str, Any]]:
    """One row per student: their sandbox's device, wall, light, energies and force."""
    room = _room(ctx)
    runtimes = _runtimes(room)
    shown = {}
    if room.sandboxes is not None:
        shown = {s["id"]: s.get("client") is not None for s in room.sandboxes.sessions()}
    rows = []
    for p in room.students():
        row: dict[str, Any] = {"name": p.name, "session": p.sid, "page": shown.get(p.sid, False),
                               "locked": room.is_locked(p.sid),
                               "projected": p.sid is not None and room.projected == p.sid,
                               "last_seen": p.last_seen, "address": p.address}  # fmt: skip
        rt = runtimes.get(p.sid) if p.sid else None
        if rt is not None:
            st = rt.published
            prm = st.get("params", {})
            row.update(plant=st.get("plant"), element=prm.get("element"),
                       k_e=_num(prm.get("k_e")), b_e=_num(prm.get("b_e")),
                       m_d=_num(prm.get("m_d")), light=st.get("light"),
                       E_c=_num(st.get("E_c")), E_meas=_num(st.get("E_meas")),
                       f_c=_num(st.get("f_c")), t=_num(st.get("t")))  # fmt: skip
        rows.append(row)
    return rows


@router.get("/api/classroom/projector", response_model=ProjectorChoice)
async def get_projector(ctx: Ctx) -> dict[str, Any]:
    return {"session": _room(ctx).projected}


@router.put("/api/classroom/projector", response_model=ProjectorChoice)
async def set_projector(ctx: Ctx, body: ProjectorChoice) -> dict[str, Any]:
    """Put a session on the projector's read-only view (null: none)."""
    room = _room(ctx)
    if body.session is not None and body.session not in _runtimes(room):
        raise not_found("sandbox", body.session, list(_runtimes(room)))
    room.set_projected(body.session)
    return {"session": room.projected}


@router.post("/api/classroom/push", response_model=PushResult)
async def push(ctx: Ctx, body: PushRequest) -> dict[str, Any]:
    """Put the sandboxes (one, some, or every student's) on a preset or a lesson step."""
    room = _room(ctx)
    if (body.preset is None) == (body.lesson is None):
        raise ApiError(422, "preset: give exactly one of preset and lesson", ("body", "preset"))
    if body.preset is not None:
        from hule_viz.presets import get_preset

        get_preset(body.preset)  # ParamError 422 naming the valid ids, before anything changes
    targets = _targets(room, body.sessions)

    def make(rt: Any) -> list[Command]:
        x_start = rt.scene_info()["x_start"]
        if body.preset is not None:
            return preset_commands(body.preset, rt.published, x_start)
        return lesson_commands(str(body.lesson), body.then, rt.published, x_start)

    return await _apply_all(targets, make)


@router.post("/api/classroom/reset", response_model=PushResult)
async def reset_all(ctx: Ctx, body: SessionsChoice | None = None) -> dict[str, Any]:
    """Reset the sandboxes (left out: every student's)."""
    room = _room(ctx)
    targets = _targets(room, body.sessions if body is not None else None)
    return await _apply_all(targets, lambda rt: [parse_command("reset")])


@router.post("/api/classroom/lock", response_model=Me)
async def lock(ctx: Ctx, request: Request, body: LockRequest) -> dict[str, Any]:
    """Lock (or unlock) the students' controls: their page's and their token's writes."""
    room = _room(ctx)
    sids = list(_targets(room, body.sessions))
    room.set_locked(sids, body.locked)
    p = principal_of(request)
    return {"role": str(p.role) if p else "teacher", "name": p.name if p else "teacher",
            "session": None, "locked": body.locked, "projected": room.projected}  # fmt: skip


@router.delete("/api/classroom/sandboxes/{sid}", status_code=204)
async def free(ctx: Ctx, request: Request, sid: SandboxId) -> Response:
    """Free a sandbox: its loop stops, its student's token stops working (they join again)."""
    room = _room(ctx)
    if sid not in _runtimes(room) and room.student_of(sid) is None:
        raise not_found("sandbox", sid, list(_runtimes(room)))
    await asyncio.to_thread(room.free, sid, principal_of(request))
    return Response(status_code=204)


@router.get("/api/classroom/audit")
async def audit(
    ctx: Ctx, n: Annotated[int, Query(ge=1, le=500, description="the last n events")] = 100
) -> list[dict[str, Any]]:
    """The audit log's last ``n`` events (the file has them all, one JSON object a line)."""
    return _room(ctx).audit.recent(n)
