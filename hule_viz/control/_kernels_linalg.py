"""Small compiled linear-algebra and rotation kernels shared by the controllers (numba).

Split from :mod:`hule_viz.control._kernels` (which re-exports the public kernels here): the
Cholesky solve of eq. 18's J J^T, the minimum-norm correction, the rotation logarithm used for
the orientation error of eq. 23, and the natural adaptation law's Taylor step and factor map
(Lemma 1).

A kernel ``f`` that returns arrays has a twin ``f_into`` that writes them into arrays the
caller hands in (``f`` allocates them and calls it): the compiled period of a batch
(:mod:`hule_viz.batch._period`) keeps its work arrays on the stack that way.

The work arrays of the compiled kernels: :func:`local1`, :func:`local2`, :func:`local3`
give a float64 array of a constant shape in the calling function's stack frame, with no owner
(no allocation, no reference counting; numba knows the shape, LLVM unrolls the loops over it
and keeps small ones in registers). Such an array lives as long as that call: never return or
store one (or a view of it); hand it to a callee only for the callee's own work or output.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hule_viz._jit import AVAILABLE, njit

__all__ = [
    "NMAX",
    "SINGULAR_REASON",
    "axpe4",
    "cholesky_solve_into",
    "izz_from_factor_into",
    "local1",
    "local2",
    "local3",
    "log3",
    "log3_into",
    "min_norm_correction",
    "min_norm_correction_into",
    "mm4",
    "mm4t",
    "nal_taylor_into",
    "nal_taylor_step",
    "orientation_error",
    "orientation_error_into",
    "phi_from_factor",
    "phi_from_factor_into",
    "sincos_into",
    "solve_spd6",
    "solve_spd6_into",
]

SINGULAR_REASON = "J J^T is singular (kinematic singularity)"
"""The LinAlgError of eq. 18's solve at a kinematic singularity (every path's reason)."""


NMAX = 16
"""Links of the longest chain whose per-link work arrays live on the stack (longer: heap)."""


def _local_array(*dims: int) -> Any:
    """Python fallback of the ``local*`` intrinsics (numba missing): a fresh array."""
    return np.empty(dims)


if AVAILABLE:
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic

    def _intrinsic(f: Any) -> Any:
        """numba's ``intrinsic`` (typed as Any: its call signature is the codegen's arguments)."""
        return intrinsic(f)

    def _local_typer(shape: tuple[Any, ...]) -> Any:
        """Signature and code of a stack array of the literal shape ``shape``."""
        if not all(isinstance(t, types.IntegerLiteral) for t in shape):
            return None
        dims = [int(t.literal_value) for t in shape]
        arrty = types.Array(types.float64, len(dims), "C")

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            size = 1
            for d in dims:
                size *= d
            # in the entry block: one slot per call of the function, reused by loops
            data = cgutils.alloca_once(builder, ir.DoubleType(), size=size)
            intp = context.get_value_type(types.intp)
            strides: list[int] = []
            step = 8
            for d in reversed(dims):
                strides.insert(0, step)
                step *= d
            ary = context.make_array(arrty)(context, builder)
            context.populate_array(
                ary,
                data=data,
                shape=[ir.Constant(intp, d) for d in dims],
                strides=[ir.Constant(intp, s) for s in strides],
                itemsize=ir.Constant(intp, 8),
                meminfo=None,
            )
            return ary._getvalue()

        return arrty(*shape), codegen

    @_intrinsic
    def local1(typingctx, a):  # type: ignore[no-untyped-def]
        """An uninitialised (a,) float64 stack array (``a`` a literal int)."""
        return _local_typer((a,))

    @_intrinsic
    def local2(typingctx, a, b):  # type: ignore[no-untyped-def]
        """An uninitialised (a, b) float64 stack array (literal ints)."""
        return _local_typer((a, b))

    @_intrinsic
    def local3(typingctx, a, b, c):  # type: ignore[no-untyped-def]
        """An uninitialised (a, b, c) float64 stack array (literal ints)."""
        return _local_typer((a, b, c))

    def _mm4_typer(a: Any, b: Any, out: Any, trans: bool) -> Any:
        """Signature and code of out = A B (A^T B if ``trans``) for (4, 4) C arrays: each row
        of out is (((0 + a_0 b_0) + a_1 b_1) + a_2 b_2) + a_3 b_3 over the rows b_c of B, the
        scalar loop's operations and order, four columns at a time (no fused multiply-add)."""
        if not _c44(a, b, out):
            return None

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            pa, pb, po = (
                context.make_array(t)(context, builder, value=v).data
                for t, v in zip(signature.args, args, strict=True)
            )
            dbl = ir.DoubleType()
            vty = ir.VectorType(dbl, 4)
            vptr = vty.as_pointer()
            i32 = ir.IntType(32)
            undef = ir.Constant(vty, ir.Undefined)
            mask = ir.Constant(ir.VectorType(i32, 4), [0, 0, 0, 0])
            rows = []
            for c in range(4):
                ptr = builder.bitcast(builder.gep(pb, [ir.Constant(i32, 4 * c)]), vptr)
                rows.append(builder.load(ptr, align=8))
            for r in range(4):
                acc = ir.Constant(vty, [0.0, 0.0, 0.0, 0.0])
                for c in range(4):
                    k = 4 * c + r if trans else 4 * r + c
                    x = builder.load(builder.gep(pa, [ir.Constant(i32, k)]))
                    xs = builder.shuffle_vector(
                        builder.insert_element(undef, x, ir.Constant(i32, 0)), undef, mask
                    )
                    acc = builder.fadd(acc, builder.fmul(xs, rows[c]))
                ptr = builder.bitcast(builder.gep(po, [ir.Constant(i32, 4 * r)]), vptr)
                builder.store(acc, ptr, align=8)
            return context.get_dummy_value()

        return types.void(a, b, out), codegen

    def _c44(*ts: Any) -> bool:
        return all(
            isinstance(t, types.Array)
            and t.dtype == types.float64
            and t.ndim == 2
            and t.layout == "C"
            for t in ts
        )

    @_intrinsic
    def axpe4(typingctx, a, coef, out):  # type: ignore[no-untyped-def]
        """out = A coef + E4 for (4, 4) float64 C arrays, element by element (A[r, c] * coef,
        then + 1.0 on the diagonal and + 0.0 off it, as the scalar loop)."""
        if not (_c44(a, out) and isinstance(coef, types.Float)):
            return None

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            pa = context.make_array(signature.args[0])(context, builder, value=args[0]).data
            po = context.make_array(signature.args[2])(context, builder, value=args[2]).data
            dbl = ir.DoubleType()
            vty = ir.VectorType(dbl, 4)
            i32 = ir.IntType(32)
            undef = ir.Constant(vty, ir.Undefined)
            x = context.cast(builder, args[1], signature.args[1], types.float64)
            xs = builder.shuffle_vector(
                builder.insert_element(undef, x, ir.Constant(i32, 0)),
                undef,
                ir.Constant(ir.VectorType(i32, 4), [0, 0, 0, 0]),
            )
            for r in range(4):
                eye = ir.Constant(vty, [1.0 if c == r else 0.0 for c in range(4)])
                pin = builder.bitcast(builder.gep(pa, [ir.Constant(i32, 4 * r)]), vty.as_pointer())
                row = builder.fadd(builder.fmul(builder.load(pin, align=8), xs), eye)
                pout = builder.bitcast(builder.gep(po, [ir.Constant(i32, 4 * r)]), vty.as_pointer())
                builder.store(row, pout, align=8)
            return context.get_dummy_value()

        return types.void(a, coef, out), codegen

    @_intrinsic
    def mm4(typingctx, a, b, out):  # type: ignore[no-untyped-def]
        """out = A B for (4, 4) float64 C arrays, summed as the loop over c from 0.0 (out must
        not be A or B)."""
        return _mm4_typer(a, b, out, False)

    @_intrinsic
    def mm4t(typingctx, a, b, out):  # type: ignore[no-untyped-def]
        """out = A^T B for (4, 4) float64 C arrays, summed as the loop over c from 0.0 (out
        must not be A or B)."""
        return _mm4_typer(a, b, out, True)

else:  # pragma: no cover - numba is a declared dependency
    local1 = local2 = local3 = _local_array

    def mm4(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
        """Python fallback of the intrinsic: the scalar loop."""
        for r in range(4):
            for col in range(4):
                acc = 0.0
                for c in range(4):
                    acc += a[r, c] * b[c, col]
                out[r, col] = acc

    def mm4t(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
        """Python fallback of the intrinsic: the scalar loop."""
        mm4(a.T, b, out)

    def axpe4(a: np.ndarray, coef: float, out: np.ndarray) -> None:
        """Python fallback of the intrinsic: the scalar loop."""
        for r in range(4):
            for c in range(4):
                out[r, c] = a[r, c] * coef + (1.0 if r == c else 0.0)


@njit(cache=True, fastmath=False)
def sincos_into(q, sn, cn):  # type: ignore[no-untyped-def]
    """sin q and cos q (n,) [rad] into sn and cn: computed once for both kinematics."""
    for i in range(q.shape[0]):
        sn[i] = np.sin(q[i])
        cn[i] = np.cos(q[i])


@njit(cache=True, fastmath=False)
def min_norm_correction(J, b, u):  # type: ignore[no-untyped-def]
    """u + J^T (J J^T)^-1 (b - J u): the joint vector nearest to u with J x = b (J (6, n),
    n >= 6, full row rank; eq. 18 with a null-space term, and the impedance law's qdd)."""
    out = np.empty(J.shape[1])
    min_norm_correction_into(J, b, u, out)
    return out


@njit(cache=True, fastmath=False)
def min_norm_correction_into(J, b, u, out):  # type: ignore[no-untyped-def]
    """:func:`min_norm_correction` into ``out`` (n,)."""
    n = J.shape[1]
    rhs = local1(6)
    JJt = local2(6, 6)
    for r in range(6):
        acc = b[r]
        for i in range(n):
            acc -= J[r, i] * u[i]
        rhs[r] = acc
        for c in range(r + 1):
            acc = 0.0
            for i in range(n):
                acc += J[r, i] * J[c, i]
            JJt[r, c] = acc
            JJt[c, r] = acc
    y = local1(6)
    solve_spd6_into(JJt, rhs, y)
    for i in range(n):
        acc = u[i]
        for r in range(6):
            acc += J[r, i] * y[r]
        out[i] = acc


@njit(cache=True, fastmath=False)
def solve_spd6(A, b):  # type: ignore[no-untyped-def]
    """x = A^-1 b for a symmetric positive-definite (m, m) A by Cholesky (eq. 18's J J^T)."""
    x = np.zeros(A.shape[0])
    solve_spd6_into(A, b, x)
    return x


@njit(cache=True, fastmath=False)
def solve_spd6_into(A, b, x):  # type: ignore[no-untyped-def]
    """:func:`solve_spd6` into ``x`` (m,) (on the stack for m = 6; raises LinAlgError)."""
    m = A.shape[0]
    Lc = local2(6, 6) if m == 6 else np.zeros((m, m))
    y = local1(6) if m == 6 else np.zeros(m)
    if not cholesky_solve_into(A, b, x, Lc, y):
        raise np.linalg.LinAlgError(SINGULAR_REASON)


@njit(cache=True, fastmath=False)
def cholesky_solve_into(A, b, x, Lc, y):  # type: ignore[no-untyped-def]
    """x = A^-1 b for a symmetric positive-definite (m, m) A (its lower triangle is read):
    A = Lc Lc^T, then Lc y = b and Lc^T x = y, with the work arrays Lc (m, m) and y (m,)
    (every element read is written first). Returns False, x untouched, if A is not positive
    definite."""
    m = A.shape[0]
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= Lc[j, k] * Lc[j, k]
        if not s > 0.0:
            return False
        Lc[j, j] = np.sqrt(s)
        for i in range(j + 1, m):
            s = A[i, j]
            for k in range(j):
                s -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = s / Lc[j, j]
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= Lc[i, k] * y[k]
        y[i] = s / Lc[i, i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= Lc[k, i] * x[k]
        x[i] = s / Lc[i, i]
    return True


@njit(cache=True, fastmath=False)
def log3(R):  # type: ignore[no-untyped-def]
    """Rotation vector (3,) [rad] of a rotation matrix R (3, 3), axis * angle in [0, pi].

    Same result as ``pinocchio.log3``: a Taylor series near 0, the symmetric part near pi.
    """
    out = np.empty(3)
    log3_into(R, out)
    return out


@njit(cache=True, fastmath=False)
def log3_into(R, out):  # type: ignore[no-untyped-def]
    """:func:`log3` into ``out`` (3,)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = min(max(0.5 * (tr - 1.0), -1.0), 1.0)
    w0, w1, w2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    # atan2(sin, cos) is well conditioned at both ends, where arccos(c) is not near pi
    theta = np.arctan2(0.5 * np.sqrt(w0 * w0 + w1 * w1 + w2 * w2), c)
    if theta < 1e-4:
        f = 0.5 * (1.0 + theta * theta / 6.0)  # theta / (2 sin theta)
        out[0], out[1], out[2] = f * w0, f * w1, f * w2
        return
    if np.pi - theta < 1e-3:
        # R + R^T = 2 (1 - c) a a^T + 2 c I: the largest axis component from the diagonal,
        # the others from the off-diagonal terms, the overall sign from R - R^T = 2 sin [a]x
        cc = 1.0 - c
        k = 0
        if R[1, 1] > R[k, k]:
            k = 1
        if R[2, 2] > R[k, k]:
            k = 2
        ak = np.sqrt(max((R[k, k] - c) / cc, 0.0))
        wk = (w0, w1, w2)[k]
        if wk < 0.0:
            ak = -ak
        for j in range(3):
            out[j] = ak if j == k else (R[k, j] + R[j, k]) / (2.0 * cc * ak)
        nrm = np.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2)
        for j in range(3):
            out[j] *= theta / nrm
        return
    f = theta / (2.0 * np.sin(theta))
    out[0], out[1], out[2] = f * w0, f * w1, f * w2


@njit(cache=True, fastmath=False)
def orientation_error(R_d, R):  # type: ignore[no-untyped-def]
    """log(R_d R^T) (3,) [rad]: the rotation taking R to R_d, world frame."""
    out = np.empty(3)
    orientation_error_into(R_d, R, out)
    return out


@njit(cache=True, fastmath=False)
def orientation_error_into(R_d, R, out):  # type: ignore[no-untyped-def]
    """:func:`orientation_error` into ``out`` (3,)."""
    Rerr = local2(3, 3)
    for a in range(3):
        for b in range(3):
            Rerr[a, b] = R_d[a, 0] * R[b, 0] + R_d[a, 1] * R[b, 1] + R_d[a, 2] * R[b, 2]
    log3_into(Rerr, out)


@njit(cache=True, fastmath=False)
def nal_taylor_step(C, s, k, theta_max):  # type: ignore[no-untyped-def]
    """C+ = C expm(B), B = k_i C^T S(s_i) C, by a degree-4 Taylor series (nal.py, Lemma 1).

    C (n, 4, 4), s (n, 10), k (n,) = dt / (2 gamma). Returns (C+, ok); ok is False when some
    ||B||_F exceeds ``theta_max`` or C+ is not finite (the caller then takes the exact
    eigendecomposition path, which reports an overflow).
    """
    out = np.empty_like(C)
    ok = nal_taylor_into(C, s, k, theta_max, out)
    return out, ok


@njit(cache=True, fastmath=False)
def nal_taylor_into(C, s, k, theta_max, out):  # type: ignore[no-untyped-def]
    """:func:`nal_taylor_step` writing C+ into ``out`` (n, 4, 4), not C itself; returns ok
    (``out`` is meaningless when it is False)."""
    n = C.shape[0]
    Ci = local2(4, 4)
    S = local2(4, 4)
    B = local2(4, 4)
    M = local2(4, 4)
    T = local2(4, 4)
    for i in range(n):
        for a in range(4):
            for b in range(4):
                Ci[a, b] = C[i, a, b]
        sm, sh0, sh1, sh2 = s[i, 0], s[i, 1], s[i, 2], s[i, 3]
        gxx, gyy, gzz = s[i, 4], s[i, 5], s[i, 6]
        gxy, gyz, gxz = 0.5 * s[i, 7], 0.5 * s[i, 8], 0.5 * s[i, 9]
        tr = gxx + gyy + gzz
        S[0, 0], S[1, 1], S[2, 2] = tr - gxx, tr - gyy, tr - gzz
        S[0, 1] = S[1, 0] = -gxy
        S[1, 2] = S[2, 1] = -gyz
        S[0, 2] = S[2, 0] = -gxz
        S[0, 3] = S[3, 0] = 0.5 * sh0
        S[1, 3] = S[3, 1] = 0.5 * sh1
        S[2, 3] = S[3, 2] = 0.5 * sh2
        S[3, 3] = sm
        # B = k C^T S C (each product summed over c from 0.0, as a loop would)
        mm4(S, Ci, T)
        mm4t(Ci, T, B)
        theta = 0.0
        ki = k[i]
        for a in range(4):
            for b in range(4):
                B[a, b] = ki * B[a, b]
                theta += B[a, b] * B[a, b]
        if not theta <= theta_max * theta_max:  # also catches NaN
            return False
        # M = I + B (I + B/2 (I + B/3 (I + B/4))) (Horner); "+ 0.0" off the diagonal kept
        axpe4(B, 0.25, M)
        for coef in (1.0 / 3.0, 0.5, 1.0):
            mm4(B, M, T)
            axpe4(T, coef, M)
        mm4(Ci, M, T)
        for a in range(4):
            for b in range(4):
                acc = T[a, b]
                if not np.isfinite(acc):
                    return False  # the caller's exact path reports the overflow
                out[i, a, b] = acc
    return True


@njit(cache=True, fastmath=False)
def phi_from_factor(C):  # type: ignore[no-untyped-def]
    """phi (n, 10) of L = C C^T (Lemma 1's inverse map, I_o = tr(Sigma) E3 - Sigma)."""
    out = np.empty((C.shape[0], 10))
    phi_from_factor_into(C, out)
    return out


@njit(cache=True, fastmath=False)
def phi_from_factor_into(C, out):  # type: ignore[no-untyped-def]
    """:func:`phi_from_factor` into ``out`` (n, 10)."""
    n = C.shape[0]
    L = local2(4, 4)
    for i in range(n):
        for a in range(4):
            for b in range(a, 4):
                acc = 0.0
                for c in range(4):
                    acc += C[i, a, c] * C[i, b, c]
                L[a, b] = acc
        tr = L[0, 0] + L[1, 1] + L[2, 2]
        out[i, 0] = L[3, 3]
        out[i, 1], out[i, 2], out[i, 3] = L[0, 3], L[1, 3], L[2, 3]
        out[i, 4], out[i, 5], out[i, 6] = tr - L[0, 0], tr - L[1, 1], tr - L[2, 2]
        out[i, 7], out[i, 8], out[i, 9] = -L[0, 1], -L[1, 2], -L[0, 2]


@njit(cache=True, fastmath=False)
def izz_from_factor_into(C, out):  # type: ignore[no-untyped-def]
    """Column 6 of :func:`phi_from_factor` (the I_zz the actuators' estimate is, eq. 15) into
    ``out`` (n,): the same operations for that column only."""
    for i in range(C.shape[0]):
        d0 = d1 = d2 = 0.0
        for c in range(4):
            d0 += C[i, 0, c] * C[i, 0, c]
        for c in range(4):
            d1 += C[i, 1, c] * C[i, 1, c]
        for c in range(4):
            d2 += C[i, 2, c] * C[i, 2, c]
        out[i] = (d0 + d1 + d2) - d2
