"""Where fields of MuJoCo's ``mjData`` struct lie, from the declarations MuJoCo ships.

The friction callback (:mod:`hule_viz.sim.friction`) runs inside MuJoCo's step and receives
a bare ``mjData*``; it needs the byte offsets of the few fields it reads. They come from
``mujoco.introspect``, the machine-readable copy of ``mjdata.h`` that every MuJoCo wheel
ships for its own library: the declared fields, in order, become a ``ctypes.Structure``
(the C compiler's layout rules, as ctypes applies them), and each offset is then checked
against a live ``mjData`` of the loaded library (its arrays' addresses and its time). A
MuJoCo whose declarations and library disagree, or whose declarations use a type this module
does not know, is refused with a :class:`LayoutError` that names the MuJoCo version.
"""

from __future__ import annotations

import ctypes
import functools
import math
from typing import Any

import mujoco

from hule_viz.errors import HuleVizError

__all__ = ["FIELDS", "LayoutError", "offsets"]

FIELDS = ("qvel", "qfrc_passive", "userdata", "time")
"""The ``mjData`` fields whose offsets :func:`offsets` returns."""

_SCALARS: dict[str, Any] = {
    "mjtNum": ctypes.c_double,
    "mjtBool": ctypes.c_bool,
    "mjtByte": ctypes.c_ubyte,
    "mjtSize": ctypes.c_int64,
    "int": ctypes.c_int,
    "unsigned int": ctypes.c_uint,
    "size_t": ctypes.c_size_t,
    "uintptr_t": ctypes.c_size_t,
    "float": ctypes.c_float,
    "double": ctypes.c_double,
    "char": ctypes.c_char,
    "unsigned char": ctypes.c_ubyte,
    "int64_t": ctypes.c_int64,
    "uint64_t": ctypes.c_uint64,
}
"""C types of the declarations, as MuJoCo's ``mjtype.h`` defines them (double ``mjtNum``)."""


class LayoutError(HuleVizError, RuntimeError):
    """The ``mjData`` layout cannot be derived for the loaded MuJoCo, or does not match it."""


def _refuse(why: str) -> LayoutError:
    return LayoutError(
        f"MuJoCo {mujoco.__version__}: {why}; the friction of the able device reads mjData "
        "through the layout that mujoco.introspect declares, so it needs a MuJoCo whose "
        "declarations match its library (hule_viz is tested with the version pinned in its "
        "CI; the ideal device has no friction and runs on any)"
    )


def _ctype(t: Any) -> Any:
    """The ctypes type of one introspect type node."""
    from mujoco.introspect import ast_nodes, enums, structs

    if isinstance(t, ast_nodes.PointerType):
        return ctypes.c_void_p
    if isinstance(t, ast_nodes.ArrayType):
        return _ctype(t.inner_type) * math.prod(t.extents)
    if isinstance(t, ast_nodes.ValueType):
        if t.name in _SCALARS:
            return _SCALARS[t.name]
        if t.name in structs.STRUCTS:
            return _struct(t.name, None)
        if t.name in enums.ENUMS:
            return ctypes.c_int
    raise _refuse(f"mjData declares a field of type {t!s} that hule_viz cannot lay out")


@functools.cache
def _struct(name: str, last: str | None) -> Any:
    """The struct ``name`` as a ``ctypes.Structure``, its fields up to ``last`` (all if None):
    a prefix of a struct has the struct's offsets."""
    from mujoco.introspect import ast_nodes, structs

    fields = []
    for f in structs.STRUCTS[name].fields:
        if not isinstance(f, ast_nodes.StructFieldDecl):
            raise _refuse(f"{name} has an anonymous member before {last}")
        fields.append((f.name, _ctype(f.type)))
        if f.name == last:
            break
    else:
        if last is not None:
            raise _refuse(f"{name} declares no field {last!r}")
    return type(f"_{name}", (ctypes.Structure,), {"_fields_": fields})


@functools.cache
def offsets() -> dict[str, int]:
    """Byte offsets in ``mjData`` of the pointers ``qvel``, ``qfrc_passive``, ``userdata`` and
    of the scalar ``time`` [s], derived from ``mujoco.introspect`` and checked on two live
    ``mjData`` of the loaded library.

    Raises:
        LayoutError: no ``mujoco.introspect``, a declaration it cannot lay out, or offsets that
            do not read the live data's fields.
    """
    try:
        from mujoco.introspect import structs
    except ImportError as exc:
        raise _refuse(f"mujoco.introspect is not importable ({exc})") from exc
    if "mjData" not in structs.STRUCTS:
        raise _refuse("mujoco.introspect declares no mjData")
    declared = [f.name for f in structs.STRUCTS["mjData"].fields]
    missing = [k for k in FIELDS if k not in declared]
    if missing:
        raise _refuse(f"mjData declares no field {', '.join(missing)}")
    last = max(FIELDS, key=declared.index)
    layout = _struct("mjData", last)
    off = {k: int(getattr(layout, k).offset) for k in FIELDS}
    _check(off)
    return off


def _check(off: dict[str, int]) -> None:
    """Read two live ``mjData`` at ``off``: their arrays' addresses and their time."""
    xml = (
        "<mujoco><size nuserdata='3'/><worldbody><body><joint type='slide'/>"
        "<geom size='.1' mass='1'/></body></worldbody></mujoco>"
    )
    m = mujoco.MjModel.from_xml_string(xml)
    for t in (1234.5678125, -0.25):
        d = mujoco.MjData(m)
        d.time = t
        base = int(d._address)
        for k in ("qvel", "qfrc_passive", "userdata"):
            if ctypes.c_void_p.from_address(base + off[k]).value != getattr(d, k).ctypes.data:
                raise _refuse(f"mjData.{k} is not at the declared offset {off[k]}")
        if ctypes.c_double.from_address(base + off["time"]).value != t:
            raise _refuse(f"mjData.time is not at the declared offset {off['time']}")
