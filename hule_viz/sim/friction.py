"""LuGre dry friction of the motor-side joints, applied between MuJoCo's physics steps
(docs/device.md).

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

Integration: the plant steps MuJoCo one physics step h at a time (:func:`steps`). Before each
step :func:`apply` advances z from the time of its previous update to the present at the
present speed, exactly for that speed (z relaxes exponentially to its sliding value
g sign(v) / sigma0), so the stiff bristle needs no finer step, and writes tau_f into
``mjData.qfrc_applied`` of the friction dofs, which the step then holds (an external
generalized force, as documented for ``qfrc_applied``). The bristle mode sqrt(sigma0 / I) on
the dof's inertia I is explicit in MuJoCo's step: :func:`bristle_gains` caps sigma0 at
I (0.5 / h)^2 (omega_0 h <= 0.5) and damps the mode critically, sigma1 = 2 sqrt(sigma0 I).
No MuJoCo callback is set: the process-wide ``mjcb_passive`` stays the user's.

State and parameters live in ``mjData.userdata`` (:data:`HEAD` + 7 n values): n, the time of
the last update, then per dof (address, sigma0, sigma1, f_c, f_s, v_s), then the n deflections
z. A copy of the data (a trial's branch, a lockstep state) carries z along; ``mj_resetData``
clears it all, so the plant writes the parameters again after each reset (:func:`write`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from hule_viz._jit import njit
from hule_viz.sim import mjc

__all__ = ["HEAD", "apply", "bristle_gains", "direct", "size", "step_python", "steps", "write"]

HEAD = 2
"""Userdata values before the per-dof parameters: n, t_last [s]."""

_PARAMS = 6
"""Parameters per dof: address, sigma0 [N m/rad], sigma1 [N m s/rad], f_c, f_s [N m], v_s."""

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
    ud[0], ud[1] = float(n), float(d.time)
    prm = np.column_stack([np.asarray(dofs, float), sigma0, sigma1, f_c, f_s, np.full(n, v_s)])
    ud[HEAD : HEAD + _PARAMS * n] = prm.ravel()
    ud[HEAD + _PARAMS * n : HEAD + (_PARAMS + 1) * n] = 0.0


@njit(cache=True, fastmath=False, nogil=True)
def apply(ud, qvel, qfrc, t):  # type: ignore[no-untyped-def]
    """Advance each z to time ``t`` [s] at the present speeds ``qvel`` and write the friction
    torques tau_f [N m] into ``qfrc`` (``qfrc_applied``) of the friction dofs; ``ud``: the
    userdata (layout in the module doc). At an unchanged time z stays as it is."""
    n = int(ud[0])
    dt = t - ud[1]
    ud[1] = t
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
        qfrc[a] = -(s0 * z + s1 * fade * zdot)


if mjc.AVAILABLE:

    @njit(cache=True, fastmath=False, nogil=True)
    def steps(fn_step, fn_state, m, d, ud, qvel, qfrc, t, nstep):  # type: ignore[no-untyped-def]
        """``nstep`` physics steps of data ``d`` (model ``m``; int64 addresses), each after
        :func:`apply` at the data's present time: ``fn_step`` / ``fn_state`` are the
        addresses of ``mj_step`` / ``mj_getState`` (:func:`hule_viz.sim.mjc.c_functions`);
        ``ud``, ``qvel``, ``qfrc`` the data's ``userdata``, ``qvel``, ``qfrc_applied``; ``t``
        a float64 (1,) scratch that receives ``d.time``."""
        for _ in range(nstep):
            mjc.call_state(fn_state, m, d, t.ctypes.data, mjc.STATE_TIME)
            apply(ud, qvel, qfrc, t[0])
            mjc.call_md(fn_step, m, d)


def step_python(m: mujoco.MjModel, d: mujoco.MjData, nstep: int) -> None:
    """:func:`steps` through the bindings (any model; MuJoCo's errors raise): the same
    numbers, one ``mj_step`` call per physics step."""
    ud, qvel, qfrc = d.userdata, d.qvel, d.qfrc_applied
    for _ in range(nstep):
        apply(ud, qvel, qfrc, d.time)
        mujoco.mj_step(m, d)


def direct(m: mujoco.MjModel) -> tuple[int, int] | None:
    """(mj_step, mj_getState) addresses for :func:`steps` on model ``m``, or None where the
    bindings must step it (no numba or MuJoCo library found, or a model whose step could
    raise: :func:`hule_viz.sim.mjc.model_ok`)."""
    funcs = mjc.c_functions()
    if funcs is None or mjc.model_ok(m):
        return None
    return funcs["mj_step"], funcs["mj_getState"]
