"""Raw C pointers in compiled code: numba intrinsics from an int64 address to a typed pointer,
and from a ``void*`` to its address.

For compiled code that calls MuJoCo's C functions on the arrays of its bindings
(:mod:`hule_viz.sim.mjc`): the plant's and the lockstep engine's direct ``mj_step`` calls.
``AVAILABLE`` is False without numba (nothing is defined then).
"""

from __future__ import annotations

from typing import Any

__all__ = ["AVAILABLE", "as_f64", "as_i32", "as_intrinsic"]

try:  # pragma: no branch - numba is a declared dependency
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False


def as_intrinsic(f: Any) -> Any:
    """numba's ``intrinsic`` (typed as Any: its call signature is the codegen's arguments)."""
    return intrinsic(f)


def _typed_pointer(numba_type: Any, llvm_type: Any) -> Any:
    """An intrinsic: an integer address as a pointer to ``numba_type`` (``llvm_type`` in IR)."""

    def pointer(typingctx, addr):  # type: ignore[no-untyped-def]
        if not isinstance(addr, types.Integer):
            return None
        sig = types.CPointer(numba_type)(addr)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            return builder.inttoptr(args[0], llvm_type.as_pointer())

        return sig, codegen

    return as_intrinsic(pointer)


if AVAILABLE:
    as_f64 = _typed_pointer(types.float64, ir.DoubleType())
    """``as_f64(addr)``: the int64 address as a ``double*``."""
    as_i32 = _typed_pointer(types.int32, ir.IntType(32))
    """``as_i32(addr)``: the int64 address as an ``int*``."""
