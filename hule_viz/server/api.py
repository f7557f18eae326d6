"""The HTTP API (FastAPI; OpenAPI and a try-it page at ``/docs``).

Endpoints (DESIGN.md "Public surface"; parameter names as on the command line)::

    GET    /api/health
    GET    /api/sessions                       the sessions; the live page's one is "live"
    POST   /api/sessions                       create a headless session -> {"id": ...}
    GET    /api/sessions/{id}                  state: sim time, diverged, passive, ...
    DELETE /api/sessions/{id}                  free a headless session
    GET    /api/sessions/{id}/params           the live parameters
    PATCH  /api/sessions/{id}/params           change any subset of them
    POST   /api/sessions/{id}/run              {"duration": s}: advance (headless: in a worker)
    POST   /api/sessions/{id}/reset            back to the scenario's start
    GET    /api/sessions/{id}/trace            ?format=json|csv&decimate=N&seconds=S&channels=..
    POST   /api/sessions/{id}/recording        start recording (the session is reset)
    DELETE /api/sessions/{id}/recording        stop; the recording's id
    POST   /api/zwidth                         start a Z-width sweep -> {"job": ...}
    GET    /api/zwidth, /api/zwidth/{job}      progress and result
    GET    /api/recordings                     finished recordings
    GET    /api/recordings/{id}                download (a ZIP archive, see hule_viz.recording)
    GET    /api/recordings/{id}/header         its header (JSON)

Input is checked before anything runs: NaN, infinities, out-of-range, wrong types, missing and
unknown fields are answered 422 with the parameter named (``message`` says it in one line;
``detail`` lists each error with its location). JSON has no infinity: ``gamma`` takes the
string ``"inf"`` for "adaptation frozen", and every non-finite number in a response is the
string ``"inf"``, ``"-inf"`` or ``"nan"``. Unknown ids are 404, busy or conflicting states 409,
a live page that is not running 503.

The server binds 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import math
import os
import re
import threading
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import Body, FastAPI, Query, Request
from fastapi import Path as PathParam
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, PlainTextResponse, Response
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
)
from starlette.exceptions import HTTPException as StarletteHTTPException

from hule_viz import __version__
from hule_viz.config import ControllerName, Element, Scenario, SessionConfig
from hule_viz.control import UnknownController, available_controllers
from hule_viz.params import PARAMS, ParamError
from hule_viz.recording import (
    CHANNEL_UNITS,
    DEFAULT_DIR,
    SUFFIX,
    Recorder,
    RecordingError,
    list_recordings,
    to_json,
)
from hule_viz.server.jobs import (
    HeadlessSession,
    JobManager,
    PoolFullError,
    SessionBusyError,
    SessionPool,
)

__all__ = ["LIVE_ID", "ApiServer", "cli_api", "create_app"]

log = logging.getLogger(__name__)

LIVE_ID = "live"
"""Id of the live page's shared session."""

MAX_TRACE_VALUES = 4_000_000
"""Most numbers one trace response carries (rows x columns); ask for a larger decimate."""

MAX_RUN_S = 3600.0
"""Longest single POST /run [s] of simulated time."""

LIVE_TIMEOUT_S = 10.0
"""How long a request waits for the live loop to apply a command [s]."""

ID_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_-]*(\.[A-Za-z0-9_-]+)*$"
"""Recording names and ids: letters, digits, _ and -, single dots inside; no paths."""
_ID_RE = re.compile(ID_PATTERN)

_UNSET: Any = None  # a field left out of a PATCH (an explicit null is refused)

BODY = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


def _integral(v: Any) -> Any:
    # JSON Schema counts 56.0 as an integer; strict mode would not
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return v


Int = Annotated[int, BeforeValidator(_integral)]
"""An integer; a float with no fractional part (56.0) is accepted, booleans and "56" are not."""


# ---------------------------------------------------------------------------- models
def _p(name: str, default: Any = _UNSET) -> Any:
    """A Field for parameter ``name`` with the unit and range from hule_viz.params."""
    s = PARAMS[name]
    return Field(
        default, ge=s.lo, le=s.hi, description=f"{s.doc} [{s.unit}], range [{s.lo:g}, {s.hi:g}]"
    )


def _vec(name: str) -> Any:
    s = PARAMS[name]
    return Annotated[
        list[Annotated[float, Field(ge=s.lo, le=s.hi)]],
        Field(
            min_length=s.size,
            max_length=s.size,
            description=f"{s.doc}, {s.size} values x, y, z, rx, ry, rz [{s.unit}], "
            f"each in [{s.lo:g}, {s.hi:g}]",
        ),
    ]


KdList = _vec("K_d")
BdList = _vec("B_d")
GammaValue = Annotated[
    Annotated[float, Field(ge=PARAMS["gamma"].lo, le=PARAMS["gamma"].hi)] | Literal["inf"],
    Field(
        description=f"NAL adaptation gain (Lemma 1) [-], range [{PARAMS['gamma'].lo:g}, "
        f'{PARAMS["gamma"].hi:g}], or the string "inf": adaptation frozen'
    ),
]
ModelName = Literal["hule7", "paddle"]


class ParamsPatch(BaseModel):
    """Any subset of the live parameters; fields left out are unchanged (null is refused)."""

    model_config = BODY

    k_e: float = _p("k_e")
    b_e: float = _p("b_e")
    m_d: float = _p("m_d")
    element: Element = Field(_UNSET, description="damping element of the wall")
    z_e: float = _p("z_e")
    f_d: float = _p("f_d")
    K_d: KdList = Field(_UNSET)  # type: ignore[valid-type]
    B_d: BdList = Field(_UNSET)  # type: ignore[valid-type]
    gamma: GammaValue = Field(_UNSET)
    t_f: float = _p("t_f")
    controller: ControllerName = Field(_UNSET, description="switches live")
    scenario: Scenario = Field(_UNSET, description="changing it resets the session")


class Params(BaseModel):
    """The live parameters of a session."""

    k_e: float = Field(description="wall stiffness [N/m]")
    b_e: float = Field(description="virtual damping [Ns/m]")
    m_d: float = Field(description="varying virtual mass [kg]")
    element: str = Field(description="damping element: none, damping, mass, tdpa")
    z_e: float = Field(description="wall position along its normal [m]")
    f_d: float = Field(description="desired contact force [N]")
    K_d: list[float] = Field(description="desired stiffness diagonal [N/m x3, Nm/rad x3]")
    B_d: list[float] = Field(description="desired damping diagonal [Ns/m x3, Nms/rad x3]")
    gamma: float | Literal["inf"] = Field(description='NAL gain [-] or "inf" (frozen)')
    t_f: float = Field(description="segment duration [s] (from the next reset)")
    controller: str
    scenario: str


class SessionCreate(BaseModel):
    """A headless session: the scenario and any parameters (left out: the defaults)."""

    model_config = BODY

    model: ModelName = Field("hule7", description="MJCF model")
    scenario: Scenario = Field("wall", description="wall, square or free")
    controller: ControllerName = Field("vdc", description="vdc, impedance, nabic, mfai")
    t_f: float = _p("t_f")
    t_reg: float = Field(_UNSET, ge=0.0, le=30.0, description="joint regulation time [s]")
    q_offset: float = Field(
        _UNSET, ge=-1.0, le=1.0, description="random initial joint offset [rad]"
    )
    seed: Int = Field(_UNSET, ge=0, le=2**32 - 1, description="random seed")
    delay: Int = Field(_UNSET, ge=0, le=100, description="measurement delay [samples]")
    k_e: float = _p("k_e")
    element: Element = Field(_UNSET, description="damping element of the wall")
    b_e: float = _p("b_e")
    m_d: float = _p("m_d")
    z_e: float = _p("z_e")
    f_d: float = _p("f_d")
    K_d: KdList = Field(_UNSET)  # type: ignore[valid-type]
    B_d: BdList = Field(_UNSET)  # type: ignore[valid-type]
    gamma: GammaValue = Field(_UNSET)


class Created(BaseModel):
    id: str


class SessionInfo(BaseModel):
    """State of one session."""

    id: str
    kind: Literal["live", "headless"]
    t: float = Field(description="sim time [s]")
    t_end: float = Field(description="end of the scenario [s]")
    diverged: bool
    reason: str = Field(description="why it diverged ('' if not)")
    passive: bool = Field(description="min E_c >= -eps so far")
    in_contact: bool
    E_c: float | str = Field(description="wall energy E_c (eq. 27) [J]")
    E_min: float | str = Field(description="lowest E_c so far [J]")
    eps: float | str = Field(description="passivity tolerance [J]")
    f_c: float | str = Field(description="contact force [N]")
    busy: bool = Field(description="a run or another operation holds the session")
    trace_rows: int | None = Field(None, description="trace rows kept")
    recording: str | None = Field(None, description="file being recorded, if any")
    paused: bool | None = Field(None, description="live only")
    realtime_factor: float | None = Field(None, description="live only: sim time / wall time")
    lateness_p99_ms: float | None = Field(None, description="live only: tick lateness [ms]")
    params: Params


class RunRequest(BaseModel):
    model_config = BODY

    duration: float = Field(
        gt=0.0, le=MAX_RUN_S, description=f"simulated time to advance [s], (0, {MAX_RUN_S:g}]"
    )


class RunResult(BaseModel):
    id: str
    summary: dict[str, Any] | None = Field(
        None, description="headless: the run summary (as `hule-viz run --json`)"
    )
    state: SessionInfo


class TraceJSON(BaseModel):
    columns: list[str]
    units: dict[str, str]
    decimate: int
    rows: int
    data: list[list[float | str]] = Field(description="rows of values, one per kept sample")


class RecordingStart(BaseModel):
    model_config = BODY

    name: str = Field(
        _UNSET,
        min_length=1,
        max_length=100,
        pattern=ID_PATTERN,
        description="file name without suffix (letters, digits, _ - .); default: time-stamped",
    )
    decimate: Int = Field(1, ge=1, le=1000, description="store every n-th trace row")


class RecordingStarted(BaseModel):
    recording: str = Field(description="id it will have in /api/recordings")
    file: str


class RecordingInfo(BaseModel):
    id: str
    file: str
    size_bytes: int
    modified_utc: str
    scenario: str | None = None
    controller: str | None = None
    model: str | None = None
    rows: int | None = None
    events: int | None = None
    duration_s: float | None = None
    source: str | None = None
    started_utc: str | None = None
    error: str | None = None


ZW_RANGE = {"damping": "b_e", "mass": "m_d", "tdpa": "tdpa_alpha_max"}


class ZwidthRequest(BaseModel):
    """A Z-width sweep (as ``hule-viz zwidth``)."""

    model_config = BODY

    element: Literal["damping", "mass", "tdpa"] = Field(description="damping element swept")
    values: list[float] | None = Field(
        None,
        min_length=1,
        max_length=64,
        description="element values (b_e [Ns/m], m_d [kg] or TDPA alpha_max [Ns/m]); "
        "null: the paper's",
    )
    model: ModelName = Field("hule7")
    t_f: float = _p("t_f", 5.0)
    workers: Int = Field(1, ge=1, le=max(1, min(64, os.cpu_count() or 1)), description="processes")

    @field_validator("values")
    @classmethod
    def _in_range(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        element = info.data.get("element")
        if v is None or element not in ZW_RANGE:
            return v
        spec = PARAMS[ZW_RANGE[element]]
        for i, x in enumerate(v):
            if not (spec.lo <= x <= spec.hi):
                raise ValueError(
                    f"values[{i}] = {x:g} out of range for element {element!r}: {spec.describe()}"
                )
        return v


class JobCreated(BaseModel):
    job: str


class JobInfo(BaseModel):
    job: str
    kind: str
    status: Literal["queued", "running", "done", "failed"]
    progress: float = Field(ge=0.0, le=1.0, description="fraction done")
    params: dict[str, Any]
    created_utc: str | None
    started_utc: str | None
    finished_utc: str | None
    wall_time_s: float | None = Field(description="[s]")
    result: dict[str, Any] | None = Field(description="as `hule-viz zwidth --json`")
    error: str | None


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    live: bool = Field(description="a live page's session is attached")
    sessions: int
    max_sessions: int
    jobs: int
    controllers: list[str]


# ---------------------------------------------------------------------------- errors
class ApiError(Exception):
    """An error answered with ``status`` and a message naming the parameter."""

    def __init__(self, status: int, message: str, loc: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
        self.loc = loc


def _loc_text(loc: Any) -> str:
    """``("body", "K_d", 3, "constrained-float")`` -> ``"K_d[3]"``: the parameter, indices."""
    items = list(loc)
    if items and items[0] in ("body", "query", "path", "header"):
        items = items[1:]
    if not items or isinstance(items[0], int):  # the body itself (or a position in its text)
        return "body"
    text = str(items[0])
    for item in items[1:]:
        if isinstance(item, int):
            text += f"[{item}]"
        else:
            break  # a union member's tag, not a name
    return text


def _validation_response(errors: list[dict[str, Any]]) -> JSONResponse:
    lines = [f"{_loc_text(e.get('loc', ()))}: {e.get('msg', 'invalid')}" for e in errors]
    detail = jsonable_encoder(errors, custom_encoder={Exception: str})
    content = {"message": "; ".join(dict.fromkeys(lines)), "detail": detail}
    return JSONResponse(status_code=422, content=to_json(content))


def _param_error(exc: ParamError, where: str = "body") -> ApiError:
    return ApiError(422, str(exc), (where, exc.name))


def _install_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _on_validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        return _validation_response(list(exc.errors()))

    @app.exception_handler(ApiError)
    async def _on_api_error(_: Request, exc: ApiError) -> JSONResponse:
        content: dict[str, Any] = {"message": exc.message, "detail": exc.message}
        if exc.status == 422:
            content["detail"] = [{"loc": list(exc.loc), "msg": exc.message, "type": "value_error"}]
        return JSONResponse(status_code=exc.status, content=content)

    @app.exception_handler(StarletteHTTPException)
    async def _on_http_error(_: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code in (204, 304):
            return Response(status_code=exc.status_code, headers=exc.headers)
        return JSONResponse(
            status_code=exc.status_code,
            content={"message": str(exc.detail), "detail": exc.detail},
            headers=exc.headers,
        )

    @app.exception_handler(RecordingError)
    async def _on_recording_error(_: Request, exc: RecordingError) -> JSONResponse:
        return JSONResponse(status_code=409, content={"message": str(exc), "detail": str(exc)})

    @app.exception_handler(ParamError)
    async def _on_param_error(_: Request, exc: ParamError) -> JSONResponse:
        err = _param_error(exc)
        return JSONResponse(
            status_code=422,
            content={
                "message": err.message,
                "detail": [{"loc": list(err.loc), "msg": err.message, "type": "value_error"}],
            },
        )


def _not_found(what: str, ident: str, valid: list[str] | None = None) -> ApiError:
    tail = f"; known: {', '.join(valid[:20])}" if valid else ""
    return ApiError(404, f"no {what} {ident!r}{tail}", ("path", "id"))


# ---------------------------------------------------------------------------- the live session
class _Live:
    """The live page's runtime seen as a session (commands go through its queue)."""

    def __init__(self, runtime: Any) -> None:
        self.rt = runtime
        self.recorder: Recorder | None = None

    def state(self) -> dict[str, Any]:
        return dict(self.rt.state())

    def params(self) -> dict[str, Any]:
        fn = getattr(self.rt, "params", None)
        p = fn() if callable(fn) else self.state().get("params", {})
        return dict(p)

    async def command(self, kind: str, timeout: float = LIVE_TIMEOUT_S, **payload: Any) -> Any:
        from hule_viz.server.runtime import RuntimeStoppedError

        if not getattr(self.rt, "running", True):
            raise ApiError(503, "the live session is not running")
        fut = self.rt.submit(kind, **payload)  # ParamError: 422
        seen: dict[str, Any] = {}
        # the state published before the command took effect (read when its result arrives)
        fut.add_done_callback(lambda _: seen.setdefault("state", getattr(self.rt, "status", None)))
        try:
            result = await asyncio.wait_for(asyncio.wrap_future(fut), timeout)
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 1.0
            while getattr(self.rt, "status", None) is seen.get("state") and loop.time() < deadline:
                await asyncio.sleep(0.001)  # answer with the state that includes the command
            return result
        except TimeoutError as exc:
            raise ApiError(
                503, f"the live session did not apply '{kind}' within {timeout:g} s"
            ) from exc
        except RuntimeStoppedError as exc:
            raise ApiError(503, f"the live session stopped: {exc}") from exc


# ---------------------------------------------------------------------------- helpers
def _session_cfg(body: SessionCreate) -> SessionConfig:
    d = body.model_dump(exclude_unset=True)
    cfg = SessionConfig(model=body.model, scenario=body.scenario, controller=body.controller)
    for key in ("t_f", "t_reg", "q_offset", "seed"):
        if key in d:
            setattr(cfg, key, d[key])
    for key in ("k_e", "element", "b_e", "m_d", "z_e"):
        if key in d:
            setattr(cfg.env, key, d[key])
    if "f_d" in d:
        cfg.impedance.f_d = d["f_d"]
    for key in ("K_d", "B_d"):
        if key in d:
            setattr(cfg.impedance, key, np.asarray(d[key], dtype=float))
    if "gamma" in d:
        cfg.vdc.gamma = math.inf if d["gamma"] == "inf" else d["gamma"]
    if "delay" in d:
        cfg.plant.delay = d["delay"]
    return cfg.validate()


def _patch_kwargs(body: ParamsPatch) -> dict[str, Any]:
    kw = body.model_dump(exclude_unset=True)
    if kw.get("gamma") == "inf":
        kw["gamma"] = math.inf
    return kw


def _check_controller(name: str | None) -> None:
    if name is None:
        return
    avail = available_controllers()
    if name not in avail:
        raise ApiError(
            422,
            f"controller: {name!r} is not available in this build; available: {', '.join(avail)}",
            ("body", "controller"),
        )


def _info_headless(hs: HeadlessSession) -> dict[str, Any]:
    st = dict(hs.status)
    return {
        "id": hs.id,
        "kind": "headless",
        **{k: to_json(st[k]) for k in ("t", "t_end", "E_c", "E_min", "eps", "f_c")},
        "diverged": st["diverged"],
        "reason": st["reason"],
        "passive": st["passive"],
        "in_contact": st["in_contact"],
        "busy": bool(hs.busy),
        "trace_rows": st["trace_rows"],
        "recording": st["recording"],
        "params": to_json(st["params"]),
    }


def _info_live(live: _Live) -> dict[str, Any]:
    st = live.state()
    rec = live.recorder
    return {
        "id": LIVE_ID,
        "kind": "live",
        **{k: to_json(st.get(k, 0.0)) for k in ("t", "t_end", "E_c", "E_min", "eps", "f_c")},
        "diverged": bool(st.get("diverged", False)),
        "reason": str(st.get("reason", "")),
        "passive": bool(st.get("passive", True)),
        "in_contact": bool(st.get("in_contact", False)),
        "busy": False,
        "trace_rows": st.get("steps"),
        "recording": str(rec.path) if rec is not None and rec.active else None,
        "paused": st.get("paused"),
        "realtime_factor": _finite_or_none(st.get("realtime_factor")),
        "lateness_p99_ms": _finite_or_none(st.get("lateness_p99_ms")),
        "params": to_json(live.params()),
    }


def _finite_or_none(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _select(columns: list[str], channels: str | None) -> list[int] | None:
    """Column indices for a comma-separated list of channel or column names (None: all)."""
    if channels is None:
        return None
    idx: list[int] = []
    for name in (c.strip() for c in channels.split(",")):
        if not name:
            continue
        if name in columns:
            idx.append(columns.index(name))
            continue
        comp = [i for i, c in enumerate(columns) if c.rstrip("0123456789") == name and c != name]
        if not comp:
            chans = sorted({c.rstrip("0123456789") for c in columns} | set(columns))
            raise ApiError(
                422,
                f"channels: unknown channel {name!r}; valid: {', '.join(chans)}",
                ("query", "channels"),
            )
        idx.extend(comp)
    if not idx:
        raise ApiError(422, "channels: name at least one channel", ("query", "channels"))
    return list(dict.fromkeys(idx))


def _units(columns: list[str]) -> dict[str, str]:
    out = {}
    for c in columns:
        base = c if c in CHANNEL_UNITS else c.rstrip("0123456789")
        out[c] = CHANNEL_UNITS.get(base, "")
    return out


def _trace_response(columns: list[str], data: np.ndarray, fmt: str, decimate: int) -> Response:
    if fmt == "csv":
        head = ",".join(columns) + "\n"
        body = "".join(",".join(map(repr, r)) + "\n" for r in data.tolist())
        return PlainTextResponse(head + body, media_type="text/csv")
    rows: Any = data.tolist() if np.isfinite(data).all() else to_json(data)
    content = {
        "columns": columns,
        "units": _units(columns),
        "decimate": decimate,
        "rows": len(data),
        "data": rows,
    }
    return Response(json.dumps(content, allow_nan=False), media_type="application/json")


def _check_size(rows: int, cols: int, decimate: int) -> None:
    values = math.ceil(rows / decimate) * cols
    if values > MAX_TRACE_VALUES:
        need = math.ceil(rows * cols / MAX_TRACE_VALUES)
        raise ApiError(
            422,
            f"decimate: {decimate} would return {values} values (max {MAX_TRACE_VALUES}); "
            f"use decimate >= {need}, fewer seconds or fewer channels",
            ("query", "decimate"),
        )


def _recording_path(directory: Path, rid: str) -> Path:
    """The file of recording ``rid``, refusing anything that is not a plain name in it."""
    if len(rid) > 128 or not _ID_RE.match(rid):
        raise ApiError(
            422,
            f"id: {rid[:80]!r} is not a recording id (letters, digits, _ - and single dots; "
            "no paths)",
            ("path", "id"),
        )
    root = directory.resolve()
    path = (root / f"{rid}{SUFFIX}").resolve()
    if path.parent != root or not path.is_file():
        raise _not_found("recording", rid)
    return path


def _load_zwidth() -> Callable[..., dict[str, Any]]:
    try:
        from hule_viz.analysis.zwidth import run_zwidth
    except ImportError as exc:
        raise ApiError(503, f"Z-width sweeps are not available in this build ({exc})") from exc
    return run_zwidth


# ---------------------------------------------------------------------------- the app
SID = Annotated[str, PathParam(description='session id ("live": the live page\'s)', max_length=64)]
RID = Annotated[
    str,
    PathParam(
        max_length=128,
        pattern=ID_PATTERN,
        description="recording id: its file name without .hulerec (letters, digits, _ - and "
        "single dots inside; no paths)",
    ),
]


def create_app(
    runtime: Any = None,
    *,
    recordings_dir: str | Path = DEFAULT_DIR,
    max_sessions: int = 16,
    workers: int = 2,
    trace_rows: int = 200_000,
    zwidth: Callable[..., dict[str, Any]] | None = None,
) -> FastAPI:
    """The FastAPI app.

    Args:
        runtime: the live page's LiveRuntime, listed as session "live" (None: headless only).
        recordings_dir: where recordings are written and listed.
        max_sessions: headless sessions kept at once (least recently used idle one evicted).
        workers: threads that run headless sessions in parallel.
        trace_rows: trace rows each headless session keeps (a rolling window).
        zwidth: the sweep function (default: ``hule_viz.analysis.zwidth.run_zwidth``).
    """
    pool = SessionPool(max_sessions=max_sessions, workers=workers, trace_rows=trace_rows)
    jobs = JobManager(workers=1)
    rec_dir = Path(recordings_dir)
    live = _Live(runtime) if runtime is not None else None

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        yield
        if live is not None and live.recorder is not None and live.recorder.active:
            with contextlib.suppress(RecordingError):
                live.recorder.stop()
        await asyncio.to_thread(pool.shutdown)
        jobs.shutdown()

    app = FastAPI(
        title="hule_viz",
        version=__version__,
        description=(__doc__ or "").split("\n\n", 1)[1].replace("::", ":"),
        lifespan=lifespan,
    )
    app.state.pool = pool
    app.state.jobs = jobs
    app.state.live = live
    app.state.recordings_dir = rec_dir
    _install_handlers(app)

    def headless(sid: str) -> HeadlessSession:
        try:
            return pool.get(sid)
        except KeyError:
            known = [LIVE_ID] * (live is not None) + [h.id for h in pool.list()]
            raise _not_found("session", sid, known) from None

    async def locked(
        hs: HeadlessSession, fn: Callable[[HeadlessSession], Any], what: str, long: bool = False
    ) -> Any:
        try:
            if long:
                fut = pool.executor.submit(pool.locked, hs, fn, what=what, timeout=5.0)
                return await asyncio.wrap_future(fut)
            return await asyncio.to_thread(pool.locked, hs, fn, what=what, timeout=30.0)
        except SessionBusyError as exc:
            raise ApiError(409, str(exc)) from exc
        except (ApiError, ParamError, RecordingError):
            raise
        except UnknownController as exc:
            raise ApiError(422, str(exc), ("body", "controller")) from exc
        except Exception as exc:  # a failure inside the session: report it, do not hide it
            log.exception("session %s: %s failed", hs.id, what)
            raise ApiError(
                422, f"{what}: the session could not apply this ({type(exc).__name__}: {exc})"
            ) from exc

    # ------------------------------------------------------------------ health
    @app.get("/api/health", response_model=Health, tags=["service"])
    async def health() -> dict[str, Any]:
        return {
            "status": "ok",
            "version": __version__,
            "live": live is not None,
            "sessions": len(pool) + (live is not None),
            "max_sessions": max_sessions,
            "jobs": len(jobs.list()),
            "controllers": [c for c in available_controllers() if c != "render"],
        }

    # ------------------------------------------------------------------ sessions
    @app.get("/api/sessions", response_model=list[SessionInfo], tags=["sessions"])
    async def list_sessions() -> list[dict[str, Any]]:
        out = [_info_live(live)] if live is not None else []
        return out + [_info_headless(hs) for hs in pool.list()]

    @app.post("/api/sessions", response_model=Created, status_code=201, tags=["sessions"])
    async def create_session(
        body: Annotated[SessionCreate | None, Body(description="left out: all defaults")] = None,
    ) -> dict[str, Any]:
        body = body or SessionCreate.model_validate({})
        _check_controller(body.controller)
        cfg = _session_cfg(body)  # ParamError: 422
        try:
            fut = pool.executor.submit(pool.create, cfg)
            hs = await asyncio.wrap_future(fut)
        except PoolFullError as exc:
            raise ApiError(409, str(exc)) from exc
        except UnknownController as exc:
            raise ApiError(422, str(exc), ("body", "controller")) from exc
        except ParamError:
            raise
        except Exception as exc:  # a configuration the model or controller cannot build
            log.exception("could not build a session for %s", body.model_dump(exclude_unset=True))
            raise ApiError(
                422,
                f"model: cannot build a {body.model!r} session with this configuration "
                f"({type(exc).__name__}: {exc})",
                ("body", "model"),
            ) from exc
        return {"id": hs.id}

    @app.get("/api/sessions/{sid}", response_model=SessionInfo, tags=["sessions"])
    async def get_session(sid: SID) -> dict[str, Any]:
        if sid == LIVE_ID and live is not None:
            return _info_live(live)
        return _info_headless(headless(sid))

    @app.delete("/api/sessions/{sid}", status_code=204, tags=["sessions"])
    async def delete_session(sid: SID) -> Response:
        if sid == LIVE_ID and live is not None:
            raise ApiError(409, "the live session cannot be deleted")
        hs = headless(sid)

        def drop(h: HeadlessSession) -> None:
            if h.recorder is not None and h.recorder.active:
                h.recorder.stop()
            with contextlib.suppress(KeyError):
                pool.remove(h.id)

        await locked(hs, drop, "delete")
        return Response(status_code=204)

    @app.get("/api/sessions/{sid}/params", response_model=Params, tags=["params"])
    async def get_params(sid: SID) -> dict[str, Any]:
        if sid == LIVE_ID and live is not None:
            return to_json(live.params())
        hs = headless(sid)
        return to_json(await locked(hs, lambda h: h.session.params(), "params"))

    @app.patch("/api/sessions/{sid}/params", response_model=Params, tags=["params"])
    async def patch_params(sid: SID, body: ParamsPatch) -> dict[str, Any]:
        kw = _patch_kwargs(body)
        _check_controller(kw.get("controller"))
        if sid == LIVE_ID and live is not None:
            applied = await live.command("set_params", **kw) if kw else {}
            params = live.params()
            params.update(applied or {})
            return to_json(params)
        hs = headless(sid)

        def apply(h: HeadlessSession) -> dict[str, Any]:
            if kw:
                if h.recorder is not None and h.recorder.active:
                    h.recorder.apply("set_params", source="api", **kw)
                else:
                    h.session.set_params(**kw)
            return h.session.params()

        return to_json(await locked(hs, apply, "params"))

    @app.post("/api/sessions/{sid}/run", response_model=RunResult, tags=["sessions"])
    async def run_session(sid: SID, body: RunRequest) -> dict[str, Any]:
        if sid == LIVE_ID and live is not None:
            await live.command(
                "run_for", timeout=LIVE_TIMEOUT_S + 20.0 * body.duration, duration=body.duration
            )
            return {"id": LIVE_ID, "summary": None, "state": _info_live(live)}
        hs = headless(sid)

        def run(h: HeadlessSession) -> dict[str, Any]:
            s = h.session
            if h.recorder is not None and h.recorder.active:
                h.recorder.event("run_for", {"duration": body.duration}, source="api")
            try:
                return s.run(body.duration)
            except ParamError:
                raise
            except Exception as exc:  # a numerical failure the session did not catch
                log.warning("session %s failed in a step: %s", h.id, exc)
                s.diverged, s.reason = True, f"{type(exc).__name__}: {exc}"
                return s.summary()

        summary = await locked(hs, run, "run", long=True)
        return {"id": hs.id, "summary": to_json(summary), "state": _info_headless(hs)}

    @app.post("/api/sessions/{sid}/reset", response_model=SessionInfo, tags=["sessions"])
    async def reset_session(sid: SID) -> dict[str, Any]:
        if sid == LIVE_ID and live is not None:
            await live.command("reset")
            return _info_live(live)
        hs = headless(sid)

        def reset(h: HeadlessSession) -> None:
            if h.recorder is not None and h.recorder.active:
                h.recorder.apply("reset", source="api")
            else:
                h.session.reset()

        await locked(hs, reset, "reset")
        return _info_headless(hs)

    @app.get(
        "/api/sessions/{sid}/trace",
        tags=["sessions"],
        response_model=TraceJSON,
        responses={200: {"content": {"text/csv": {}}, "description": "JSON or CSV rows"}},
    )
    async def get_trace(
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
            Query(max_length=2000, description="comma-separated channels or columns (x, x0, f_c)"),
        ] = None,
    ) -> Response:
        if sid == LIVE_ID and live is not None:
            # the live window is a ring of about a minute: always small enough
            window = MAX_RUN_S if seconds is None else seconds
            columns, data = await asyncio.to_thread(live.rt.trace_window, window, decimate)
            columns = list(columns)
            idx = _select(columns, channels)
            if idx is not None:
                data = np.asarray(data)[:, idx]
                columns = [columns[i] for i in idx]
            arr = np.asarray(data, dtype=float)
            return await asyncio.to_thread(_trace_response, columns, arr, format, decimate)
        hs = headless(sid)

        def read(h: HeadlessSession) -> tuple[list[str], np.ndarray]:
            tr = h.session.trace
            cols = list(tr.columns)
            sel = _select(cols, channels)
            table = tr.table()
            n = len(table)
            lo = 0
            if seconds is not None:
                lo = max(0, n - math.ceil(seconds / h.session.cfg.plant.T))
            _check_size(n - lo, len(sel or cols), decimate)
            # the newest row is always kept, as in the live trace
            lo += (n - 1 - lo) % decimate if n > lo else 0
            block = table[lo::decimate]
            if sel is not None:
                return [cols[i] for i in sel], block[:, sel]
            return cols, block.copy()

        columns, data = await locked(hs, read, "trace")
        # formatting a long trace takes a while: not on the event loop
        return await asyncio.to_thread(_trace_response, columns, data, format, decimate)

    # ------------------------------------------------------------------ recording
    @app.post(
        "/api/sessions/{sid}/recording",
        response_model=RecordingStarted,
        status_code=201,
        tags=["recordings"],
    )
    async def start_recording(
        sid: SID, body: Annotated[RecordingStart | None, Body()] = None
    ) -> dict[str, Any]:
        body = body or RecordingStart.model_validate({})
        name = body.model_dump(exclude_unset=True).get("name")
        rec = Recorder(rec_dir, decimate=body.decimate)
        target = rec.resolve(name)
        if name is not None and (
            target.exists() or target.with_name(target.name + ".partial").exists()
        ):
            raise ApiError(409, f"name: a recording {name!r} exists already", ("body", "name"))
        if sid == LIVE_ID and live is not None:
            if live.recorder is not None and live.recorder.active:
                raise ApiError(409, f"the live session is being recorded to {live.recorder.path}")
            try:
                path = await asyncio.to_thread(rec.start, target, live.rt, source="api")
            except RecordingError as exc:
                raise ApiError(409, str(exc)) from exc
            live.recorder = rec
        else:
            hs = headless(sid)

            def start(h: HeadlessSession) -> Path:
                if h.recorder is not None and h.recorder.active:
                    raise ApiError(409, f"session {h.id} is being recorded to {h.recorder.path}")
                p = rec.start(target, h.session, source="api")
                h.recorder = rec
                return p

            try:
                path = await locked(hs, start, "recording")
            except RecordingError as exc:
                raise ApiError(409, str(exc)) from exc
        return {"recording": path.name[: -len(SUFFIX)], "file": path.name}

    @app.delete("/api/sessions/{sid}/recording", response_model=RecordingInfo, tags=["recordings"])
    async def stop_recording(sid: SID) -> dict[str, Any]:
        if sid == LIVE_ID and live is not None:
            rec = live.recorder
            if rec is None or not rec.active:
                raise ApiError(409, "the live session is not being recorded")
            path = await asyncio.to_thread(rec.stop)
        else:
            hs = headless(sid)

            def stop(h: HeadlessSession) -> Path:
                if h.recorder is None or not h.recorder.active:
                    raise ApiError(409, f"session {h.id} is not being recorded")
                return h.recorder.stop()

            path = await locked(hs, stop, "recording")
        for item in list_recordings(path.parent):
            if item["file"] == path.name:
                return item
        raise ApiError(404, f"recording {path.name} vanished")

    @app.get("/api/recordings", response_model=list[RecordingInfo], tags=["recordings"])
    async def recordings() -> list[dict[str, Any]]:
        return await asyncio.to_thread(list_recordings, rec_dir)

    @app.get(
        "/api/recordings/{rid}",
        response_class=FileResponse,
        tags=["recordings"],
        responses={200: {"content": {"application/zip": {}}, "description": "the file"}},
    )
    async def download_recording(rid: RID) -> FileResponse:
        path = _recording_path(rec_dir, rid)
        return FileResponse(path, media_type="application/zip", filename=path.name)

    @app.get("/api/recordings/{rid}/header", tags=["recordings"])
    async def recording_header(rid: RID) -> dict[str, Any]:
        import zipfile

        path = _recording_path(rec_dir, rid)
        try:
            with zipfile.ZipFile(path) as zf:
                return dict(json.loads(zf.read("header.json")))
        except (zipfile.BadZipFile, KeyError, ValueError, OSError) as exc:
            raise ApiError(409, f"recording {rid!r} is unreadable: {exc}") from exc

    # ------------------------------------------------------------------ zwidth
    @app.post("/api/zwidth", response_model=JobCreated, status_code=202, tags=["zwidth"])
    async def start_zwidth(body: ZwidthRequest) -> dict[str, Any]:
        sweep = zwidth if zwidth is not None else _load_zwidth()
        params = body.model_dump()

        def work(progress: Callable[[float], None]) -> dict[str, Any]:
            result = sweep(
                element=body.element,
                values=body.values,
                model=body.model,
                t_f=body.t_f,
                workers=body.workers,
                progress=progress,
            )
            return to_json(result)

        try:
            job = jobs.submit("zwidth", params, work)
        except PoolFullError as exc:
            raise ApiError(409, str(exc)) from exc
        return {"job": job.id}

    @app.get("/api/zwidth", response_model=list[JobInfo], tags=["zwidth"])
    async def list_zwidth() -> list[dict[str, Any]]:
        return [to_json(j.to_dict()) for j in jobs.list()]

    @app.get("/api/zwidth/{job}", response_model=JobInfo, tags=["zwidth"])
    async def get_zwidth(job: Annotated[str, PathParam(max_length=64)]) -> dict[str, Any]:
        try:
            return to_json(jobs.get(job).to_dict())
        except KeyError:
            raise _not_found("job", job, [j.id for j in jobs.list()]) from None

    return app


# ---------------------------------------------------------------------------- serving
class ApiServer:
    """uvicorn serving ``app`` in a background thread (for ``hule-viz serve`` and benchmarks).

    ``port`` 0 picks a free port; :attr:`port` is the bound one after :meth:`start`.
    """

    def __init__(self, app: FastAPI, host: str = "127.0.0.1", port: int = 8000) -> None:
        import uvicorn

        self.app = app
        self.host = host
        self.port = port
        self._server = uvicorn.Server(
            uvicorn.Config(
                app, host=host, port=port, log_level="warning", access_log=False, lifespan="on"
            )
        )
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def start(self, timeout: float = 10.0) -> ApiServer:
        """Serve; returns once the socket is bound (OSError if it cannot bind in ``timeout`` s)."""
        self._thread = threading.Thread(target=self._server.run, name="hule-api", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not self._server.started:
            if not self._thread.is_alive():
                raise OSError(f"the API could not start on {self.host}:{self.port}")
            if time.monotonic() > deadline:
                raise OSError(f"the API did not start on {self.host}:{self.port} in {timeout:g} s")
            time.sleep(0.01)
        servers = getattr(self._server, "servers", [])
        if servers and servers[0].sockets:
            self.port = int(servers[0].sockets[0].getsockname()[1])
        log.info("API on %s (docs at %s/docs)", self.url, self.url)
        return self

    def stop(self, timeout: float = 10.0) -> None:
        """Ask uvicorn to exit and wait for its thread; the port is free afterwards (idempotent)."""
        if self._thread is None:
            return
        self._server.should_exit = True
        self._thread.join(timeout=timeout)
        if self._thread.is_alive():
            self._server.force_exit = True
            self._thread.join(timeout=2.0)
        self._thread = None


def cli_api(args: argparse.Namespace) -> int:
    """``hule-viz api``: serve the HTTP API alone (headless sessions only) until interrupted."""
    import uvicorn

    app = create_app(recordings_dir=getattr(args, "recordings", None) or DEFAULT_DIR)
    url = f"http://{args.host}:{args.port}"
    info = {"url": url, "docs": f"{url}/docs", "openapi": f"{url}/openapi.json"}
    if getattr(args, "json", False):
        print(json.dumps(info), flush=True)
    else:
        print(f"hule-viz API on {url} (docs at {url}/docs); Ctrl-C stops", flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")
    return 0
