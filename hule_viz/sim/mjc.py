"""MuJoCo's C functions called from compiled code, on the data the bindings own.

The plant with friction (:mod:`hule_viz.sim.friction`) and the lockstep engine's fused mode
(:mod:`hule_viz.batch.fused`) step MuJoCo one physics step at a time inside a numba function:
``mj_step``, ``mj_kinematics`` and ``mj_getState`` of the library the bindings loaded, called
through their addresses on the ``mjModel`` / ``mjData`` of the bindings (``MjModel._address``,
``MjData._address``), with the data's arrays as the bindings give them (``d.qvel``,
``d.qfrc_applied``, ``d.userdata``, each a numpy view of MuJoCo's own buffer). Nothing here
reads a struct field by its byte offset.

MuJoCo's C functions report errors through ``mju_error``, which the Python bindings turn into
exceptions and a direct call cannot; :func:`model_ok` therefore admits only models in which
``mj_step`` has no error path in practice (no geom that can collide, no explicit contact pair,
no plugin or flex: the constraint rows are the model's joint limits, friction loss and
equalities, a few kilobytes of the physics model's 1 MiB arena). Other models are stepped
through the bindings.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz._cptr import AVAILABLE
from hule_viz._cptr import as_intrinsic as _intrinsic

__all__ = ["AVAILABLE", "STATE_TIME", "c_functions", "call_md", "call_state", "model_ok"]

STATE_TIME = 1
"""``mjSTATE_TIME``: the ``spec`` of ``mj_getState`` that copies ``d.time`` alone."""

_FUNCS: dict[str, int] | None = None


def c_functions() -> dict[str, int] | None:
    """Addresses of ``mj_step``, ``mj_kinematics`` and ``mj_getState`` in the MuJoCo library
    the bindings loaded (None if it cannot be found, numba is missing or its JIT is disabled:
    interpreted code cannot call a C address)."""
    global _FUNCS
    if _FUNCS is not None or not AVAILABLE:
        return _FUNCS
    from numba import config

    if config.DISABLE_JIT:
        return None
    import mujoco

    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    found += sorted(folder.glob("mujoco.dll"))
    for path in found:
        try:
            lib = ctypes.CDLL(os.fspath(path))
            _FUNCS = {
                name: int(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value or 0)
                for name in ("mj_step", "mj_kinematics", "mj_getState")
            }
            if all(_FUNCS.values()):
                return _FUNCS
        except (OSError, AttributeError):
            continue
    _FUNCS = None
    return None


def model_ok(m: Any) -> str:
    """Why ``mj_step`` on model ``m`` could raise through ``mju_error`` ("" if it cannot)."""
    if int(m.npair) or int(m.nplugin) or int(m.nflex):
        return "explicit contact pairs, plugins or flexes"
    if m.ngeom and (np.any(m.geom_contype) and np.any(m.geom_conaffinity)):
        return "geoms that can collide"
    return ""


if AVAILABLE:
    from llvmlite import ir
    from numba import types

    @_intrinsic
    def call_md(typingctx, fn, m, d):  # type: ignore[no-untyped-def]
        """Call ``void fn(const mjModel*, mjData*)`` at address ``fn`` (int64 addresses)."""
        if not all(isinstance(t, types.Integer) for t in (fn, m, d)):
            return None
        sig = types.void(fn, m, d)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            i8p = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(f, [builder.inttoptr(args[1], i8p), builder.inttoptr(args[2], i8p)])
            return context.get_dummy_value()

        return sig, codegen

    @_intrinsic
    def call_state(typingctx, fn, m, d, out, spec):  # type: ignore[no-untyped-def]
        """Call ``mj_getState(m, d, out, spec)`` at address ``fn`` (int64 addresses)."""
        if not all(isinstance(t, types.Integer) for t in (fn, m, d, out, spec)):
            return None
        sig = types.void(fn, m, d, out, spec)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            i8p = ir.IntType(8).as_pointer()
            i32 = ir.IntType(32)
            fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p, i8p, i32])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            ptrs = [builder.inttoptr(a, i8p) for a in args[1:4]]
            builder.call(f, [*ptrs, builder.trunc(args[4], i32)])
            return context.get_dummy_value()

        return sig, codegen
