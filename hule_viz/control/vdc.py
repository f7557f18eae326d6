"""Subsystem-based adaptive impedance control: VDC with the natural adaptation law.

Hejrati & Mattila 2023, eq. 2-26 and Appendix A-B; docs/theory.md#vdc-frames-and-u-maps and the
sections after it. The 7-DoF chain is cut
into 7 rigid-body subsystems (links, frames {B_i} at the joints) and 7 actuator subsystems.

Kinematics (eq. 6-7, 17), computed for all links at once. The world-frame spatial velocity of
link i about the world origin is the sum of the first i columns of the world Jacobian, so

    ^{B_i}V   = X_i^-1 sum_{j<=i} J_j qd_j              (= eq. 6-7 unrolled)
    ^{B_i}V_r = X_i^-1 sum_{j<=i} J_j qd_r,j            (eq. 17)
    d/dt ^{B_i}V_r = X_i^-1 sum_{j<=i} (J_j qdd_r,j + Jdot_j qd_r,j) - ^{B_i}V x ^{B_i}V_r

with X_i^-1 the map from world coordinates about the origin to {B_i} coordinates and "x" the
motion cross product; the last term is the derivative of X_i^-1 along the ACTUAL motion, so
d/dt ^{B_i}V_r is the exact time derivative of the body-frame components (no difference
quotient). Jdot is Pinocchio's computeJointJacobiansTimeVariation at the measured (q, qd).

Required velocity (eq. 18, 23, 24): X_r' = X_d' + Gamma_x (X_d - X) + Gamma_f (f_d - f) with
Gamma_f = B_d^-1, Gamma_x = K_d B_d^-1, orientation error log(R_d R^T) (the rotation vector of
the quaternion error q_d q^-1), and qd_r = J^T (J J^T)^-1 X_r'. f is the force the HULE exerts
on its surroundings, f = -(f_h + f_c) (eq. 21 with f_h the person's force on the handle and
f_c the wall's, see :mod:`hule_viz.control.base`). qdd_r is the backward difference of qd_r
passed through a first-order low-pass (``qdd_filter_hz``): X_r' contains the sampled force,
whose analytic derivative does not exist. During regulation (Fig. 3b) qd_r = qd_d + lambda
(q_d - q) in joint space.

Local laws. Rigid body (eq. 11-12): ^{B_i}F*_r = W_i phi_hat_i + K_D e_V,i + K_I int e_V,i with
e_V = V_r - V and W_i the regressor M V_r' + C(w) V_r + G. Force recursion tip to base (eq. 8,
10): ^{B_i}F_r = ^{B_i}F*_r + ^{B_i}U_{T_i} ^{T_i}F_r with ^{T_7}F_r = f_d (Appendix B). It is
evaluated in world coordinates about the origin, where U becomes a sum: the wrench at cut i is
the sum of the net wrenches of links i..7 and the tip. Actuator (eq. 13-16): tau*_r,i =
W_ai phi_hat_ai + k_d e_a,i + k_I int e_a,i with W_ai phi_ai = I_m,i qdd_r,i, e_a = qd_r - qd.
Joint torque (eq. 14): tau_i = tau*_r,i + kappa_i^T ^{B_i}F_r.

Adaptation (Lemma 1): s_Bi = W_i^T e_V,i and s_ai = W_ai^T e_a,i drive the NAL on the
pseudo-inertias, one gain gamma, a discrete step that stays positive definite
(:mod:`hule_viz.control.nal`). The estimates start at the exoskeleton's nominal parameters
WITHOUT the person's arm; the true plant carries the arm.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from hule_viz.control import _kernels, _kernels_law, _kernels_vpf
from hule_viz.control._kernels import K_DJ, K_F, K_J, K_P, K_QD, K_QDR, K_R, K_TAU
from hule_viz.control._kernels_linalg import SINGULAR_REASON
from hule_viz.control.base import Measurement
from hule_viz.control.kinematics import chain_of
from hule_viz.control.nal import NaturalAdaptation, bregman_logdet_batch, phi_to_L_batch
from hule_viz.control.regressor import (
    G0,
    actuator_inertia,
    actuator_phi,
    inertia_from_phi,
    mass_matrix,
    phi_from_inertia,
    regressor_batch,
)
from hule_viz.control.telemetry import channel_doc, channel_names
from hule_viz.sim.trajectory import Reference

if TYPE_CHECKING:
    from hule_viz.config import SessionConfig
    from hule_viz.model import RobotModel

__all__ = ["VdcController", "link_parameters", "make_vdc"]


def link_parameters(model: pin.Model) -> np.ndarray:
    """phi (n, 10) of each link in its joint frame {B_i} (paper order) from a Pinocchio model."""
    out = []
    for i in range(1, model.njoints):
        Y = model.inertias[i]
        out.append(phi_from_inertia(Y.mass, Y.lever, Y.inertia))
    return np.array(out)


def _levi_civita() -> np.ndarray:
    eps = np.zeros((3, 3, 3))
    eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
    eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
    return eps


_EPS = _levi_civita()


def _motion_cross_tensor() -> np.ndarray:
    """C (6, 6, 6) with (a x b)_i = C_ijk a_j b_k, [v; w] x [u; z] = [w x u + v x z; w x z]."""
    C = np.zeros((6, 6, 6))
    C[:3, 3:, :3] = _EPS  # w x u
    C[:3, :3, 3:] = _EPS  # v x z
    C[3:, 3:, 3:] = _EPS  # w x z
    return C


_CRM = _motion_cross_tensor()
_Z_WEIGHTS = np.zeros(10)
_Z_WEIGHTS[6] = 1.0  # actuator embedding about the joint axis: W_ai picks I_zz (regressor.py)


class _Flows:
    """What one control step leaves for the telemetry (:meth:`VdcController.write_channels`):
    the step's kinematics, required cut wrenches, qd, qd_r and tau (``kin``, filled by the
    kernels in place, :data:`~hule_viz.control._kernels_vpf.KIN_COLS`), the step's measured
    arrays (references, not copies) and the true links (``body``)."""

    def __init__(self, robot: RobotModel, phi_true: np.ndarray, I_m_true: np.ndarray) -> None:
        n = robot.n
        self.kin = np.zeros((n, _kernels_vpf.KIN_COLS))
        z6 = np.zeros(6)
        self.f_h = self.f_c = self.f_d = self.xd = self.X_r_dot = z6
        self.x_ee = np.zeros(3)
        self.task = False
        self.ready = False
        """False until a step has been computed (the channels then read 0)."""
        self.ws = np.zeros(_kernels_vpf.workspace_size(n))
        """Workspace of the channel kernel (its temporaries, no allocation per step)."""
        self.body = np.zeros((n, _kernels_vpf.BODY_COLS))
        for i, phi in enumerate(phi_true):
            m, c, I_c = inertia_from_phi(phi)
            self.body[i, 0], self.body[i, 1] = I_m_true[i], m
            self.body[i, 2:5], self.body[i, 5:14] = c, I_c.reshape(9)


class VdcController:
    """The paper's controller (``--controller vdc``). Touch from one thread only."""

    name = "vdc"

    def __init__(
        self,
        robot: RobotModel,
        cfg: SessionConfig,
        *,
        lambda_joint: float = 10.0,
        qdd_filter_hz: float = 40.0,
        k_null: float = 0.0,
        use_kernels: bool = True,
    ) -> None:
        self.robot = robot
        self.model = robot.pin_nominal
        self.data = self.model.createData()
        self.n = robot.n
        self.T = cfg.plant.T
        g = cfg.vdc
        self.K_D, self.K_I, self.k_d, self.k_I = g.K_D, g.K_I, g.k_d, g.k_I
        self.K_d = np.asarray(cfg.impedance.K_d, dtype=float).copy()
        self.B_d = np.asarray(cfg.impedance.B_d, dtype=float).copy()
        self.lambda_joint = lambda_joint
        """Regulator gain [1/s] (Fig. 3b)."""
        self.k_null = k_null
        """Optional null-space posture gain [1/s] added to qd_r (0 = the paper's eq. 18)."""
        self.use_kernels = use_kernels and _kernels.AVAILABLE
        """Run the compiled kernels (same arithmetic as the numpy reference path)."""
        self._beta = 1.0 - math.exp(-2.0 * math.pi * qdd_filter_hz * self.T)
        self.phi_nominal = link_parameters(robot.pin_nominal)
        self.phi_true = link_parameters(robot.pin_model)
        self.I_m_true = np.asarray(robot.armature, dtype=float).copy()
        self.rb = NaturalAdaptation(self.phi_nominal, g.gamma)
        # the actuators' nominal inertia is the data sheet's: the true armature
        self.act = NaturalAdaptation.for_actuators(self.I_m_true, g.gamma)
        self._L_true = phi_to_L_batch(self.phi_true)
        self._La_true = phi_to_L_batch(np.stack([actuator_phi(v) for v in self.I_m_true]))
        self._jids = list(range(1, self.model.njoints))
        self.fid = self.model.getFrameId(robot.ee_frame)
        self._Xinv = np.zeros((self.n, 6, 6))  # world (about the origin) -> {B_i} coordinates
        self._Sp = np.zeros((self.n, 3, 3))
        chain = chain_of(self.model, robot.ee_frame)  # the joints' placements and axes
        self._place_R, self._place_p, self._axes = chain.place_R, chain.place_p, chain.axes
        self._s_B, self._s_a = np.zeros((self.n, 10)), np.zeros((self.n, 10))
        self._sincos = (np.zeros(self.n), np.zeros(self.n))
        self._tel = _Flows(robot, self.phi_true, self.I_m_true)
        self._zero_state()

    # ------------------------------------------------------------------ protocol
    def _zero_state(self) -> None:
        n = self.n
        self.int_eV = np.zeros((n, 6))
        self.int_ea = np.zeros(n)
        self.qd_r_prev: np.ndarray | None = None
        self.qdd_r = np.zeros(n)
        self.e_V = np.zeros((n, 6))
        self.e_a = np.zeros(n)
        self.p_T7 = 0.0
        self.X_r_dot = np.zeros(6)
        self._tel.ready = False
        self._cs = np.zeros(2)
        """The compiled law's (p_T7 [W], qd_r_prev set) (:mod:`._kernels_law`)."""

    def reset(self, meas: Measurement) -> None:
        """Zero the integrators; the estimates restart from the nominal model."""
        self._zero_state()
        self.rb.reset(self.phi_nominal)
        self.act.reset()

    def set_params(self, **params: Any) -> None:
        """K_d, B_d (6,), gamma (inf freezes) change live; the estimates are kept."""
        for key, value in params.items():
            if key in ("K_d", "B_d"):
                setattr(self, key, np.asarray(value, dtype=float).copy())
            elif key == "gamma":
                self.rb.gamma = value
                self.act.gamma = value

    # ------------------------------------------------------------------ the law
    def required_task_velocity(self, meas: Measurement, ref: Reference) -> np.ndarray:
        """X_r' of eq. 23-24 (6,) [m/s, rad/s], world-aligned at the end effector."""
        e = np.concatenate([ref.x - meas.x, pin.log3(ref.R @ meas.R.T)])
        f = -(meas.f_h + meas.f_c)  # the force the HULE exerts on its surroundings (eq. 21)
        return ref.xd + (self.K_d * e + (ref.f_d - f)) / self.B_d

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        if self.use_kernels:
            return self._compute_kernel(meas, ref)
        q, qd = meas.q, meas.qd
        # ---- required joint velocity (eq. 18 / regulation)
        if ref.mode == "joint":
            qd_r = ref.qd + self.lambda_joint * (ref.q - q)
            self.X_r_dot = meas.J @ qd_r
        else:
            qd_r = self._task_velocity_numpy(meas, ref)
        if self.qd_r_prev is None:
            self.qd_r_prev = qd_r.copy()
        # ---- its filtered derivative, the torques (eq. 14) and the integrators
        self.qdd_r += self._beta * ((qd_r - self.qd_r_prev) / self.T - self.qdd_r)
        tau, s_B, s_a = self.torques(q, qd, qd_r, self.qdd_r, ref.f_d, meas.x)
        self.int_eV += self.e_V * self.T
        self.int_ea += self.e_a * self.T
        self.qd_r_prev = qd_r
        self._told(meas, ref)
        # ---- adaptation (Lemma 1): one step of the NAL per control period
        self.rb.step(s_B, self.T)
        self.act.step(s_a, self.T)
        return tau

    def _compute_kernel(self, meas: Measurement, ref: Reference) -> np.ndarray:
        """:meth:`compute` as one call of the compiled law (:mod:`._kernels_law`), the one
        the lockstep batch runs too; Python finishes what the kernel reports."""
        n = self.n
        cs = self._cs
        if self.qd_r_prev is None:
            self.qd_r_prev = np.zeros(n)
            cs[1] = 0.0
        else:
            cs[1] = 1.0
        cs[0] = self.p_T7
        tau, s_B, s_a = np.empty(n), self._s_B, self._s_a
        C_rb, C_act = self.rb.factor, self.act.factor  # stepped in place by the law
        sn, cn = self._sincos
        _kernels.sincos_into(meas.q, sn, cn)
        status = _kernels_law.vdc_law_into(
            ref.mode == "joint", sn, cn, meas.q, meas.qd, meas.J, meas.x, meas.R, meas.xd,
            meas.f_h, meas.f_c, ref.q, ref.qd, ref.x, ref.R, ref.xd, ref.f_d,
            self.lambda_joint, self.k_null, self.robot.q_start, self.K_d, self.B_d,
            self._beta, self.T, self.K_D, self.K_I, self.k_d, self.k_I, G0, self._place_R,
            self._place_p, self._axes, self.rb._inv_gamma, self.act._inv_gamma,
            self.rb._frozen, self.act._frozen, self.qd_r_prev, cs, self.qdd_r,
            self.int_eV, self.int_ea, self.e_V, self.e_a, self.X_r_dot, C_rb, C_act,
            self._tel.kin, tau, s_B, s_a,
        )  # fmt: skip
        if status == _kernels_law.SINGULAR:
            raise np.linalg.LinAlgError(SINGULAR_REASON)
        self.p_T7 = float(cs[0])
        self._told(meas, ref)
        if status == _kernels_law.NAL_RB:  # the exact step of Lemma 1 in Python
            self.rb.step(s_B, self.T)
        elif not self.rb._frozen:
            self.rb._invalidate()  # its factor moved in place
        if status != _kernels_law.OK:
            self.act.step(s_a, self.T)
        elif not self.act._frozen:
            self.act._invalidate()
        return tau

    def _told(self, meas: Measurement, ref: Reference) -> None:
        """The step's inputs for the telemetry (:meth:`write_channels`)."""
        tel = self._tel
        tel.f_h, tel.f_c = meas.f_h, meas.f_c
        tel.f_d, tel.x_ee, tel.xd, tel.X_r_dot = ref.f_d, meas.x, meas.xd, self.X_r_dot
        tel.task = ref.mode != "joint"
        tel.ready = True

    def _task_velocity_numpy(self, meas: Measurement, ref: Reference) -> np.ndarray:
        """qd_r of eq. 18 in task mode (numpy reference of ``vdc_task_velocity_into``); sets
        X_r_dot and p_T7."""
        J = meas.J
        X_r_dot = self.required_task_velocity(meas, ref)
        if self.k_null:
            u = self.k_null * (self.robot.q_start - meas.q)
            # qd_r = J+ X_r' + (I - J+ J) u = u + J+ (X_r' - J u)
            qd_r = u + J.T @ np.linalg.solve(J @ J.T, X_r_dot - J @ u)
        else:
            qd_r = J.T @ np.linalg.solve(J @ J.T, X_r_dot)  # eq. 18
        self.X_r_dot = X_r_dot
        f = -(meas.f_h + meas.f_c)
        self.p_T7 = float((X_r_dot - meas.xd) @ (ref.f_d - f))  # eq. B.8 (VPF at T_7)
        return qd_r

    def torques(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        qd_r: np.ndarray,
        qdd_r: np.ndarray,
        f_d: np.ndarray,
        x_ee: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint torques of eq. 14 and the adaptation signals (s_B (n, 10), s_a (n, 10))."""
        tel = self._tel
        if self.use_kernels:
            tau_a_r, e_V, s_B = _kernels_vpf.vdc_step_cut(
                q, qd, qd_r, qdd_r, self.rb.phi, self.int_eV, self.K_D, self.K_I, f_d, x_ee, G0,
                self._place_R, self._place_p, self._axes, tel.kin,
            )  # fmt: skip
        else:
            m, d = self.model, self.data
            pin.computeJointJacobiansTimeVariation(m, d, q, qd)
            R = np.array([d.oMi[j].rotation for j in self._jids])  # (n, 3, 3) R_WB
            p = np.array([d.oMi[j].translation for j in self._jids])  # (n, 3)
            tau_a_r, e_V, s_B = self._forces_numpy(d.J, d.dJ, R, p, qd, qd_r, qdd_r, f_d, x_ee)
            kin = tel.kin
            kin[:, K_R : K_R + 9], kin[:, K_P : K_P + 3] = R.reshape(-1, 9), p
            kin[:, K_J : K_J + 6], kin[:, K_DJ : K_DJ + 6] = d.J.T, d.dJ.T
            kin[:, K_QD], kin[:, K_QDR] = qd, qd_r
        e_a = qd_r - qd
        W_a = qdd_r[:, None] * _Z_WEIGHTS  # (n, 10), eq. 16
        I_m_hat = self.act.phi @ _Z_WEIGHTS
        tau_star = I_m_hat * qdd_r + self.k_d * e_a + self.k_I * self.int_ea
        self.e_V, self.e_a = e_V, e_a
        tau = tau_star + tau_a_r
        tel.kin[:, K_TAU] = tau
        return tau, s_B, W_a * e_a[:, None]

    def _forces_numpy(
        self,
        Jw: np.ndarray,
        dJw: np.ndarray,
        R: np.ndarray,
        p: np.ndarray,
        qd: np.ndarray,
        qd_r: np.ndarray,
        qdd_r: np.ndarray,
        f_d: np.ndarray,
        x_ee: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference numpy form of :func:`hule_viz.control._kernels.vdc_forces`."""
        RT = R.transpose(0, 2, 1)
        Sp = self._Sp
        Sp[:, 0, 1], Sp[:, 0, 2], Sp[:, 1, 2] = -p[:, 2], p[:, 1], -p[:, 0]
        Sp[:, 1, 0], Sp[:, 2, 0], Sp[:, 2, 1] = p[:, 2], -p[:, 1], p[:, 0]
        Xinv = self._Xinv
        Xinv[:, :3, :3] = RT
        Xinv[:, 3:, 3:] = RT
        Xinv[:, :3, 3:] = -RT @ Sp  # v_B = R^T (v_O + w x p)
        # world spatial velocities about the origin (3 kinds x n links x 6), then body frames
        Vw = np.stack([Jw * qd, Jw * qd_r, Jw * qdd_r + dJw * qd_r]).cumsum(axis=2)
        V, V_r, dV_r = np.einsum("nij,kjn->kni", Xinv, Vw)
        dV_r -= np.einsum("ijk,nj,nk->ni", _CRM, V, V_r)  # derivative of X^-1 along the motion
        e_V = V_r - V
        W = regressor_batch(dV_r, V_r, V[:, 3:], R)
        F_star = (W @ self.rb.phi[:, :, None])[:, :, 0] + self.K_D * e_V + self.K_I * self.int_eV
        Fw = np.einsum("nji,nj->ni", Xinv, F_star)  # body wrenches -> world, about the origin
        tip = np.concatenate([f_d[:3], f_d[3:] + pin.skew(x_ee) @ f_d[:3]])
        F_cut = np.cumsum(Fw[::-1], axis=0)[::-1] + tip  # wrench at cut i: links i..n + tip
        self._tel.kin[:, K_F : K_F + 6] = F_cut
        tau_a_r = np.einsum("in,ni->n", Jw, F_cut)  # kappa_i^T ^{B_i}F_r
        return tau_a_r, e_V, np.einsum("nij,ni->nj", W, e_V)

    # ------------------------------------------------------------------ telemetry
    def accompanying_function(self) -> float:
        """nu(t) of eq. 25 [J] with the TRUE subsystem inertias (a simulation-only view)."""
        K_I, k_I = self.K_I, self.k_I
        nu = 0.5 * K_I * float(np.sum(self.int_eV**2)) + 0.5 * k_I * float(np.sum(self.int_ea**2))
        for i in range(self.n):
            M = mass_matrix(self.phi_true[i])
            nu += 0.5 * float(self.e_V[i] @ M @ self.e_V[i])
        nu += 0.5 * float(np.sum(self.I_m_true * self.e_a**2))
        g = float(np.min(self.rb.gamma))
        if math.isfinite(g):
            nu += g * float(np.sum(bregman_logdet_batch(self._L_true, self.rb.L)))
        g_a = float(np.min(self.act.gamma))
        if math.isfinite(g_a):
            nu += g_a * float(np.sum(bregman_logdet_batch(self._La_true, self.act.L)))
        return nu

    def channels(self) -> tuple[str, ...]:
        """The names :meth:`write_channels` fills (``telemetry.channel_names("vdc", n)``)."""
        return channel_names("vdc", self.n)

    def channel_doc(self) -> dict[str, str]:
        """Unit and meaning of each channel."""
        return channel_doc("vdc", self.n)

    def true_masses(self) -> np.ndarray:
        """The TRUE link masses (n,) [kg] (the exoskeleton with the person's arm): what the
        ``m_hat_i`` channels estimate."""
        return self.phi_true[:, 0].copy()

    def write_channels(self, out: np.ndarray) -> None:
        """Fill ``out[:len(channels())]`` with this step's telemetry (no allocation on the Python
        side; one compiled call): ``vpf_1..vpf_n`` the virtual power flows p_{B_i} [W] at the
        cut driving link i, ``vpf_tip`` p_{T_7} [W] (B.8), ``m_hat_1..m_hat_n`` the estimated
        link masses [kg] (after this step's adaptation) and ``imp_res`` the eq. 20 residual
        [N] (:mod:`hule_viz.control._kernels_vpf`). Before the first step: zeros.
        """
        t = self._tel
        if not t.ready:
            out[: 2 * self.n + 2] = 0.0
            return
        _kernels_vpf.vdc_channels(
            t.kin, t.body, t.f_h, t.f_c, t.f_d, t.x_ee, self.rb.phi, self.B_d, t.X_r_dot, t.xd,
            t.task, out, t.ws,
        )  # fmt: skip

    def power_flows(
        self, qd: np.ndarray, qd_r: np.ndarray, tau: np.ndarray, f: np.ndarray, f_d: np.ndarray,
        x_ee: np.ndarray,
    ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:  # fmt: skip
        """The flows of the last :meth:`torques` / :meth:`compute` at given actual-side inputs:
        (p_B (n,) [W], p_T7 [W], qdd (n,) of the true chain [rad/s^2], its cut wrenches F
        (n, 6), world about the origin). ``f`` is the wrench the HULE exerts at the tip; the
        same kernel as :meth:`write_channels` (a test and diagnostic entry point)."""
        t, n = self._tel, self.n
        out = np.zeros(2 * n + 2)
        zero = np.zeros(6)
        kin = t.kin.copy()
        kin[:, K_QD], kin[:, K_QDR], kin[:, K_TAU] = qd, qd_r, tau
        ws = np.zeros_like(t.ws)
        _kernels_vpf.vdc_channels(
            kin, t.body, -np.asarray(f, dtype=float), zero, np.asarray(f_d, dtype=float),
            np.asarray(x_ee, dtype=float), self.rb.phi, self.B_d, zero, zero, False, out, ws,
        )  # fmt: skip
        qdd, F = (v.copy() for v in _kernels_vpf.workspace_views(ws, n))
        return out[:n].copy(), float(out[n]), qdd, F

    def telemetry(self) -> dict[str, Any]:
        return {
            "p_T7": self.p_T7,
            "nu": self.accompanying_function(),
            "bregman": bregman_logdet_batch(self._L_true, self.rb.L),
            "mass_hat": self.rb.phi[:, 0].copy(),
            "mass_true": self.phi_true[:, 0].copy(),
            "I_m_hat": actuator_inertia(self.act.phi),
            "min_eig_L": self.rb.min_eigenvalue(),
            "X_r_dot": self.X_r_dot.copy(),
        }


def make_vdc(robot: RobotModel, cfg: SessionConfig) -> VdcController:
    """Factory used by :func:`hule_viz.control.make_controller`."""
    return VdcController(robot, cfg, **cfg.controller_params)
