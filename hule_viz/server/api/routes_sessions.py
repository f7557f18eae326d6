"""Routes of the sessions: list, create, state, parameters, run, reset, trace, delete.

The live page's session and the headless ones answer the same routes through one protocol
(:class:`~hule_viz.server.api.adapter.ApiSession`).
"""

from __future__ import annotations

import asyncio
import logging
from typing import Annotated, Any, Literal, cast

from fastapi import APIRouter, Body, Query, Request, Response
from fastapi import Path as PathParam
from pydantic import BaseModel

from hule_viz import __version__
from hule_viz.commands import RunFor, Step, parse_command
from hule_viz.config import SessionConfig, apply_params
from hule_viz.control import available_controllers
from hule_viz.errors import HuleVizError, ParamError
from hule_viz.jsonable import to_json
from hule_viz.plant_config import plant_table
from hule_viz.server.api.context import Ctx
from hule_viz.server.api.errors import ApiError
from hule_viz.server.api.ownership import check_run, may_see_session
from hule_viz.server.api.schemas import (
    MAX_RUN_S,
    CommandResult,
    Created,
    Health,
    Params,
    ParamsPatch,
    PlantTable,
    RunRequest,
    RunResult,
    SessionCreate,
    SessionInfo,
    TraceJSON,
)
from hule_viz.server.api.schemas_commands import CommandRequest, payload_dict
from hule_viz.server.api.traces import trace_response

__all__ = ["SID", "router", "session_config"]

log = logging.getLogger(__name__)

router = APIRouter()

SID = Annotated[str, PathParam(description='session id ("live": the live page\'s)', max_length=64)]


def session_config(values: dict[str, Any], base: SessionConfig) -> SessionConfig:
    """``base`` with ``values`` (parameters by the table's names) applied by
    :func:`hule_viz.config.apply_params`: a new headless session's or a sweep's configuration.

    Raises:
        ApiError: 422 naming the parameter (a plant override as ``plant_set.FIELD``) and its
            valid range.
    """
    try:
        return apply_params(base, values)
    except ParamError as exc:
        overrides = values.get("plant_set")
        if isinstance(overrides, dict) and exc.name in overrides and exc.name not in values:
            loc = ("body", "plant_set", exc.name)
            raise ApiError(422, f"plant_set.{exc.name}: {exc.message}", loc) from exc
        raise


@router.get("/api/health", response_model=Health, tags=["service"])
async def health(ctx: Ctx) -> dict[str, Any]:
    return {
        "status": "ok",
        "version": __version__,
        "live": bool(ctx.sessions.live),
        "sessions": len(ctx.sessions),
        "max_sessions": ctx.max_sessions,
        "jobs": len(ctx.jobs.list()),
        "controllers": [c for c in available_controllers() if c != "render"],
    }


@router.get("/api/sessions", response_model=list[SessionInfo], tags=["sessions"])
async def list_sessions(ctx: Ctx, request: Request) -> list[dict[str, Any]]:
    """Every session (a student's token: their own sandbox; the projector's: its session)."""
    return [s.info() for s in ctx.sessions.all() if may_see_session(request, ctx, s.id)]


@router.post("/api/sessions", response_model=Created, status_code=201, tags=["sessions"])
async def create_session(
    ctx: Ctx,
    body: Annotated[
        SessionCreate | None,  # type: ignore[valid-type]
        Body(description="left out: all defaults"),
    ] = None,
) -> dict[str, Any]:
    given: dict[str, Any] = {}
    if body is not None:
        given = cast(BaseModel, body).model_dump(exclude_unset=True)
    cfg = session_config(given, ctx.base)
    pool = ctx.sessions.pool
    try:
        hs = await asyncio.wrap_future(pool.executor.submit(pool.create, cfg))
    except HuleVizError:  # ParamError: 422, PoolFullError: 409
        raise
    except Exception as exc:  # a configuration the model or controller cannot build
        log.exception("could not build a session for %s", cfg)
        raise ApiError(
            422,
            f"model: cannot build a {cfg.model!r} session with this configuration "
            f"({type(exc).__name__}: {exc})",
            ("body", "model"),
        ) from exc
    return {"id": hs.id}


@router.get("/api/sessions/{sid}", response_model=SessionInfo, tags=["sessions"])
async def get_session(ctx: Ctx, sid: SID) -> dict[str, Any]:
    return ctx.sessions.get(sid).info()


@router.delete("/api/sessions/{sid}", status_code=204, tags=["sessions"])
async def delete_session(ctx: Ctx, sid: SID) -> Response:
    await ctx.sessions.get(sid).delete()
    return Response(status_code=204)


@router.get("/api/sessions/{sid}/params", response_model=Params, tags=["params"])
async def get_params(ctx: Ctx, sid: SID) -> dict[str, Any]:
    return await ctx.sessions.get(sid).params()


@router.patch("/api/sessions/{sid}/params", response_model=Params, tags=["params"])
async def patch_params(ctx: Ctx, sid: SID, body: ParamsPatch) -> dict[str, Any]:  # type: ignore[valid-type]
    session = ctx.sessions.get(sid)
    values = cast(BaseModel, body).model_dump(exclude_unset=True)
    applied = await session.apply(parse_command("set_params", values)) if values else {}
    params = await session.params()
    params.update({k: v for k, v in applied.items() if k in params})
    return params


@router.post("/api/sessions/{sid}/run", response_model=RunResult, tags=["sessions"])
async def run_session(ctx: Ctx, request: Request, sid: SID, body: RunRequest) -> dict[str, Any]:
    check_run(request, ctx, body.duration)
    session = ctx.sessions.get(sid)
    result = await session.apply(parse_command("run_for", {"duration": body.duration}))
    return {"id": session.id, "summary": result.get("summary"), "state": session.info()}


@router.post("/api/sessions/{sid}/reset", response_model=SessionInfo, tags=["sessions"])
async def reset_session(ctx: Ctx, sid: SID) -> dict[str, Any]:
    session = ctx.sessions.get(sid)
    await session.apply(parse_command("reset"))
    return session.info()


@router.post("/api/sessions/{sid}/commands", response_model=CommandResult, tags=["sessions"])
async def send_command(
    ctx: Ctx, request: Request, sid: SID, body: CommandRequest
) -> dict[str, Any]:
    """Any command of the command model: the same a recording's events and the page send."""
    session = ctx.sessions.get(sid)
    try:
        cmd = parse_command(body.kind, payload_dict(body))
    except ParamError as exc:
        loc = ("body", "payload", exc.name)
        raise ApiError(422, f"payload.{exc.name}: {exc.message}", loc) from exc
    if isinstance(cmd, RunFor):
        check_run(request, ctx, cmd.duration)
    elif isinstance(cmd, Step):
        cfg = await session.config()
        check_run(request, ctx, cmd.n * float(cfg.plant.T))
    result = await session.apply(cmd)
    return {"id": session.id, "kind": body.kind, "result": result, "state": session.info()}


@router.get("/api/plant", response_model=PlantTable, tags=["service"])
async def plant() -> dict[str, Any]:
    """The plant profiles (``plant``) and every plant field (``plant_set``), as
    ``hule-viz plant --json``."""
    return dict(to_json(plant_table()))


@router.get(
    "/api/sessions/{sid}/trace",
    tags=["sessions"],
    response_model=TraceJSON,
    responses={200: {"content": {"text/csv": {}}, "description": "JSON or CSV rows"}},
)
async def get_trace(
    ctx: Ctx,
    sid: SID,
    format: Annotated[Literal["json", "csv"], Query(description="json or csv")] = "json",
    decimate: Annotated[
        int, Query(ge=1, le=1_000_000, description="keep every n-th control-rate row")
    ] = 1,
    seconds: Annotated[
        float | None,
        Query(gt=0.0, le=MAX_RUN_S, allow_inf_nan=False, description="only the last S [s]"),
    ] = None,
    channels: Annotated[
        str | None,
        Query(
            max_length=2000,
            pattern=r"[A-Za-z0-9_]",  # at least one name
            description="comma-separated channels or columns (x, x0, f_c); one the trace "
            "does not have: 404",
        ),
    ] = None,
) -> Response:
    columns, data = await ctx.sessions.get(sid).trace(seconds, decimate, channels)
    # formatting a long trace takes a while: not on the event loop
    return await asyncio.to_thread(trace_response, columns, data, format, decimate)
