"""Routes of the recordings: start and stop one on a session, list, download, read a header."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Body, Request
from fastapi import Path as PathParam
from fastapi.responses import FileResponse

from hule_viz.recording import (
    SUFFIXES,
    Recorder,
    list_recordings,
    media_type,
    read_header,
    recording_id,
)
from hule_viz.recording.format import LIVE_DECIMATE, PARTIAL
from hule_viz.server.api.context import Ctx
from hule_viz.server.api.errors import ApiError, not_found
from hule_viz.server.api.ownership import check_job, check_recording, recording_started, visible
from hule_viz.server.api.routes_sessions import SID
from hule_viz.server.api.schemas import (
    ID_PATTERN,
    ID_RE,
    RecordingInfo,
    RecordingStart,
    RecordingStarted,
)

__all__ = ["RID", "recording_path", "router"]

router = APIRouter()

RID = Annotated[
    str,
    PathParam(
        max_length=128,
        pattern=ID_PATTERN,
        description="recording id: its file name without .mcap or .hulerec (letters, digits, "
        "_ - and single dots inside; no paths)",
    ),
]


def recording_path(directory: Path, rid: str) -> Path:
    """The file of recording ``rid``, refusing anything that is not a plain name in it."""
    if len(rid) > 128 or not ID_RE.match(rid):
        raise ApiError(
            422,
            f"id: {rid[:80]!r} is not a recording id (letters, digits, _ - and single dots; "
            "no paths)",
            ("path", "id"),
        )
    root = directory.resolve()
    for suffix in SUFFIXES:
        path = (root / f"{rid}{suffix}").resolve()
        if path.parent == root and path.is_file():
            return path
    raise not_found("recording", rid)


@router.post(
    "/api/sessions/{sid}/recording",
    response_model=RecordingStarted,
    status_code=201,
    tags=["recordings"],
)
async def start_recording(
    ctx: Ctx, request: Request, sid: SID, body: Annotated[RecordingStart | None, Body()] = None
) -> dict[str, Any]:
    """Start recording (a student's token: one at a time, while the folder has room)."""
    body = body or RecordingStart.model_validate({})
    check_recording(request, ctx)
    name = body.model_dump(exclude_unset=True).get("name")
    session = ctx.sessions.get(sid)
    decimate = body.decimate or (LIVE_DECIMATE if session.info()["kind"] == "live" else 1)
    rec = Recorder(ctx.recordings_dir, decimate=decimate)
    target = rec.resolve(name)
    if name is not None and any(
        (target.parent / f"{name}{suffix}{tail}").exists()
        for suffix in SUFFIXES
        for tail in ("", PARTIAL)
    ):
        raise ApiError(409, f"name: a recording {name!r} exists already", ("body", "name"))
    path = await session.start_recording(rec, target)  # RecordingError: 409
    recording_started(request, ctx, recording_id(path.name))
    return {"recording": recording_id(path.name), "file": path.name}


@router.delete("/api/sessions/{sid}/recording", response_model=RecordingInfo, tags=["recordings"])
async def stop_recording(ctx: Ctx, sid: SID) -> dict[str, Any]:
    path = await ctx.sessions.get(sid).stop_recording()
    for item in list_recordings(path.parent):
        if item["file"] == path.name:
            return dict(item)
    raise not_found("recording", path.name)


@router.get("/api/recordings", response_model=list[RecordingInfo], tags=["recordings"])
async def recordings(ctx: Ctx, request: Request) -> list[dict[str, Any]]:
    """Finished recordings, and interrupted ones (``state`` "recoverable": ``hule-viz recover``
    turns them into a recording of everything up to the last complete chunk). A student's
    token lists their own."""
    found = await asyncio.to_thread(list_recordings, ctx.recordings_dir, include_interrupted=True)
    return visible(request, ctx, "recordings", found, lambda r: recording_id(r["file"]))


@router.get(
    "/api/recordings/{rid}",
    response_class=FileResponse,
    tags=["recordings"],
    responses={
        200: {
            "content": {"application/x-mcap": {}, "application/zip": {}},
            "description": "the file (MCAP; a format-1 recording: a .hulerec ZIP)",
        }
    },
)
async def download_recording(ctx: Ctx, request: Request, rid: RID) -> FileResponse:
    check_job(request, ctx, "recordings", rid)
    path = recording_path(ctx.recordings_dir, rid)
    return FileResponse(path, media_type=media_type(path), filename=path.name)


@router.get("/api/recordings/{rid}/header", tags=["recordings"])
async def recording_header(ctx: Ctx, request: Request, rid: RID) -> dict[str, Any]:
    check_job(request, ctx, "recordings", rid)
    path = recording_path(ctx.recordings_dir, rid)
    try:
        return dict(await asyncio.to_thread(read_header, path))  # RecordingError: 409
    except (ValueError, OSError) as exc:
        raise ApiError(409, f"recording {rid!r} is unreadable: {exc}") from exc
