"""The VDC controller (eq. 6-18, 23-24) against independent dynamics, and the paper's identities.

What is checked here, and against what:

- exact parameters and zero errors: the joint torques of eq. 14 equal Pinocchio's inverse
  dynamics of the TRUE model (``rnea`` on ``robot.pin_model``, which already adds the motor
  armature I_m q_r'') plus J^T f_d for the tip wrench (docs/theory.md#rigid-body-subsystem),
  for the compiled kernels and for the numpy reference path;
- kernels == numpy path at general states (qd != qd_r, non-zero integrators, wrong estimates);
- eq. 23-24 and B.8: when the measured force satisfies the impedance model (eq. 20), the
  required task velocity equals the actual one and the tip VPF p_T7 vanishes;
- Appendix B at one instant, every quantity rebuilt from Pinocchio (kinematics, the TRUE
  dynamics under the controller's torques): the VPF identities B.5, B.6, their sum B.7, the
  error dynamics B.1-B.2, and the whole derivative of the accompanying function (eq. 25-26);
- the NAL keeps every estimate physically consistent in closed loop under large gamma changes;
- Theorem 2 in simulation: in steady contact the measured force obeys eq. 20;
- the defaults that run are the paper's (docs/theory.md#paper-protocol-and-defaults).

The regressor itself (W phi == Newton-Euler, C + C^T = 0) is tested in tests/test_regressor.py.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from hule_viz.cli import build_parser, session_config
from hule_viz.config import SessionConfig
from hule_viz.control import nal as nl
from hule_viz.control import regressor as rg
from hule_viz.control.base import Measurement
from hule_viz.control.kinematics import Kinematics
from hule_viz.control.vdc import VdcController, link_parameters
from hule_viz.model import RobotModel, ee_jacobian, ee_placement, load_model
from hule_viz.session import Session
from hule_viz.sim.trajectory import Reference

N_STATES = 12


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_model("hule7")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20230816)


def controller(robot: RobotModel, **kw: object) -> VdcController:
    return VdcController(robot, SessionConfig(), **kw)  # type: ignore[arg-type]


def random_q(rng: np.random.Generator, robot: RobotModel) -> np.ndarray:
    """Joint angles inside 80 % of the joint ranges [rad]."""
    return rng.uniform(0.8 * robot.q_min, 0.8 * robot.q_max)


def perturbed_phi(rng: np.random.Generator, phi: np.ndarray) -> np.ndarray:
    """Physically consistent but wrong estimates: each link's mass distribution scaled and
    shifted (a random rigid transformation of a scaled body keeps L positive definite)."""
    out = []
    for p in phi:
        m, c, I_c = rg.inertia_from_phi(p)
        k = rng.uniform(0.5, 2.0)
        Q = Rotation.random(random_state=rng).as_matrix()
        out.append(
            rg.phi_from_inertia(k * m, c + rng.normal(scale=0.03, size=3), k * Q @ I_c @ Q.T)
        )
    phi_hat = np.array(out)
    assert np.all(nl.is_physically_consistent_batch(phi_hat))
    return phi_hat


def general_state(rng: np.random.Generator, robot: RobotModel) -> dict[str, np.ndarray]:
    n = robot.n
    return {
        "q": random_q(rng, robot),
        "qd": rng.normal(scale=1.0, size=n),
        "qd_r": rng.normal(scale=1.0, size=n),
        "qdd_r": rng.normal(scale=5.0, size=n),
        "f_d": rng.normal(scale=3.0, size=6),
        "int_eV": rng.normal(scale=0.05, size=(n, 6)),
        "int_ea": rng.normal(scale=0.05, size=n),
    }


def set_general(ctrl: VdcController, rng: np.random.Generator, st: dict[str, np.ndarray]) -> None:
    ctrl.rb.reset(perturbed_phi(rng, ctrl.phi_nominal))
    ctrl.act.reset(
        np.stack([rg.actuator_phi(v) for v in ctrl.I_m_true * rng.uniform(0.5, 2.0, ctrl.n)])
    )
    ctrl.int_eV = st["int_eV"].copy()
    ctrl.int_ea = st["int_ea"].copy()


def tip(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x_ee, R_ee, J_ee LOCAL_WORLD_ALIGNED) on the true model (same geometry as the nominal)."""
    data = robot.pin_model.createData()
    x, R = ee_placement(robot.pin_model, data, q, robot.ee_frame)
    return x, R, ee_jacobian(robot.pin_model, data, q, robot.ee_frame)


# ---------------------------------------------------------------------------------------------
# eq. 14 with exact parameters == inverse dynamics
# ---------------------------------------------------------------------------------------------
def test_true_model_includes_armature_and_same_geometry(robot: RobotModel) -> None:
    np.testing.assert_array_equal(robot.pin_model.armature, robot.armature)
    pm, nm = robot.pin_model, robot.pin_nominal
    for j in range(1, pm.njoints):
        assert pm.jointPlacements[j].isApprox(nm.jointPlacements[j], 1e-15)


@pytest.mark.parametrize("use_kernels", [True, False], ids=["kernels", "numpy"])
def test_exact_parameters_zero_errors_equal_inverse_dynamics(
    robot: RobotModel, rng: np.random.Generator, use_kernels: bool
) -> None:
    ctrl = controller(robot, use_kernels=use_kernels)
    assert ctrl.use_kernels is use_kernels
    ctrl.rb.reset(ctrl.phi_true)
    # actuators start at the data-sheet inertia, which is the true armature
    np.testing.assert_allclose(rg.actuator_inertia(ctrl.act.phi), robot.armature, rtol=1e-14)
    pm = robot.pin_model
    pd = pm.createData()
    worst = 0.0
    for _ in range(N_STATES):
        st = general_state(rng, robot)
        q, qd, qdd = st["q"], st["qd"], st["qdd_r"]
        x_ee, _, J = tip(robot, q)
        tau, s_B, s_a = ctrl.torques(q, qd, qd, qdd, st["f_d"], x_ee)
        ref = pin.rnea(pm, pd, q, qd, qdd) + J.T @ st["f_d"]
        worst = max(worst, float(np.max(np.abs(tau - ref))))
        # zero errors: nothing to adapt
        np.testing.assert_allclose(s_B, 0.0, atol=1e-12)
        np.testing.assert_allclose(s_a, 0.0, atol=1e-12)
    assert worst < 1e-9, worst


def test_kernels_equal_numpy_path_in_general_states(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    ctrl = controller(robot)
    for _ in range(N_STATES):
        st = general_state(rng, robot)
        set_general(ctrl, rng, st)
        x_ee = tip(robot, st["q"])[0]
        args = (st["q"], st["qd"], st["qd_r"], st["qdd_r"], st["f_d"], x_ee)
        ctrl.use_kernels = True
        tau_k, sB_k, sa_k = ctrl.torques(*args)
        eV_k = ctrl.e_V.copy()
        ctrl.use_kernels = False
        tau_n, sB_n, sa_n = ctrl.torques(*args)
        eV_n = ctrl.e_V.copy()
        for a, b in ((tau_k, tau_n), (sB_k, sB_n), (sa_k, sa_n), (eV_k, eV_n)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
        assert np.abs(tau_n).max() > 1.0  # a non-trivial state


# ---------------------------------------------------------------------------------------------
# eq. 23-24 and B.8: p_T7 = 0 when f obeys the impedance model
# ---------------------------------------------------------------------------------------------
def test_p_T7_vanishes_when_force_obeys_impedance_model(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    ctrl = controller(robot)
    kin = Kinematics(robot.pin_nominal, robot.ee_frame)
    K_d, B_d = ctrl.K_d, ctrl.B_d
    for _ in range(N_STATES):
        q, qd = random_q(rng, robot), rng.normal(size=robot.n)
        x, R, J = kin.update(q)
        xd = J @ qd
        x_d = x + rng.normal(scale=0.03, size=3)
        R_d = Rotation.from_rotvec(rng.normal(scale=0.2, size=3)).as_matrix() @ R
        xd_d, f_d = rng.normal(scale=0.2, size=6), rng.normal(scale=3.0, size=6)
        e = np.concatenate([x_d - x, Rotation.from_matrix(R_d @ R.T).as_rotvec()])
        f = f_d + B_d * (xd_d - xd) + K_d * e  # eq. 20 solved for f
        f_h = rng.normal(scale=5.0, size=6)
        f_c = -f - f_h  # f = -(f_h + f_c), control/base.py
        meas = Measurement(0.0, q, qd, x, R, J, xd, f_h, f_c)
        ref = Reference(0.0, "task", q, 0 * q, 0 * q, x=x_d, R=R_d, xd=xd_d, f_d=f_d)
        X_r_dot = ctrl.required_task_velocity(meas, ref)
        np.testing.assert_allclose(X_r_dot, xd, atol=1e-9)  # eq. A.1
        ctrl.reset(meas)
        ctrl.compute(meas, ref)
        tel = ctrl.telemetry()
        assert abs(tel["p_T7"]) < 1e-9
        np.testing.assert_allclose(tel["X_r_dot"], X_r_dot, atol=0)
        # and p_T7 is not trivially zero: a force off the model, f -> f + df, leaves
        # X_r' - X' = -B_d^-1 df, so p_T7 = -(B_d^-1 df)^T (f_d - f - df)
        df = rng.normal(size=6)
        meas.f_c = f_c - df  # f -> f + df
        ctrl.reset(meas)
        ctrl.compute(meas, ref)
        expected = float(-(df / B_d) @ (f_d - f - df))
        assert ctrl.telemetry()["p_T7"] == pytest.approx(expected, rel=1e-9, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# Appendix B at one instant, from the TRUE dynamics
# ---------------------------------------------------------------------------------------------
def _force(M: pin.SE3, F: np.ndarray) -> np.ndarray:
    """Coordinates of wrench F (given in frame b) in frame a, M = aMb."""
    return M.act(pin.Force(F)).vector


def _motion(M: pin.SE3, V: np.ndarray) -> np.ndarray:
    return M.act(pin.Motion(V)).vector


def required_acceleration(
    model: pin.Model, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list[pin.SE3]]:
    """Body twists V_i (actual), V_r,i (eq. 17) and d/dt V_r,i along the ACTUAL motion.

    Recursion (VDC, eq. 17 differentiated in the moving body frames):
    A_i = ^iX_{i-1} A_{i-1} + S_i qdd_r,i + V_i x S_i qd_r,i and dV_r,i = A_i - V_i x V_r,i,
    written with Pinocchio's SE3/Motion algebra only; the local frames are the joint frames.
    """
    d = model.createData()
    pin.forwardKinematics(model, d, q, qd)
    oMi = [d.oMi[j].copy() for j in range(model.njoints)]
    V = [d.v[j].vector.copy() for j in range(model.njoints)]
    pin.forwardKinematics(model, d, q, qd_r)
    V_r = [d.v[j].vector.copy() for j in range(model.njoints)]
    A = [np.zeros(6)]
    dV_r = [np.zeros(6)]
    for j in range(1, model.njoints):
        axis = np.zeros(6)
        axis[3:] = _joint_axis(model, j)  # kappa_j (eq. 7)
        iMp = oMi[j].inverse() * oMi[model.parents[j]]
        Aj = _motion(iMp, A[model.parents[j]]) + axis * qdd_r[j - 1]
        Aj += pin.Motion(V[j]).cross(pin.Motion(axis * qd_r[j - 1])).vector
        A.append(Aj)
        dV_r.append(Aj - pin.Motion(V[j]).cross(pin.Motion(V_r[j])).vector)
    return V, V_r, dV_r, oMi


def _joint_axis(model: pin.Model, j: int) -> np.ndarray:
    name = model.joints[j].shortname()
    return {"JointModelRX": np.eye(3)[0], "JointModelRY": np.eye(3)[1],
            "JointModelRZ": np.eye(3)[2]}[name]  # fmt: skip


def test_required_acceleration_is_the_time_derivative(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    """The recursion above against central differences along q + qd t, qd_r + qdd_r t."""
    model = robot.pin_model
    st = general_state(rng, robot)
    q, qd, qd_r, qdd_r = st["q"], st["qd"], st["qd_r"], st["qdd_r"]
    _, _, dV_r, _ = required_acceleration(model, q, qd, qd_r, qdd_r)
    h = 1e-6
    Vp = required_acceleration(model, q + h * qd, qd, qd_r + h * qdd_r, qdd_r)[1]
    Vm = required_acceleration(model, q - h * qd, qd, qd_r - h * qdd_r, qdd_r)[1]
    for j in range(1, model.njoints):
        np.testing.assert_allclose(dV_r[j], (Vp[j] - Vm[j]) / (2 * h), atol=2e-7)
    # and with qd_r = qd it is Pinocchio's body acceleration
    d = model.createData()
    pin.forwardKinematics(model, d, q, qd, qdd_r)
    _, _, dV, _ = required_acceleration(model, q, qd, qd, qdd_r)
    for j in range(1, model.njoints):
        np.testing.assert_allclose(dV[j], d.a[j].vector, atol=1e-11)


@pytest.mark.parametrize("use_kernels", [True, False], ids=["kernels", "numpy"])
def test_virtual_power_flows_cancel_appendix_B(
    robot: RobotModel, rng: np.random.Generator, use_kernels: bool
) -> None:
    """B.5, B.6, B.7 (and B.1, B.2, eq. 26) at random states with wrong estimates.

    The controller's torque is applied to the TRUE chain (Pinocchio aba on pin_model with the
    tip reaction -f); rnea at the resulting accelerations gives the actual cut wrenches
    ^{B_i}F (data.f, local joint frames) and hence the actual net forces ^{B_i}F*.
    """
    model = robot.pin_model
    n = robot.n
    ctrl = controller(robot, use_kernels=use_kernels)
    K_D, K_I, k_d, k_I = ctrl.K_D, ctrl.K_I, ctrl.k_d, ctrl.k_I
    phi_true = link_parameters(model)
    I_m = robot.armature
    gamma = float(ctrl.rb.gamma[0])
    for _ in range(6):
        st = general_state(rng, robot)
        set_general(ctrl, rng, st)
        q, qd, qd_r, qdd_r, f_d = st["q"], st["qd"], st["qd_r"], st["qdd_r"], st["f_d"]
        f = rng.normal(scale=5.0, size=6)  # ^{T7}F: the wrench the HULE exerts at the tip
        x_ee, _, J = tip(robot, q)
        tau, s_B, s_a = ctrl.torques(q, qd, qd_r, qdd_r, f_d, x_ee)
        phi_hat = ctrl.rb.phi.copy()
        I_m_hat = rg.actuator_inertia(ctrl.act.phi)

        V, V_r, dV_r, oMi = required_acceleration(model, q, qd, qd_r, qdd_r)
        oMee = pin.SE3(np.eye(3), x_ee)  # tip frame T_7: at the handle, world-aligned
        e_V = np.array([V_r[j] - V[j] for j in range(1, n + 1)])
        e_a = qd_r - qd
        np.testing.assert_allclose(ctrl.e_V, e_V, atol=1e-12)  # eq. 7, 17
        # ---- required side (eq. 10-11, 14-15), rebuilt from the public pieces
        R = np.array([oMi[j].rotation for j in range(1, n + 1)])
        W = rg.regressor_batch(np.array(dV_r[1:]), np.array(V_r[1:]), np.array(V[1:])[:, 3:], R)
        np.testing.assert_allclose(s_B, np.einsum("nij,ni->nj", W, e_V), atol=1e-10)
        F_star_r = rg.regressor_times_phi_batch(W, phi_hat) + K_D * e_V + K_I * ctrl.int_eV
        tau_star_r = I_m_hat * qdd_r + k_d * e_a + k_I * ctrl.int_ea
        F_r = [np.zeros(6)] * (n + 2)  # F_r[j] = ^{B_j}F_r, F_r[n + 1] := ^{T_7}F_r = f_d
        F_r[n + 1] = f_d
        for j in range(n, 0, -1):
            child = oMi[j].inverse() * (oMee if j == n else oMi[j + 1])
            F_r[j] = F_star_r[j - 1] + _force(child, F_r[j + 1])
        axes = np.array([_joint_axis(model, j) for j in range(1, n + 1)])
        kappa_F_r = np.array([axes[j - 1] @ F_r[j][3:] for j in range(1, n + 1)])
        np.testing.assert_allclose(tau, tau_star_r + kappa_F_r, atol=1e-10)  # eq. 14
        # ---- actual side: the true chain under tau, reaction -f at the tip
        fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            fext.append(pin.Force.Zero())
        fext[n] = pin.Force(_force(oMi[n].inverse() * oMee, -f))
        d = model.createData()
        qdd = pin.aba(model, d, q, qd, tau, fext)
        np.testing.assert_allclose(pin.rnea(model, d, q, qd, qdd, fext), tau, atol=1e-9)
        F = [np.zeros(6)] + [d.f[j].vector.copy() for j in range(1, n + 1)] + [f]
        F_star = np.array(
            [
                F[j] - _force(oMi[j].inverse() * (oMee if j == n else oMi[j + 1]), F[j + 1])
                for j in range(1, n + 1)
            ]
        )
        tau_star = I_m * qdd  # eq. 13
        np.testing.assert_allclose(
            tau_star, tau - np.array([axes[j - 1] @ F[j][3:] for j in range(1, n + 1)]), atol=1e-9
        )
        # the actual net forces ARE the Newton-Euler wrenches of the true links (eq. 9)
        dV = required_acceleration(model, q, qd, qd, qdd)[2]
        W_act = rg.regressor_batch(np.array(dV[1:]), np.array(V[1:]), np.array(V[1:])[:, 3:], R)
        np.testing.assert_allclose(F_star, rg.regressor_times_phi_batch(W_act, phi_true),
                                   atol=1e-9)  # fmt: skip
        # ---- VPFs (Definition 1), each in the frame where both factors are known
        p_B = np.array([e_V[j - 1] @ (F_r[j] - F[j]) for j in range(1, n + 1)])
        p_T = np.zeros(n + 1)  # p_T[0] = 0: the ground does not move
        for j in range(1, n + 1):
            child = (oMee if j == n else oMi[j + 1]).inverse() * oMi[j]
            p_T[j] = _motion(child, e_V[j - 1]) @ (F_r[j + 1] - F[j + 1])
        p_T7 = float((J @ e_a) @ (f_d - f))  # (X_r' - X')^T (f_d - f), world-aligned tip
        assert p_T[n] == pytest.approx(p_T7, rel=1e-10, abs=1e-10)
        scale = max(1.0, float(np.abs(p_B).max()))
        rb = np.einsum("ni,ni->n", e_V, F_star_r - F_star)
        act = e_a * (tau_star_r - tau_star)
        np.testing.assert_allclose(rb, p_B - p_T[1:], atol=1e-9 * scale)  # B.5
        np.testing.assert_allclose(act, -p_B + p_T[:-1], atol=1e-9 * scale)  # B.6
        assert float(np.sum(rb + act)) == pytest.approx(-p_T7, abs=1e-9 * scale)  # B.7
        assert abs(p_T7) > 1e-3  # the identity is not 0 = 0
        # ---- the recorded channels (vpf_i = p_B_i, vpf_tip = p_T7) are these numbers: the
        # controller's own required side, its kernel's true-chain forward dynamics
        vpf, vpf_tip, qdd_k, _ = ctrl.power_flows(qd, qd_r, tau, f, f_d, x_ee)
        np.testing.assert_allclose(qdd_k, qdd, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(vpf, p_B, rtol=0, atol=1e-9 * scale)
        assert vpf_tip == pytest.approx(p_T7, rel=1e-9, abs=1e-9 * scale)
        p_T_ch = vpf - rb  # B.5 solved for p_T_i, from the channels
        np.testing.assert_allclose(act, -vpf + np.concatenate([[0.0], p_T_ch[:-1]]),
                                   atol=1e-9 * scale)  # B.6 # fmt: skip
        assert p_T_ch[-1] == pytest.approx(vpf_tip, abs=1e-9 * scale)  # telescoped to the tip
        # ---- B.1, B.2: the error dynamics, with C_Bi(w) skew-symmetric
        phi_tilde = phi_hat - phi_true
        for i in range(n):
            M = rg.mass_matrix(phi_true[i])
            C = rg.coriolis_matrix(phi_true[i], V[i + 1][3:])
            lhs = M @ (dV_r[i + 1] - dV[i + 1])
            rhs = (F_star_r[i] - F_star[i]) - W[i] @ phi_tilde[i] - C @ e_V[i]
            rhs -= K_D * e_V[i] + K_I * ctrl.int_eV[i]
            np.testing.assert_allclose(lhs, rhs, atol=1e-9 * max(1.0, np.abs(lhs).max()))
        lhs_a = I_m * (qdd_r - qdd)
        rhs_a = (tau_star_r - tau_star) - (I_m_hat - I_m) * qdd_r - k_d * e_a - k_I * ctrl.int_ea
        np.testing.assert_allclose(lhs_a, rhs_a, atol=1e-9)
        # ---- eq. 25-26: d/dt nu, the continuous-time NAL (Lemma 1-2) included
        L_hat, L_true = ctrl.rb.L, nl.phi_to_L_batch(phi_true)
        La_hat = ctrl.act.L
        La_true = nl.phi_to_L_batch(np.stack([rg.actuator_phi(v) for v in I_m]))

        def d_bregman(Lh: np.ndarray, Lt: np.ndarray, s: np.ndarray) -> float:
            """gamma dD_F/dt = gamma tr(Lh^-1 Lh' Lh^-1 (Lh - Lt)), Lh' = Lh S Lh / gamma."""
            Lh_dot = nl.nal_rate(Lh, nl.S_from_s(s), gamma)
            Li = np.linalg.inv(Lh)
            return gamma * float(np.trace(Li @ Lh_dot @ Li @ (Lh - Lt)))

        nu_dot = 0.0
        for i in range(n):
            M = rg.mass_matrix(phi_true[i])
            nu_dot += K_I * ctrl.int_eV[i] @ e_V[i] + e_V[i] @ M @ (dV_r[i + 1] - dV[i + 1])
            nu_dot += k_I * ctrl.int_ea[i] * e_a[i] + I_m[i] * e_a[i] * (qdd_r[i] - qdd[i])
            nu_dot += d_bregman(L_hat[i], L_true[i], s_B[i])
            nu_dot += d_bregman(La_hat[i], La_true[i], s_a[i])
        expected = -K_D * float(np.sum(e_V**2)) - k_d * float(np.sum(e_a**2)) - p_T7
        assert nu_dot == pytest.approx(expected, rel=1e-8, abs=1e-8)


# ---------------------------------------------------------------------------------------------
# closed loop
# ---------------------------------------------------------------------------------------------
def test_estimates_stay_physically_consistent_in_closed_loop_with_gamma_changes() -> None:
    """3 s of the square path (regulation from a random offset, the descent into the wall),
    gamma switched live between 10, 0.05 (200x faster), inf and 1 every 0.5 s."""
    cfg = SessionConfig(scenario="square", t_f=1.0, t_reg=0.5, q_offset=0.2, seed=3)
    s = Session(cfg)
    ctrl = s.controller
    assert isinstance(ctrl, VdcController)
    schedule = [10.0, 0.05, math.inf, 1.0, 0.05, 10.0]
    phi0 = ctrl.rb.phi.copy()
    frozen = phi0
    for k in range(3000):
        gamma = schedule[k // 500]
        if k % 500 == 0:
            s.set_params(gamma=gamma)
            frozen = ctrl.rb.phi.copy()
        assert s.step(), s.reason
        if k % 10 == 0:
            assert ctrl.rb.min_eigenvalue().min() > 0.0
            assert ctrl.act.min_eigenvalue().min() > 0.0
            assert np.all(nl.is_physically_consistent_batch(ctrl.rb.phi))
            assert np.all(nl.is_physically_consistent_batch(ctrl.act.phi))
        if math.isinf(gamma):
            np.testing.assert_array_equal(ctrl.rb.phi, frozen)
    moved = np.abs(ctrl.rb.phi[:, 0] - phi0[:, 0])
    assert moved.max() > 1e-2, "the excitation should move some mass estimate"


def test_theorem_2_impedance_in_steady_contact() -> None:
    """Wall scenario: after settling, f = -(f_h + f_c) equals eq. 20's
    f_d + B_d (X_d' - X') + K_d (X_d - X) (docs/theory.md#impedance-law, Appendix A).

    The residual of eq. 20 is B_d (X_r' - X'): it vanishes when the arm tracks the required
    velocity, which in steady state the integrators (K_I, k_I) enforce.
    """
    cfg = SessionConfig(scenario="wall", t_f=1.0, t_reg=0.3)
    s = Session(cfg)
    result = s.run()
    assert result["stable"] and not result["diverged"], result["stability"]
    tr = s.trace
    t, x, x_d = tr["t"], tr["x"], tr["x_d"]
    f = -(tr["f_h"] + tr["f_c"][:, None] * s.wall.n)  # linear part, world frame
    v, v_d = np.gradient(x, t, axis=0), np.gradient(x_d, t, axis=0)
    K, B = cfg.impedance.K_d[:3], cfg.impedance.B_d[:3]
    model = s._f_d[:3] + B * (v_d - v) + K * (x_d - x)
    last = t >= t[-1] - 0.5
    assert np.all(tr["f_c"][last] > 1.0)  # in contact, pressing ~4.5 N
    res = f[last] - model[last]
    f_mean = float(np.abs(f[last, 2].mean()))
    # the mean residual: below 1 % of the contact force; the instantaneous one carries the
    # varying virtual mass's m_d a on quantized-encoder accelerations (noise, zero mean)
    assert np.all(np.abs(res.mean(axis=0)) < 0.01 * f_mean), res.mean(axis=0)
    assert float(np.sqrt(np.mean(res**2))) < 0.1 * f_mean
    # the orientation part of eq. 20: no moment applied, so e_o -> 0
    assert np.degrees(np.abs(tr["e_o"][last]).max()) < 0.05


def test_adaptation_blow_up_stays_bounded_and_the_device_cuts() -> None:
    """gamma = 1e-3 is inside the accepted range [1e-3, 1e9] but far too fast for the 1 kHz
    discrete law: its steps would overflow within ~50 ms. They are skipped (the estimate stays
    bounded, counted in ``clipped``), the run goes on, and the loop it destabilises ends in
    the device's safety cut, not in a divergence."""
    cfg = SessionConfig(scenario="square", t_f=1.0, t_reg=0.3)
    cfg.vdc.gamma = 1e-3
    s = Session(cfg)
    result = s.run(0.2)
    assert not result["diverged"]
    assert s.controller.rb.clipped > 0
    assert np.all(np.isfinite(s.controller.rb.phi))
    assert result["sim_time_s"] >= 0.2 - 1e-9  # ran to the end
    assert result["safety_cut"] is not None and result["safety_cut"]["t"] < 0.2
    assert not result["stable"]


# ---------------------------------------------------------------------------------------------
# the defaults that run are the paper's
# ---------------------------------------------------------------------------------------------
def test_paper_defaults_are_what_runs(robot: RobotModel) -> None:
    args = build_parser().parse_args(["run", "--scenario", "square"])
    cfg = session_config(args)
    ctrl = VdcController(robot, cfg)
    np.testing.assert_array_equal(ctrl.rb.gamma, 10.0)
    np.testing.assert_array_equal(ctrl.act.gamma, 10.0)
    assert (ctrl.K_D, ctrl.K_I, ctrl.k_d, ctrl.k_I) == (0.5, 7.0, 0.05, 7.0)
    np.testing.assert_array_equal(ctrl.K_d, 100.0 * np.array([2, 2, 1, 1, 1, 1]))
    np.testing.assert_array_equal(ctrl.B_d, 40.0 * np.ones(6))
    assert cfg.plant.T == 1e-3
    assert (cfg.env.k_e, cfg.env.element, cfg.env.m_d, cfg.t_f) == (1000.0, "mass", 0.14, 5.0)
    assert cfg.controller == "vdc" and ctrl.k_null == 0.0  # eq. 18 as written
    # the estimates start at the nominal model, WITHOUT the person's arm
    np.testing.assert_allclose(ctrl.rb.phi, link_parameters(robot.pin_nominal), atol=1e-15)
    assert ctrl.phi_true[2, 0] > ctrl.phi_nominal[2, 0] + 1.0  # upper arm on link 3


# ---------------------------------------------------------------------------------------------
# the compiled law of one period (the serial controller's and the batch's) == the numpy path
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["joint", "task"])
@pytest.mark.parametrize("gamma", [10.0, 1e-4], ids=["taylor", "exact"])
def test_the_compiled_law_equals_the_numpy_path_over_periods(
    robot: RobotModel, rng: np.random.Generator, mode: str, gamma: float
) -> None:
    """Whole periods of ``compute``: the torques, the integrators, the filtered qdd_r, the
    telemetry and both adaptations; gamma 1e-4 takes the links' NAL step out of the Taylor
    range (the kernel reports it, Python takes the exact step)."""
    kern, ref_path = (controller(robot, use_kernels=k) for k in (True, False))
    n = robot.n
    for c in (kern, ref_path):
        c.set_params(gamma=gamma)
    q0 = random_q(rng, robot)
    for k in range(4):
        q = q0 + 0.01 * k
        qd = rng.normal(scale=0.5, size=n)
        x, R, J = tip(robot, q)
        f_h = np.concatenate([rng.normal(scale=5.0, size=3), np.zeros(3)])
        f_c = np.concatenate([rng.normal(scale=5.0, size=3), np.zeros(3)])
        meas = Measurement(1e-3 * k, q, qd, x, R, J, J @ qd, f_h, f_c)
        if mode == "joint":
            ref = Reference(1e-3 * k, "joint", q0, 0.1 * qd, np.zeros(n), x=x, R=R)
        else:
            xd = rng.normal(scale=0.05, size=6)
            f_d = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])
            ref = Reference(1e-3 * k, "task", q0, qd * 0, qd * 0, x=x + 0.01, R=R, xd=xd,
                            f_d=f_d)  # fmt: skip
        tau_k, tau_n = kern.compute(meas, ref), ref_path.compute(meas, ref)
        scale = max(1.0, float(np.abs(tau_n).max()))
        np.testing.assert_allclose(tau_k, tau_n, rtol=0, atol=1e-9 * scale)
        for name in ("int_eV", "int_ea", "qdd_r", "qd_r_prev", "e_V", "e_a", "X_r_dot"):
            a, b = getattr(kern, name), getattr(ref_path, name)
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12, err_msg=name)
        assert kern.p_T7 == pytest.approx(ref_path.p_T7, rel=1e-9, abs=1e-12)
        for est in ("rb", "act"):
            a, b = getattr(kern, est).phi, getattr(ref_path, est).phi
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12, err_msg=est)
    moved = np.abs(kern.rb.phi - kern.phi_nominal).max()
    assert moved > (1e-3 if gamma < 1 else 1e-12)  # the estimates did adapt


def test_the_compiled_law_reports_a_kinematic_singularity(robot: RobotModel) -> None:
    ctrl = controller(robot)
    n = robot.n
    q = robot.q_start.copy()
    x, R, _ = tip(robot, q)
    J = np.zeros((6, n))  # J J^T singular
    z6 = np.zeros(6)
    meas = Measurement(0.0, q, np.zeros(n), x, R, J, z6, z6, z6)
    ref = Reference(0.0, "task", q, np.zeros(n), np.zeros(n), x=x, R=R)
    with pytest.raises(np.linalg.LinAlgError, match="kinematic singularity"):
        ctrl.compute(meas, ref)
