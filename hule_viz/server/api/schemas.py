"""Request and response bodies of the HTTP API (pydantic models; the OpenAPI schema at /docs).

Numeric fields take their unit, range and description from the parameter table
(:mod:`hule_viz.params`), so the API refuses what the command line and the page refuse, with
the same range in the message. Bodies are strict: unknown fields, NaN, infinities, strings for
numbers and null for a value are refused (422).
"""

from __future__ import annotations

import os
import re
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, create_model, field_validator

from hule_viz.params import TABLE, live_params
from hule_viz.server.api.fields import BODY, Int, body_model, int_in, response_model, spec_field

MAX_TRACE_VALUES = 4_000_000
"""Most numbers one trace response carries (rows x columns); ask for a larger decimate."""

MAX_RUN_S = TABLE["duration"].hi
"""Longest single POST /run [s] of simulated time (the table's ``duration`` bound)."""

LIVE_TIMEOUT_S = 10.0
"""How long a request waits for the live loop to apply a command [s]."""

ID_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_-]*(\.[A-Za-z0-9_-]+)*$"
"""Recording names and ids: letters, digits, _ and -, single dots inside; no paths."""
ID_RE = re.compile(ID_PATTERN)

_UNSET: Any = None  # a field left out of a body (an explicit null is refused)

CREATE_PARAMS: tuple[str, ...] = tuple(
    n for n, spec in TABLE.items() if spec.path and spec.effect != "command"
)
"""The parameters a new session takes: every configuration parameter of the table."""

ParamsPatch = body_model(
    "ParamsPatch",
    "Any subset of the live parameters; fields left out are unchanged (null is refused).",
    live_params(),
)
Params = response_model("Params", "The live parameters of a session.", live_params())
SessionCreate = body_model(
    "SessionCreate",
    "A headless session: any configuration parameters (left out: the defaults), including "
    "the plant profile (plant) and plant field overrides (plant_set, see GET /api/plant).",
    CREATE_PARAMS,
)


class PlantTable(BaseModel):
    profiles: dict[str, dict[str, Any]] = Field(description="every profile: {field: value}")
    fields: dict[str, dict[str, Any]] = Field(
        description="every plant field: unit, range, default, doc"
    )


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
    passive_measured: bool | None = Field(
        None, description="min E_meas >= -eps_meas so far (the measured energy, eq. 27)"
    )
    E_meas: float | str | None = Field(
        None, description="measured wall energy E_meas: eq. 27 on the encoders' penetration [J]"
    )
    E_meas_min: float | str | None = Field(None, description="lowest E_meas so far [J]")
    eps_meas: float | str | None = Field(None, description="E_meas's passivity tolerance [J]")
    safety_cut: dict[str, Any] | None = Field(
        None, description='the safety layer\'s latched cut: {"t" [s], "reason"} (null: none)'
    )
    light: dict[str, str] | None = Field(
        None,
        description='the page\'s light: {"state": passive|active|cut|diverged, "energy", "text"}',
    )
    f_c: float | str = Field(description="contact force [N]")
    busy: bool = Field(description="a run or another operation holds the session")
    trace_rows: int | None = Field(None, description="trace rows kept")
    recording: str | None = Field(None, description="file being recorded, if any")
    paused: bool | None = Field(None, description="live only")
    realtime_factor: float | None = Field(None, description="live only: sim time / wall time")
    lateness_p99_ms: float | None = Field(None, description="live only: tick lateness [ms]")
    model: str | None = Field(None, description="MJCF model")
    params: Params  # type: ignore[valid-type]
    device: dict[str, Any] | None = Field(
        None,
        description="live only: the device port's block (docs/device_port.md): "
        '"connected", "url", "mode", round trip "rtt_ms_p50"/"rtt_ms_p99" [ms], "lost", '
        '"cuts", "fault", the device\'s own "device" report; null: headless',
    )


class CommandResult(BaseModel):
    id: str
    kind: str
    result: dict[str, Any] | None = Field(description="what the session reports it applied")
    state: SessionInfo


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
    decimate: int_in(1, 1000) | None = Field(  # type: ignore[valid-type]
        None,
        description="store every n-th trace row (every row is hashed, so replay still checks "
        "all of them); default: LIVE_DECIMATE (10: 100 Hz stored, ~2 MB per minute) for the "
        "live session, 1 for a headless one",
    )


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
    state: str | None = Field(
        None,
        description="complete, or for an interrupted one in_progress, recoverable, unrecoverable",
    )
    message: str | None = Field(None, description="what an interrupted recording holds")
    recovered: Any = Field(None, description="set in a file made by hule-viz recover")
    error: str | None = None


ZW_RANGE = {"damping": "b_e", "mass": "m_d", "tdpa": "tdpa_alpha_max"}

_ModelName, _model_field = spec_field("model", "hule7")
_TF, _tf_field = spec_field("t_f", 5.0)
_Controller, _controller_field = spec_field("controller")


def _values_by_element(schema: dict[str, Any]) -> None:
    """The schema says each element's range of ``values`` (JSON Schema ``if``/``then``)."""
    rules = []
    for element, name in ZW_RANGE.items():
        spec = TABLE[name]
        items = {"type": "number", "minimum": spec.lo, "maximum": spec.hi}
        values = {"anyOf": [{"type": "array", "items": items}, {"type": "null"}]}
        rules.append({
            "if": {"properties": {"element": {"const": element}}, "required": ["element"]},
            "then": {"properties": {"values": values}},
        })  # fmt: skip
    schema["allOf"] = rules


class ZwidthBase(BaseModel):
    """A Z-width sweep (as ``hule-viz zwidth``)."""

    model_config = ConfigDict(**BODY, json_schema_extra=_values_by_element)

    element: Literal["damping", "mass", "tdpa"] = Field(description="damping element swept")
    values: list[float] | None = Field(
        None,
        min_length=1,
        max_length=64,
        description="element values (b_e [Ns/m], m_d [kg] or TDPA alpha_max [Ns/m]); "
        "null: the paper's",
    )
    model: _ModelName = _model_field  # type: ignore[valid-type]
    t_f: _TF = _tf_field  # type: ignore[valid-type]
    controller: _Controller = _controller_field  # type: ignore[valid-type]
    session: str | None = Field(
        None,
        max_length=64,
        description="sweep the current settings of this session id (K_d, B_d, t_f, controller, "
        "gamma, plant, ...); fields given here override them",
    )
    workers: Int = Field(1, ge=1, le=max(1, min(64, os.cpu_count() or 1)), description="processes")
    energy: Literal["port", "measured"] = Field(
        "port",
        description="the energy the passivity verdict judges (eq. 27): port (E_c, the true "
        "handle motion) or measured (E_meas, the encoders' penetration and the commanded force)",
    )
    resolution: float = Field(
        0.02, ge=0.001, le=0.5, description="each k_max's bracket: hi / lo - 1 <= resolution"
    )
    coarse: float = Field(
        0.0,
        ge=0.0,
        le=0.5,
        description="coarse to fine: every value first to this resolution, then each refined "
        "to resolution (0, or not above resolution: straight to resolution); the job's partial "
        "result shows each value's band after each pass",
    )

    @field_validator("values")
    @classmethod
    def _in_range(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        element = info.data.get("element")
        if v is None or element not in ZW_RANGE:
            return v
        spec = TABLE[ZW_RANGE[element]]
        for i, x in enumerate(v):
            if not (spec.lo <= x <= spec.hi):
                raise ValueError(
                    f"values[{i}] = {x:g} out of range for element {element!r}: {spec.describe()}"
                )
        return v


ZW_SESSION_PARAMS: tuple[str, ...] = tuple(
    n
    for n in CREATE_PARAMS
    if n not in ("k_e", "element", "b_e", "m_d", "tdpa_alpha_max", "z_e", "scenario")
    and n not in ZwidthBase.model_fields
)
"""The session parameters a sweep's trial takes besides model, t_f and controller (the wall
and its element are what the sweep varies)."""

_zw_fields: dict[str, Any] = {n: spec_field(n) for n in ZW_SESSION_PARAMS}
ZwidthRequest = create_model(
    "ZwidthRequest",
    __base__=ZwidthBase,
    __doc__="A Z-width sweep (as ``hule-viz zwidth``): the element, its values, and the trial's "
    "session settings (table parameters; left out: the defaults or the named session's).",
    **_zw_fields,
)


class JobCreated(BaseModel):
    job: str


class JobInfo(BaseModel):
    job: str
    kind: str
    status: Literal["queued", "running", "done", "failed", "cancelled"]
    progress: float = Field(ge=0.0, le=1.0, description="fraction done")
    params: dict[str, Any]
    created_utc: str | None
    started_utc: str | None
    finished_utc: str | None
    wall_time_s: float | None = Field(description="[s]")
    result: dict[str, Any] | None = Field(
        description="as `hule-viz zwidth --json`; while running, the points finished so far"
    )
    error: str | None
    cancel_requested: bool = Field(False, description="POST /api/jobs/{job}/cancel was called")


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    live: bool = Field(description="a live page's session is attached")
    sessions: int
    max_sessions: int
    jobs: int
    controllers: list[str]
