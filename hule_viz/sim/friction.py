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
(:func:`write`). The callback is process-wide (MuJoCo has one ``mjcb_passive``) and acts only
on data that carries the magic number; it reads the ``mjData`` fields through their offsets in
the C struct, found once per process by :func:`_offsets`; the offsets belong to the MuJoCo
library loaded, so the compiled callback is cached on disk per MuJoCo build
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

__all__ = ["HEAD", "bristle_gains", "install", "size", "write"]

log = logging.getLogger(__name__)

MAGIC = int(np.frombuffer(b"HuleLuGr", dtype=np.int64)[0])
"""First userdata value (as int64 bits) of data whose friction the callback computes."""

HEAD = 4
"""Userdata values before the per-dof parameters: magic, n, t_last [s], nv."""

_PARAMS = 6
"""Parameters per dof: address, sigma0 [N m/rad], sigma1 [N m s/rad], f_c, f_s [N m], v_s."""

_lock = threading.Lock()
_callback: Any = None  # kept alive: MuJoCo holds only its address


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


def _offsets() -> dict[str, int]:
    """Byte offsets in the ``mjData`` struct of ``qvel``, ``qfrc_passive``, ``userdata`` (the
    pointers) and ``time``, read off a probe data. A zero-length array shares its address with
    the array after it, so the last pointer field holding an array's address is that array's."""
    xml = (
        "<mujoco><size nuserdata='3'/><worldbody><body><joint type='slide'/>"
        "<geom size='.1' mass='1'/></body></worldbody></mujoco>"
    )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.time = 1234.5678125
    want = {
        "qvel": d.qvel.ctypes.data,
        "qfrc_passive": d.qfrc_passive.ctypes.data,
        "userdata": d.userdata.ctypes.data,
    }
    t_bits = int(np.array([d.time]).view(np.int64)[0])
    found: dict[str, int] = {}
    base = int(d._address)
    off = 0
    while off < 1 << 20 and not (len(found) == 4 and off > max(found.values()) + 512):
        v = ctypes.c_int64.from_address(base + off).value
        for k, a in want.items():
            if v == a:
                found[k] = off
        if v == t_bits and "time" not in found:
            found["time"] = off
        off += 8
    if len(found) != 4:
        raise RuntimeError(f"cannot locate the mjData fields the friction callback reads: {found}")
    d2 = mujoco.MjData(m)  # the same offsets must read another data's arrays
    for k in want:
        if (
            ctypes.c_int64.from_address(int(d2._address) + found[k]).value
            != getattr(d2, k).ctypes.data
        ):
            raise RuntimeError(f"mjData.{k} is not at offset {found[k]}")
    return found


def _jit_enabled() -> bool:
    if not AVAILABLE:
        return False
    from numba import config

    return not config.DISABLE_JIT


def _cached_or_compiled(off: dict[str, int]) -> Any:
    """The compiled callback (numba ``cfunc``) reading the data at offsets ``off``: from the
    disk cache (:mod:`hule_viz.sim.friction_cfunc`), else compiled in memory from the same
    source."""
    from hule_viz.sim import friction_cfunc

    fn = friction_cfunc.load(off)
    return fn if fn is not None else friction_cfunc.in_memory(off)


def _interpreted(off: dict[str, int]) -> Any:
    """The same callback in Python (no numba): the same numbers, interpreted."""
    dbl = ctypes.POINTER(ctypes.c_double)

    def view(addr: int, k: int) -> np.ndarray:
        return np.ctypeslib.as_array(ctypes.cast(addr, dbl), shape=(k,))

    @ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
    def passive(_m: int, d: int) -> None:
        ud_addr = ctypes.c_int64.from_address(d + off["userdata"]).value
        if ud_addr == 0 or ctypes.c_int64.from_address(ud_addr).value != MAGIC:
            return
        head = view(ud_addr, HEAD)
        n, nv = int(head[1]), int(head[3])
        ud = view(ud_addr, HEAD + (_PARAMS + 1) * n)
        qvel = view(ctypes.c_int64.from_address(d + off["qvel"]).value, nv)
        qfrc = view(ctypes.c_int64.from_address(d + off["qfrc_passive"]).value, nv)
        lugre_update(ud, qvel, qfrc, ctypes.c_double.from_address(d + off["time"]).value)

    return passive


def install() -> None:
    """Install the friction callback as MuJoCo's ``mjcb_passive`` (once per process).

    Raises:
        RuntimeError: another ``mjcb_passive`` is installed (MuJoCo has one per process).
    """
    global _callback
    with _lock:
        if _callback is not None and mujoco.get_mjcb_passive() is not None:
            return
        if _callback is None:
            if mujoco.get_mjcb_passive() is not None:
                raise RuntimeError("another mjcb_passive is installed; the friction needs it")
            off = _offsets()
            _callback = (_cached_or_compiled if _jit_enabled() else _interpreted)(off)
            log.debug("friction callback installed (mjData offsets %s)", off)
        mujoco.set_mjcb_passive(_callback.ctypes if hasattr(_callback, "ctypes") else _callback)
