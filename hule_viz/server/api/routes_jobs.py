"""Routes of the background jobs: Z-width sweeps started, followed and cancelled.

A sweep runs in the job manager (:mod:`hule_viz.server.jobs`); ``GET /api/jobs/{job}`` (and
its older name ``GET /api/zwidth/{job}``) shows its progress and, while it runs, the points
finished so far.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Annotated, Any, cast

from fastapi import APIRouter, Request
from fastapi import Path as PathParam

from hule_viz.analysis.zwidth import ZwidthSettings, settings_for_session
from hule_viz.jsonable import to_json
from hule_viz.server.api.context import ApiContext, Ctx
from hule_viz.server.api.errors import not_found
from hule_viz.server.api.ownership import check_job, job_started, visible, zwidth_allowed
from hule_viz.server.api.routes_sessions import session_config
from hule_viz.server.api.schemas import (
    ZW_SESSION_PARAMS,
    JobCreated,
    JobInfo,
    ZwidthBase,
    ZwidthRequest,
)
from hule_viz.server.jobs import Job, JobProgress

__all__ = ["router"]

router = APIRouter()

JobId = Annotated[str, PathParam(max_length=64, description="job id")]


def _job(ctx: ApiContext, jid: str) -> Job:
    try:
        return ctx.jobs.get(jid)
    except KeyError:
        raise not_found("job", jid, [j.id for j in ctx.jobs.list()]) from None


async def _sweep_settings(ctx: ApiContext, body: ZwidthBase) -> dict[str, Any]:
    """What the sweep runs with. Only model, t_f, controller given: those (the paper's trial
    otherwise). A session named, or any other session parameter given: the trial of that
    configuration (the named session's current one, else the defaults, with the body's
    parameters on top; :func:`~hule_viz.analysis.zwidth.settings_for_session`)."""
    given = body.model_dump(exclude_unset=True)
    own: dict[str, Any] = {k: given[k] for k in ("model", "t_f", "controller") if k in given}
    extra = {k: given[k] for k in ZW_SESSION_PARAMS if k in given}
    coarse = body.coarse if body.coarse > body.resolution else 0.0
    search = ZwidthSettings(energy=body.energy, rel_tol=body.resolution, coarse=coarse)
    if body.session is None and not extra:
        out: dict[str, Any] = {"model": body.model, "t_f": body.t_f, "controller": "", **own}
        if out["model"] == "paddle":
            out["controller"] = ""  # the paddle renders the wall directly (its own controller)
        trial = {k: out[k] for k in ("model", "t_f", "controller")}
        return {**out, "settings": dataclasses.replace(search, **trial)}
    base = ctx.base if body.session is None else await ctx.sessions.get(body.session).config()
    s = settings_for_session(session_config({**extra, **own}, base), search)
    return {"model": s.model, "t_f": s.t_f, "controller": s.controller, "settings": s}


@router.post("/api/zwidth", response_model=JobCreated, status_code=202, tags=["jobs"])
async def start_zwidth(ctx: Ctx, req: Request, request: ZwidthRequest) -> dict[str, Any]:  # type: ignore[valid-type]
    """Start a sweep as a job: ``GET /api/jobs/{job}`` shows its progress (after every trial)
    and the points found so far; ``POST /api/jobs/{job}/cancel`` stops it. A student's token:
    on their own sandbox, one worker, one sweep at a time."""
    body = cast(ZwidthBase, request)
    zwidth_allowed(req, ctx, body.session, int(body.workers or 1))
    sweep = ctx.zwidth
    settings = await _sweep_settings(ctx, body)
    shown = {k: settings[k] for k in ("model", "t_f", "controller")}

    def work(progress: JobProgress) -> dict[str, Any]:
        points: list[dict[str, Any]] = []
        bands: dict[float, dict[str, Any]] = {}
        lock = threading.Lock()

        def publish() -> None:
            partial = {"element": body.element, **shown, "points": list(points),
                       "bands": [bands[v] for v in sorted(bands)], "partial": True}  # fmt: skip
            progress.publish(dict(to_json(partial)))

        def on_point(value: float, k_max: Any, k_max_stable: Any) -> None:
            with lock:
                points.append({"value": value, "k_max": k_max, "k_max_stable": k_max_stable})
                points.sort(key=lambda p: float(p["value"]))
                publish()

        def on_band(band: dict[str, Any]) -> None:  # each value after each pass
            with lock:
                bands[float(band["value"])] = dict(band)
                publish()

        result = sweep(
            element=body.element,
            values=body.values,
            workers=body.workers,
            progress=progress,
            on_point=on_point,
            on_band=on_band,
            cancel=progress.cancelled,
            **settings,
        )
        return dict(to_json(result))

    params = {**body.model_dump(exclude_unset=True), **shown}
    job = ctx.jobs.submit("zwidth", params, work)  # PoolFullError: 409
    job_started(req, ctx, job.id)
    return {"job": job.id}


@router.get("/api/zwidth", response_model=list[JobInfo], tags=["jobs"])
async def list_zwidth(ctx: Ctx, request: Request) -> list[dict[str, Any]]:
    jobs = visible(request, ctx, "jobs", ctx.jobs.list(), lambda j: j.id)
    return [to_json(j.to_dict()) for j in jobs if j.kind == "zwidth"]


@router.get("/api/zwidth/{job}", response_model=JobInfo, tags=["jobs"])
async def get_zwidth(ctx: Ctx, request: Request, job: JobId) -> dict[str, Any]:
    found = _job(ctx, job)
    check_job(request, ctx, "jobs", job)
    return dict(to_json(found.to_dict()))


@router.get("/api/jobs", response_model=list[JobInfo], tags=["jobs"])
async def list_jobs(ctx: Ctx, request: Request) -> list[dict[str, Any]]:
    """Every job (a student's token: their own)."""
    jobs = visible(request, ctx, "jobs", ctx.jobs.list(), lambda j: j.id)
    return [to_json(j.to_dict()) for j in jobs]


@router.get("/api/jobs/{job}", response_model=JobInfo, tags=["jobs"])
async def get_job(ctx: Ctx, request: Request, job: JobId) -> dict[str, Any]:
    found = _job(ctx, job)
    check_job(request, ctx, "jobs", job)
    return dict(to_json(found.to_dict()))


@router.post("/api/jobs/{job}/cancel", response_model=JobInfo, tags=["jobs"])
async def cancel_job(ctx: Ctx, request: Request, job: JobId) -> dict[str, Any]:
    """Ask a queued or running job to stop (a finished one is answered as it is); a student's
    token stops only their own."""
    _job(ctx, job)
    check_job(request, ctx, "jobs", job)
    return dict(to_json(ctx.jobs.cancel(job).to_dict()))
