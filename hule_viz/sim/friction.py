"""LuGre dry friction of the motor-side joints, computed inside MuJoCo's step (docs/device.md).

The LuGre model (Canudas de Wit, Olsson, Astrom & Lischinsky, IEEE TAC 40(3):419-425, 1995),
with the bristle damping that fades with speed (Olsson et al., Eur. J. Control 4:176-195, 1998)
so that the model stays dissipative. For each friction dof with speed v [rad/s] ([m/s]):

    g(v)   = f_c + (f_s - f_c) exp(-(v / v_s)^2)                 Stribeck level [N m] ([N])
    dz/dt  = v - sigma0 |v| z / g(v)                              bristle deflection z [rad]
    tau_f  = -(sigma0 z + sigma1 exp(-(v / v_s)^2) dz/dt)         friction torque [N m]

(the viscous term is the joint's own damping, which MuJoCo integrates implicitly). Sliding
steadily, tau_f = -g(v) sign(v): Coulomb friction with a Stribeck breakaway. At rest a torque
below f_s deflects the bristles by less than z_ba = f_s / sigma0 (the presliding displacement)
and the joint stays where it is, without chattering and without a constraint row: the solver
of MuJoCo's dry-friction constraint cost the able plant about a third of its step.

Integration: MuJoCo calls ``mjcb_passive`` once per ``mj_forward``, at the start of each physics
step h. The callback advances z from the time of its previous call to the present at the
present speed, exactly for that speed (z relaxes exponentially to its sliding value
g sign(v) / sigma0), so the stiff bristle needs no finer step; a call at an unchanged time (a
second ``mj_forward``) leaves z as it is. The bristle mode sqrt(sigma0 / I) on the dof's
inertia I is explicit in MuJoCo's step: :func:`bristle_gains` caps sigma0 at I (0.5 / h)^2
(omega_0 h <= 0.5) and damps the mode critically, sigma1 = 2 sqrt(sigma0 I).

State and parameters live in ``mjData.userdata`` (:data:`HEAD` + 7 n values): a magic number,
n, the time of the last update, nv, then per dof (address, sigma0, sigma1, f_c, f_s, v_s), then
the n deflections z. A copy of the data (a trial's branch, a lockstep state) carries z along;
``mj_resetData`` clears it all, so the plant writes the parameters again after each reset
(:func:`write`). The callback is process-wide (MuJoCo has one ``mjcb_passive``): it acts only
on data that carries the magic number and hands every other data to the C callback that was
set before it (:func:`install`). It reads the ``mjData`` fields at the offsets that MuJoCo's
own declarations give (:mod:`hule_viz.sim.mjlayout`); they belong to the MuJoCo library
loaded, so the compiled callback is cached on disk per MuJoCo build
(:mod:`hule_viz.sim.friction_cfunc`). Without numba (or with its JIT disabled) the same
update runs as a Python callback: correct, only slow.
"""

from __future__ import annotations

import ctypes
import logging
import math
import threading
from typing import Any

import mujoco
import numpy as np

from hule_viz._jit import AVAILABLE, njit
from hule_viz.errors import HuleVizError
from hule_viz.sim.mjlayout import offsets

__all__ = [
    "HEAD", "CallbackError", "bristle_gains", "callback", "install", "ran_since", "size", "write",
]  # fmt: skip

log = logging.getLogger(__name__)

MAGIC = int(np.frombuffer(b"HuleLuGr", dtype=np.int64)[0])
"""First userdata value (as int64 bits) of data whose friction the callback computes."""

HEAD = 4
"""Userdata values before the per-dof parameters: magic, n, t_last [s], nv."""

_PARAMS = 6
"""Parameters per dof: address, sigma0 [N m/rad], sigma1 [N m s/rad], f_c, f_s [N m], v_s."""

_lock = threading.Lock()
_callbacks: dict[int | None, Any] = {}
"""The callbacks built, by the address of the one each chains (kept alive: MuJoCo holds only
their addresses)."""
_installed: tuple[int | None, Any] = (None, None)
"""The address and the object of the callback :func:`install` last set."""


class CallbackError(HuleVizError, RuntimeError):
    """The ``mjcb_passive`` set before the friction's cannot be chained."""


def size(n: int) -> int:
    """``nuserdata`` for ``n`` friction dofs."""
    return HEAD + (_PARAMS + 1) * n if n else 0


def bristle_gains(
    f_s: np.ndarray, inertia: np.ndarray, z_ba: float, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """(sigma0 [N m/rad], sigma1 [N m s/rad]) per dof from the breakaway level f_s [N m], the
    dof's inertia [kg m^2] and the presliding displacement z_ba [rad] at physics step h [s].

    sigma0 = f_s / z_ba, capped at I (0.5 / h)^2 so that the bristle mode, explicit in MuJoCo's
    step, stays at omega_0 h <= 0.5 (the cap then lengthens the presliding displacement);
    sigma1 = 2 sqrt(sigma0 I), the mode critically damped.
    """
    f_s = np.asarray(f_s, dtype=float)
    inertia = np.maximum(np.asarray(inertia, dtype=float), 1e-12)
    s0 = np.minimum(f_s / z_ba, inertia * (0.5 / h) ** 2)
    return s0, 2.0 * np.sqrt(s0 * inertia)


def write(
    d: mujoco.MjData,
    dofs: np.ndarray,
    sigma0: np.ndarray,
    sigma1: np.ndarray,
    f_c: np.ndarray,
    f_s: np.ndarray,
    v_s: float,
) -> None:
    """Write the friction parameters into ``d.userdata`` with every deflection z = 0, the
    last update at ``d.time`` (after ``mj_resetData`` or on new data). f_s >= f_c [N m] (the
    breakaway level, :attr:`hule_viz.sim.device.Device.f_stiction`)."""
    n = len(dofs)
    ud = d.userdata
    ud[0] = np.array([MAGIC], dtype=np.int64).view(np.float64)[0]
    ud[1], ud[2], ud[3] = float(n), float(d.time), float(d.qvel.shape[0])
    prm = np.column_stack([np.asarray(dofs, float), sigma0, sigma1, f_c, f_s, np.full(n, v_s)])
    ud[HEAD : HEAD + _PARAMS * n] = prm.ravel()
    ud[HEAD + _PARAMS * n : HEAD + (_PARAMS + 1) * n] = 0.0


@njit(cache=True, fastmath=False, nogil=True)
def lugre_update(ud, qvel, qfrc, t):  # type: ignore[no-untyped-def]
    """The callback's work on one data: advance each z to time ``t`` [s] and add the friction
    torques to ``qfrc`` (the passive forces); ``ud``: the userdata (layout in the module doc)."""
    n = int(ud[1])
    dt = t - ud[2]
    ud[2] = t
    zs0 = HEAD + _PARAMS * n
    for k in range(n):
        b = HEAD + _PARAMS * k
        a = int(ud[b])
        s0, s1, fc, fs, vs = ud[b + 1], ud[b + 2], ud[b + 3], ud[b + 4], ud[b + 5]
        v = qvel[a]
        y = v / vs
        fade = math.exp(-y * y)
        g = max(fc + (fs - fc) * fade, 1e-12)  # f_c = 0 (stiction alone) fades to 0
        z = ud[zs0 + k]
        if dt > 0.0 and v != 0.0:
            z_slide = g / s0 if v > 0.0 else -g / s0
            z = z_slide + (z - z_slide) * math.exp(-s0 * abs(v) * dt / g)
            ud[zs0 + k] = z
        zdot = v - s0 * abs(v) * z / g
        qfrc[a] -= s0 * z + s1 * fade * zdot


def _jit_enabled() -> bool:
    if not AVAILABLE:
        return False
    from numba import config

    return not config.DISABLE_JIT


def _c_address(cb: Any) -> int | None:
    """The C address of an ``mjcb_passive`` value (None: no callback).

    Raises:
        CallbackError: the callback is a Python callable, which compiled code cannot call.
    """
    if cb is None:
        return None
    try:
        return ctypes.cast(cb, ctypes.c_void_p).value
    except (TypeError, ctypes.ArgumentError):
        raise CallbackError(
            f"mjcb_passive holds a Python callable ({cb!r}); the able device's friction runs "
            "in MuJoCo's step and calls the callback set before it only if it is a C function "
            "(a ctypes.CFUNCTYPE object or a numba cfunc's .ctypes)"
        ) from None


def _build(off: dict[str, int], chain: int | None) -> Any:
    """The callback for the mjData offsets ``off`` calling the C callback at ``chain`` (if
    any) for every other data: compiled (from the disk cache when nothing is chained) or,
    without numba, interpreted."""
    if not _jit_enabled():
        return _interpreted(off, chain)
    from hule_viz.sim import friction_cfunc

    fn = friction_cfunc.load(off) if chain is None else None
    return fn if fn is not None else friction_cfunc.in_memory(off, chain)


def _interpreted(off: dict[str, int], chain: int | None) -> Any:
    """The same callback in Python (no numba): the same numbers, interpreted."""
    dbl = ctypes.POINTER(ctypes.c_double)
    sig = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
    other = sig(chain) if chain is not None else None

    def view(addr: int, k: int) -> np.ndarray:
        return np.ctypeslib.as_array(ctypes.cast(addr, dbl), shape=(k,))

    @sig
    def passive(m: int, d: int) -> None:
        ud_addr = ctypes.c_int64.from_address(d + off["userdata"]).value
        if ud_addr == 0 or ctypes.c_int64.from_address(ud_addr).value != MAGIC:
            if other is not None:
                other(m, d)
            return
        head = view(ud_addr, HEAD)
        n, nv = int(head[1]), int(head[3])
        ud = view(ud_addr, HEAD + (_PARAMS + 1) * n)
        qvel = view(ctypes.c_int64.from_address(d + off["qvel"]).value, nv)
        qfrc = view(ctypes.c_int64.from_address(d + off["qfrc_passive"]).value, nv)
        lugre_update(ud, qvel, qfrc, ctypes.c_double.from_address(d + off["time"]).value)

    return passive


def install() -> None:
    """Make MuJoCo's ``mjcb_passive`` the friction callback, chaining the one set before.

    MuJoCo has one passive-force callback per process. The friction callback acts on data
    that carries its magic number (:func:`write`) and calls the C callback that was set before
    it (a user's own) for every other data, so a user's callback keeps working for the user's
    models. Called by every plant with friction at construction and reset: if another
    callback has replaced this one since, it is chained in turn.

    Raises:
        CallbackError: the callback set before is a Python callable.
        LayoutError: the ``mjData`` layout of the loaded MuJoCo cannot be derived
            (:mod:`hule_viz.sim.mjlayout`).
    """
    global _installed
    with _lock:
        here = _c_address(mujoco.get_mjcb_passive())
        if here is not None and here == _installed[0]:
            return
        cb = _callbacks.get(here)
        if cb is None:
            cb = _callbacks[here] = _build(offsets(), here)
            log.debug("friction callback built (chained: %s)", here is not None)
        mujoco.set_mjcb_passive(_pointer(cb))
        _installed = (_c_address(mujoco.get_mjcb_passive()), cb)


def callback() -> Any:
    """The friction callback that MuJoCo's ``mjcb_passive`` holds (a numba ``CFunc``, or a
    ctypes function without numba), or None if it is not installed or was replaced since."""
    here = _c_address(mujoco.get_mjcb_passive())
    return _installed[1] if here is not None and here == _installed[0] else None


def _pointer(cb: Any) -> Any:
    return cb.ctypes if hasattr(cb, "ctypes") else cb


def ran_since(d: mujoco.MjData, t: float) -> bool:
    """Whether the friction callback has updated ``d`` at a time >= ``t`` [s] (after a step
    from ``t``: False if another callback had replaced it)."""
    return bool(d.userdata[2] >= t)
