"""Pydantic fields built from the parameter table (:data:`hule_viz.params.TABLE`).

The API writes no parameter by hand: each request body that carries parameters is made here
from the table's specs (type from ``kind``, bounds from ``lo``/``hi``, length from ``size``,
choices, description from :meth:`~hule_viz.params.ParamSpec.describe`), so a parameter added
to the table appears in the OpenAPI schema and is accepted by the API with nothing else to
edit. The table's own validation (:func:`hule_viz.commands.parse_command`,
:func:`hule_viz.config.apply_params`) has the last word; these fields make the schema say what
it accepts and refuse the obvious (wrong types, NaN, out of range) with the field's location.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, create_model

from hule_viz.params import TABLE, ParamSpec
from hule_viz.plant_config import plant_fields

__all__ = [
    "BODY", "Int", "body_model", "int_in", "plant_range_text", "plant_set_model",
    "response_model", "spec_field",
]  # fmt: skip

BODY = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)
"""Request bodies: unknown fields, NaN, infinities, strings for numbers are refused."""


def _integral(v: Any) -> Any:
    # JSON Schema counts 56.0 as an integer; strict mode would not
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return v


Int = Annotated[int, BeforeValidator(_integral)]
"""An integer; a float with no fractional part (56.0) is accepted, booleans and "56" are not."""


def int_in(lo: int, hi: int) -> Any:
    """:data:`Int` in [lo, hi]; the bounds come first so that the schema says ``minimum`` and
    ``maximum`` (after the validator pydantic would write ``ge``/``le``, which JSON Schema
    ignores)."""
    return Annotated[int, Field(ge=lo, le=hi), BeforeValidator(_integral)]


def _request_type(spec: ParamSpec) -> Any:
    """The type a request value of ``spec`` must have."""
    t: Any
    if spec.kind == "float":
        t = Annotated[float, Field(ge=spec.lo, le=spec.hi)]
        if spec.allow_inf:
            t = t | Literal["inf"]
    elif spec.kind == "int":
        t = int_in(int(spec.lo), int(spec.hi))
    elif spec.kind == "vector":
        item = Annotated[float, Field(ge=spec.lo, le=spec.hi)]
        t = Annotated[list[item], Field(min_length=spec.size, max_length=spec.size)]  # type: ignore[valid-type]
    elif spec.kind in ("choice", "profile"):
        t = Literal[spec.choices]
    elif spec.kind == "bool":
        t = bool
    else:  # overrides: {plant field: value}
        t = plant_set_model()
    return t | None if spec.optional else t


def _plant_field_type(name: str, meta: dict[str, Any]) -> Any:
    """The type of one plant field's value (from :func:`hule_viz.plant_config.plant_fields`)."""
    if meta.get("choices") is not None:
        return Literal[tuple(meta["choices"])]
    if meta["range"] is None:
        return str
    lo, hi = meta["range"]
    if isinstance(meta["default"], int) and not isinstance(meta["default"], bool):
        return int_in(int(lo), int(hi))
    low = Field(gt=lo) if meta.get("lo_open") else Field(ge=lo)
    return Annotated[float, low, Field(le=hi)]


@functools.cache
def plant_set_model() -> type[BaseModel]:
    """The body of ``plant_set``: any of the plant's fields, each with its type and range
    (:func:`hule_viz.plant_config.plant_fields`), no other key (built once)."""
    fields = {
        name: (_plant_field_type(name, meta), Field(None, description=_field_doc(meta)))
        for name, meta in plant_fields().items()
    }
    doc = "Plant field overrides on top of the profile (GET /api/plant lists the fields)."
    model: type[BaseModel] = create_model("PlantSet", __config__=BODY, __doc__=doc, **fields)
    return model


def plant_range_text(meta: dict[str, Any]) -> str:
    """``[lo, hi] unit`` (``(lo`` for an open bound) of a :func:`plant_fields` entry; "" for a
    field without a range."""
    if meta["range"] is None:
        return ""
    lo, hi = meta["range"]
    unit = f" {meta['unit']}" if meta["unit"] not in ("", "-") else ""
    return f"{'(' if meta.get('lo_open') else '['}{lo:g}, {hi:g}]{unit}"


def _field_doc(meta: dict[str, Any]) -> str:
    rng = plant_range_text(meta)
    return f"{meta['doc']}, range {rng}" if rng else str(meta["doc"])


def _description(spec: ParamSpec) -> str:
    text = spec.describe()
    if spec.allow_inf:
        text += '; the string "inf" freezes it'
    if spec.optional:
        text += "; null: the default"
    if spec.effect == "next_reset":
        text += " (takes effect at the next reset)"
    elif spec.effect == "resets":
        text += " (changing it resets the session)"
    elif spec.effect == "switches":
        text += " (switches in place)"
    return text


def spec_field(name: str, default: Any = None) -> tuple[Any, Any]:
    """``(type, Field)`` of table parameter ``name`` in a request body (left out: ``default``,
    never validated, so an explicit null is refused unless the parameter is optional)."""
    spec = TABLE[name]
    return _request_type(spec), Field(default, description=_description(spec))


def body_model(model_name: str, doc: str, names: Iterable[str], **extra: Any) -> type[BaseModel]:
    """A strict request body with the table parameters ``names`` (all optional: what is left
    out is unchanged or the default) and ``extra`` fields (``name=(type, Field)``)."""
    fields: dict[str, Any] = {n: spec_field(n) for n in names}
    fields.update(extra)
    model: type[BaseModel] = create_model(model_name, __config__=BODY, __doc__=doc, **fields)
    return model


def _response_type(spec: ParamSpec) -> Any:
    number = float | Literal["inf", "-inf", "nan"]  # non-finite numbers as strings in JSON
    t: Any
    if spec.kind == "float":
        t = number
    elif spec.kind == "int":
        t = int
    elif spec.kind == "vector":
        t = list[number]  # type: ignore[valid-type]
    elif spec.kind in ("choice", "profile"):
        t = str
    elif spec.kind == "bool":
        t = bool
    else:
        t = dict[str, Any]
    return t | None if spec.optional else t


def response_model(model_name: str, doc: str, names: Iterable[str]) -> type[BaseModel]:
    """A response body with the table parameters ``names`` (each described by the table)."""
    fields: dict[str, Any] = {
        n: (_response_type(TABLE[n]), Field(description=_description(TABLE[n]))) for n in names
    }
    model: type[BaseModel] = create_model(model_name, __doc__=doc, **fields)
    return model
