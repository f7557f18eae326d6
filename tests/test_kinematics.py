"""The end-effector kinematics every path calls, against Pinocchio (the reference).

The compiled chain kernel (:mod:`hule_viz.control._kernels_chain`) serves the serial session,
the VDC recursion and the lockstep batch; Pinocchio's ``computeJointJacobians`` /
``getFrameJacobian(LOCAL_WORLD_ALIGNED)`` is what it must reproduce, to rounding level, at
random configurations and at encoder readings. A model that is not a serial chain of revolute
joints (the paddle's prismatic joint) runs Pinocchio itself.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hule_viz.control import Kinematics
from hule_viz.control._kernels_chain import chain_kinematics
from hule_viz.control.kinematics import chain_of
from hule_viz.model import load_model


def _pinocchio(model: pin.Model, frame: str, q: np.ndarray):  # type: ignore[no-untyped-def]
    d = model.createData()
    fid = model.getFrameId(frame)
    pin.computeJointJacobians(model, d, q)
    pin.updateFramePlacement(model, d, fid)
    J = pin.getFrameJacobian(model, d, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)
    return d.oMf[fid].translation, d.oMf[fid].rotation, J, d


def test_the_frame_kinematics_is_pinocchios_to_rounding_level() -> None:
    robot = load_model("hule7")
    kin = Kinematics(robot.pin_nominal, robot.ee_frame)
    assert kin.chain is not None
    rng = np.random.default_rng(7)
    res = 2.0 * np.pi / 2**17
    worst = 0.0
    for k in range(500):
        q = rng.uniform(-np.pi, np.pi, robot.n)
        if k % 2:
            q = np.round(q / res) * res  # encoder readings
        x, R, J = kin.update(q)
        xp, Rp, Jp, _ = _pinocchio(robot.pin_nominal, robot.ee_frame, q)
        worst = max(worst, *(float(np.abs(a - b).max()) for a, b in ((x, xp), (R, Rp), (J, Jp))))
    assert worst < 1e-13, worst
    assert worst > 0.0  # a different summation order: not Pinocchio's rounding, by design


def test_the_joint_frames_and_the_jacobian_derivative_are_pinocchios() -> None:
    robot = load_model("hule7")
    m = robot.pin_nominal
    ch = chain_of(m, robot.ee_frame)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, qd = rng.uniform(-np.pi, np.pi, robot.n), rng.normal(0.0, 2.0, robot.n)
        R, p, Jw, dJw = chain_kinematics(q, qd, ch.place_R, ch.place_p, ch.axes)
        d = m.createData()
        pin.computeJointJacobiansTimeVariation(m, d, q, qd)
        pin.computeJointJacobians(m, d, q)
        for i in range(robot.n):
            assert np.allclose(R[i], d.oMi[i + 1].rotation, atol=1e-13)
            assert np.allclose(p[i], d.oMi[i + 1].translation, atol=1e-13)
        assert np.allclose(Jw, d.J, atol=1e-13)
        assert np.allclose(dJw, d.dJ, atol=1e-12)


def test_a_model_that_is_not_a_revolute_chain_runs_pinocchio() -> None:
    robot = load_model("paddle")
    kin = Kinematics(robot.pin_nominal, robot.ee_frame)
    assert kin.chain is None
    q = np.array([0.03])
    x, R, J = kin.update(q)
    xp, Rp, Jp, _ = _pinocchio(robot.pin_nominal, robot.ee_frame, q)
    assert np.array_equal(x, xp) and np.array_equal(R, Rp) and np.array_equal(J, Jp)


def test_chain_of_refuses_other_joints_and_a_missing_frame() -> None:
    m = pin.Model()
    m.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    m.addFrame(pin.Frame("ee", 1, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ValueError, match="revolute"):
        chain_of(m, "ee")
    with pytest.raises(ValueError, match="not in the Pinocchio model"):
        Kinematics(m, "nowhere")
