"""How the HTTP API answers errors: one mapping from the tool's exceptions to status codes.

Every answer that is not 2xx carries ``message`` (one line, starting with the parameter's name
when a parameter is at fault) and ``detail`` (for 422: a list of ``{"loc", "msg", "type"}``).

=====================================  ======
exception                              status
=====================================  ======
:class:`~hule_viz.errors.ParamError`   422 (the parameter and its valid range)
request validation (pydantic)          422 (each field, with its location)
:class:`NotFound`                      404 (and the known ids)
classroom refusal (``Refusal``)        its own: 401 no token, 403 wrong role or
                                       quota, 409, 429 (with ``Retry-After``)
session busy, pool or job queue full   409
recording refused or unreadable        409
live loop stopped or not answering     503
:class:`ApiError`                      its own status
=====================================  ======

Anything else is a bug and is answered 500 by FastAPI (and logged).
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException

from hule_viz.commands import COMMAND_KINDS, DEVICE_ACTIONS, TIME_SCALE_RANGE
from hule_viz.errors import HuleVizError, ParamError
from hule_viz.jsonable import to_json
from hule_viz.params import TABLE
from hule_viz.plant_config import plant_fields
from hule_viz.recording import RecordingError
from hule_viz.server.api.fields import plant_range_text
from hule_viz.server.classroom.refusal import Refusal
from hule_viz.server.jobs import PoolFullError, SessionBusyError
from hule_viz.server.runtime import RuntimeStoppedError

__all__ = [
    "ERROR_RESPONSES",
    "ApiError",
    "NotFound",
    "error_response",
    "install_handlers",
    "not_found",
]


def _declared(description: str) -> dict[str, Any]:
    schema = {
        "type": "object",
        "properties": {"message": {"type": "string"}, "detail": {}},
        "required": ["message"],
    }
    return {"description": description, "content": {"application/json": {"schema": schema}}}


ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: _declared("Host is not one of this server's names"),
    401: _declared("a token is needed (classroom mode): Authorization: Bearer <token>"),
    403: _declared("the token's role may not do this, another site's request, or a quota"),
    404: _declared("no such session, job, recording or sandbox"),
    409: _declared("busy, full, or conflicting state"),
    413: _declared("request body over the server's limit"),
    429: _declared("too many requests from this token or address: see Retry-After"),
    503: _declared("the live loop is not running or not answering"),
}
"""The error answers every route may give (declared in the OpenAPI schema)."""


class ApiError(HuleVizError):
    """An error answered with ``status`` and a message naming the parameter at fault.

    Args:
        status: HTTP status code (4xx or 503).
        message: one line; for a parameter, ``"name: what is wrong, the valid range"``.
        loc: where in the request (``("body", "k_e")``, ``("query", "decimate")``, ...).
    """

    def __init__(self, status: int, message: str, loc: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
        self.loc = loc


class NotFound(ApiError):
    """An unknown session, job or recording id (404)."""

    def __init__(self, what: str, ident: str, valid: list[str] | None = None) -> None:
        tail = f"; known: {', '.join(valid[:20])}" if valid else ""
        super().__init__(404, f"no {what} {ident!r}{tail}", ("path", "id"))


def not_found(what: str, ident: str, valid: list[str] | None = None) -> NotFound:
    """The 404 for ``what`` ``ident`` (listing up to 20 ``valid`` ids)."""
    return NotFound(what, ident, valid)


_STATUS: tuple[tuple[type[Exception], int], ...] = (
    (ParamError, 422),
    (SessionBusyError, 409),
    (PoolFullError, 409),
    (RecordingError, 409),
    (RuntimeStoppedError, 503),
)


def _loc_text(loc: Any) -> str:
    """``("body", "K_d", 3, "constrained-float")`` -> ``"K_d[3]"``: the parameter, indices."""
    items = list(loc)
    if items and items[0] in ("body", "query", "path", "header"):
        items = items[1:]
    if not items or isinstance(items[0], int):  # the body itself (or a position in its text)
        return "body"
    if items and items[0] in COMMAND_KINDS:  # a command's tag (the body's discriminator)
        items = items[1:]
    if items[:1] == ["payload"]:  # a command's argument, past the device action's tag
        names = [str(i) for i in items[1:] if isinstance(i, str) and i not in DEVICE_ACTIONS]
        keep = 2 if names[:1] == ["plant_set"] else 1  # a plant field: plant_set.delay
        return ".".join(["payload", *names[:keep]])
    if not items or isinstance(items[0], int):
        return "body"
    text = str(items[0])
    if text == "plant_set" and len(items) > 1 and isinstance(items[1], str):
        return f"plant_set.{items[1]}"  # a plant field
    for item in items[1:]:
        if isinstance(item, int):
            text += f"[{item}]"
        else:
            break  # a union member's tag, not a name
    return text


def _line(error: dict[str, Any]) -> str:
    """``"name: what pydantic says"``, with the table's unit and range for a table parameter."""
    where = _loc_text(error.get("loc", ()))
    if str(error.get("type", "")).startswith("union_tag_"):  # the discriminator: kind, action
        tag = str((error.get("ctx") or {}).get("discriminator", "kind")).strip("'")
        where = tag if where == "body" else f"{where}.{tag}"
    text = f"{where}: {error.get('msg', 'invalid')}"
    name = where.removeprefix("payload.")
    spec = TABLE.get(name.split("[", 1)[0])
    if name == "time_scale":
        text += f" (range [{TIME_SCALE_RANGE[0]:g}, {TIME_SCALE_RANGE[1]:g}])"
    elif spec is not None and error.get("type") != "extra_forbidden":
        text += f" ({spec.describe()})"
    elif name.startswith("plant_set."):
        fields = plant_fields()
        meta = fields.get(name.split(".", 1)[1])
        if meta is None:
            text += f"; valid plant fields: {', '.join(fields)}"
        elif meta["range"] is not None:
            text += f" (range {plant_range_text(meta)})"
    return text


def _validation_response(errors: list[dict[str, Any]]) -> JSONResponse:
    lines = [_line(e) for e in errors]
    detail = jsonable_encoder(errors, custom_encoder={Exception: str})
    content = {"message": "; ".join(dict.fromkeys(lines)), "detail": detail}
    return JSONResponse(status_code=422, content=to_json(content))


def error_response(exc: BaseException) -> JSONResponse:
    """The answer to one of the tool's own exceptions (see the module's table)."""
    headers: dict[str, str] = {}
    if isinstance(exc, ApiError):
        status, message, loc = exc.status, exc.message, exc.loc
    elif isinstance(exc, Refusal):
        status, message, loc = exc.status, exc.message, ()
        if exc.retry_after is not None:
            headers["Retry-After"] = str(max(1, int(exc.retry_after + 0.999)))
    elif isinstance(exc, ParamError):
        status, message, loc = 422, str(exc), ("body", exc.name)
    else:
        status = next((code for cls, code in _STATUS if isinstance(exc, cls)), 409)
        message, loc = str(exc), ()
    content: dict[str, Any] = {"message": message, "detail": message}
    if status == 422:
        content["detail"] = [{"loc": list(loc), "msg": message, "type": "value_error"}]
    return JSONResponse(status_code=status, content=content, headers=headers or None)


def install_handlers(app: FastAPI) -> None:
    """Register the handlers: request validation, HTTP errors and the tool's own errors."""

    async def on_validation(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        return _validation_response(list(exc.errors()))

    async def on_http_error(_: Request, exc: Exception) -> Response:
        assert isinstance(exc, StarletteHTTPException)
        if exc.status_code in (204, 304):
            return Response(status_code=exc.status_code, headers=exc.headers)
        return JSONResponse(
            status_code=exc.status_code,
            content={"message": str(exc.detail), "detail": exc.detail},
            headers=exc.headers,
        )

    async def on_tool_error(_: Request, exc: Exception) -> JSONResponse:
        return error_response(exc)

    app.add_exception_handler(RequestValidationError, on_validation)
    app.add_exception_handler(StarletteHTTPException, on_http_error)
    # one handler for the tool's refusals (and the live loop's stop, a RuntimeError)
    handled: list[type[Exception]] = [HuleVizError]
    handled += [c for c, _ in _STATUS if not issubclass(c, HuleVizError)]
    for cls in handled:
        app.add_exception_handler(cls, on_tool_error)
