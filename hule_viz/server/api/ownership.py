"""What a student's token may see and use: the routes' own checks beyond the route table.

The API's gate (:mod:`hule_viz.server.classroom.guard`) already refused other roles and other
sandboxes. Here: the listings a student gets (their sandbox, jobs and recordings only), their
quotas (run length, one recording at a time, the recordings folder's size, one Z-width job on
one worker), and whose job or recording an id is. A teacher (or no classroom) passes every
check.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import Request

from hule_viz.server.api.context import ApiContext, principal_of
from hule_viz.server.classroom.quotas import Allowance
from hule_viz.server.classroom.refusal import Refusal
from hule_viz.server.classroom.roles import Principal, Role

__all__ = [
    "check_job",
    "check_recording",
    "check_run",
    "job_started",
    "may_see_session",
    "recording_started",
    "student",
    "visible",
    "zwidth_allowed",
]


def student(request: Request) -> Principal | None:
    """The student whose token made ``request`` (None: the teacher, or no classroom)."""
    p = principal_of(request)
    return p if p is not None and p.role is Role.STUDENT else None


def may_see_session(request: Request, ctx: ApiContext, sid: str) -> bool:
    """Whether the session ``sid`` is listed for this token."""
    p = principal_of(request)
    if p is None or p.role is Role.TEACHER:
        return True
    if p.role is Role.PROJECTOR:
        return bool(ctx.room is not None and sid == ctx.room.projected)
    return sid == p.sid


def check_run(request: Request, ctx: ApiContext, duration_s: float) -> None:
    """A student's run of ``duration_s`` [s]: within their quota (403)."""
    if student(request) is not None and ctx.room is not None:
        ctx.room.quotas.check_run(float(duration_s))


def recording_started(request: Request, ctx: ApiContext, rid: str) -> None:
    """Note a student's new recording ``rid`` (theirs to stop and download)."""
    p = student(request)
    if p is not None and ctx.room is not None:
        ctx.room.use.add("recordings", p.key, rid)


def check_recording(request: Request, ctx: ApiContext) -> None:
    """A student may start a recording: none of theirs open (409), and the recordings folder
    under the classroom's limit (409)."""
    p = student(request)
    if p is None or ctx.room is None or p.sid is None:
        return
    room = ctx.room
    open_now = ctx.sessions.get(p.sid).info().get("recording")
    if open_now and room.quotas.recordings <= 1:
        raise Refusal(
            409, f"recording: a student records {room.quotas.recordings} at a time; stop "
            f"{Path(str(open_now)).name!r} first (DELETE /api/sessions/{p.sid}/recording)",
        )  # fmt: skip
    room.quotas.check_folder(ctx.recordings_dir)


def visible(request: Request, ctx: ApiContext, kind: str, items: list[Any], key: Any) -> list[Any]:
    """The ``items`` (recordings or jobs, ``key(item)`` its id) a student may see: their own."""
    p = principal_of(request)
    if p is None or p.role is Role.TEACHER or ctx.room is None:
        return items
    mine = ctx.room.use.of(kind, p.key)
    return [it for it in items if key(it) in mine]


def check_job(request: Request, ctx: ApiContext, kind: str, ident: str) -> None:
    """A student may read or cancel only their own job or recording (403)."""
    p = principal_of(request)
    if p is None or p.role is Role.TEACHER or ctx.room is None:
        return
    if ident not in ctx.room.use.of(kind, p.key):
        what = "job" if kind == "jobs" else "recording"
        raise Refusal(403, f"{what}: {ident!r} is not yours; a student sees only their own")


def zwidth_allowed(request: Request, ctx: ApiContext, session: str | None, workers: int) -> None:
    """A student's sweep: on their own sandbox, one worker, one job at a time (403, 409)."""
    p = student(request)
    if p is None or ctx.room is None:
        return
    room = ctx.room
    if session != p.sid:
        raise Refusal(403, f"session: a student's sweep runs on their own sandbox: give "
                      f'"session": "{p.sid}"')  # fmt: skip
    if workers > room.quotas.workers:
        raise Refusal(403, f"workers: a student's sweep runs on {room.quotas.workers} worker "
                      f"(asked {workers})")  # fmt: skip
    refusal = Allowance(room.use, p.key, room.quotas.jobs).job_refusal(ctx.jobs)
    if refusal is not None:  # the same rule as the student's page
        raise Refusal(409, f"job: {refusal} (POST /api/jobs/ID/cancel stops it)")


def job_started(request: Request, ctx: ApiContext, jid: str) -> None:
    """Note a student's new job."""
    p = student(request)
    if p is not None and ctx.room is not None:
        ctx.room.use.add("jobs", p.key, jid)
