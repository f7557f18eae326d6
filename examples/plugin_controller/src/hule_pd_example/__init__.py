"""A Jacobian-transpose PD controller with gravity compensation: a hule_viz plug-in.

    tau = g(q) + J^T ([K_p e_p + B_p e_v ; K_o e_o + B_o e_w] + f_c - f_h) - b_q qd   (task)
    tau = g(q) + k_q (q_d - q) + b_q (qd_d - qd) - J^T f_h                            (joint)

e_p = x_d - x [m], e_v = xd_d - J_v qd [m/s], e_o = log(R_d R^T) [rad], e_w its rate. K_p and
B_p are the session's desired impedance (``K_d``, ``B_d``, translational part); the rotation
is held by small fixed gains. g is the gravity of the controller's nominal model (the
exoskeleton without the person's arm); the arm's weight, measured at the handle as f_h, is
cancelled, and the virtual wall's wrench f_c is rendered through J^T. No adaptation here.

Installing this package registers it: its pyproject.toml declares the entry point
``jtpd = "hule_pd_example:make_jtpd"`` in the group ``hule_viz.controllers``; then
``hule-viz run --controller jtpd`` runs it, the page lists it, and Z-width sweeps it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from hule_viz import Controller, Measurement, Reference

__all__ = ["JacobianTransposePD", "make_jtpd"]


class JacobianTransposePD(Controller):
    """tau = g(q) + J^T (spring-damper toward the reference) (``--controller jtpd``)."""

    name = "jtpd"

    def __init__(self, model: pin.Model, K_d: np.ndarray, B_d: np.ndarray) -> None:
        self.model, self.data = model, model.createData()
        self.K_p = np.asarray(K_d[:3], dtype=float).copy()
        self.B_p = np.asarray(B_d[:3], dtype=float).copy()
        self.K_o, self.B_o = 5.0, 0.5
        """Orientation gains [N m/rad, N m s/rad]."""
        self.k_q, self.b_q = 200.0, 2.0
        """Joint-mode gains [N m/rad, N m s/rad]; b_q also damps every joint in task mode."""
        self.f = np.zeros(3)

    def set_params(self, **params: Any) -> None:
        """Live K_d and B_d (the translational part)."""
        if "K_d" in params:
            self.K_p = np.asarray(params["K_d"], dtype=float)[:3].copy()
        if "B_d" in params:
            self.B_p = np.asarray(params["B_d"], dtype=float)[:3].copy()

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        g = pin.computeGeneralizedGravity(self.model, self.data, meas.q)
        if ref.mode == "joint":
            self.f[:] = 0.0
            pd = self.k_q * (ref.q - meas.q) + self.b_q * (ref.qd - meas.qd)
            return g + pd - meas.J.T @ meas.f_h
        e_o = pin.log3(ref.R @ meas.R.T)
        self.f[:] = self.K_p * (ref.x - meas.x) + self.B_p * (ref.xd[:3] - meas.xd[:3])
        m = self.K_o * e_o + self.B_o * (ref.xd[3:] - meas.xd[3:])
        wrench = np.concatenate([self.f, m]) + meas.f_c - meas.f_h
        return g + meas.J.T @ wrench - self.b_q * meas.qd

    def channels(self) -> tuple[str, ...]:
        return ("pd_f_x", "pd_f_y", "pd_f_z")

    def channel_doc(self) -> dict[str, str]:
        return {f"pd_f_{a}": f"[N] PD force along {a}" for a in "xyz"}

    def write_channels(self, out: np.ndarray) -> None:
        out[:3] = self.f

    def telemetry(self) -> dict[str, Any]:
        return {"pd_force": self.f.copy()}


def make_jtpd(robot: Any, cfg: Any) -> JacobianTransposePD:
    """Jacobian-transpose PD with gravity compensation (an example plug-in).

    The factory the entry point names: ``(robot, cfg) -> Controller``.
    """
    return JacobianTransposePD(robot.pin_nominal, cfg.impedance.K_d, cfg.impedance.B_d)
