"""MuJoCo (true plant) and Pinocchio views of the models agree: kinematics, Jacobian, inertia."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from hule_viz.model import (
    HUMAN_SEGMENTS,
    MODEL_NAMES,
    RobotModel,
    ee_jacobian,
    ee_placement,
    load_model,
    mj_site_jacobian,
    model_file_hash,
)

TOL = 1e-8
N_SAMPLES = 20


@pytest.fixture(scope="module")
def hule() -> RobotModel:
    return load_model("hule7")


@pytest.fixture(scope="module")
def paddle() -> RobotModel:
    return load_model("paddle")


def _configs(rm: RobotModel, n: int = N_SAMPLES, seed: int = 7) -> np.ndarray:
    """(n, rm.n) joint configurations drawn uniformly inside the joint ranges."""
    rng = np.random.default_rng(seed)
    return rng.uniform(rm.q_min, rm.q_max, size=(n, rm.n))


def _mj_state(rm: RobotModel, q: np.ndarray, hand: np.ndarray | None = None) -> mujoco.MjData:
    d = mujoco.MjData(rm.mj_model)
    d.qpos[:] = rm.qpos_start()
    d.qpos[rm.qpos_adr] = q
    if hand is not None:
        d.qpos[rm.hand_qpos_adr] += hand
    d.qvel[:] = 0.0
    mujoco.mj_forward(rm.mj_model, d)
    return d


def _full_M(rm: RobotModel, d: mujoco.MjData) -> np.ndarray:
    M = np.zeros((rm.mj_model.nv, rm.mj_model.nv))
    mujoco.mj_fullM(rm.mj_model, d, M)
    return M


def _sym(M: np.ndarray) -> np.ndarray:
    """Pinocchio fills the upper triangle of crba's result only."""
    return np.triu(M) + np.triu(M, 1).T


def test_names_and_cache() -> None:
    assert load_model() is load_model("hule7")
    assert set(MODEL_NAMES) == {"hule7", "paddle"}
    with pytest.raises(ValueError, match="hule7, paddle"):
        load_model("hule9")


def test_file_hash_is_of_the_model_not_of_its_comments(
    hule: RobotModel, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    text = hule.xml_path.read_bytes()
    assert b"<!--" in text
    stripped = re.sub(rb"<!--.*?-->", b"", text, flags=re.DOTALL)
    assert model_file_hash("hule7") == hashlib.sha256(stripped).hexdigest()
    # the same model with a comment reworded hashes the same; a changed number does not
    import hule_viz.model as model_mod

    edited = tmp_path / "hule7.xml"
    monkeypatch.setattr(model_mod, "_xml_path", lambda name: edited)
    edited.write_bytes(text.replace(b"<!--", b"<!-- reworded", 1))
    assert model_file_hash("hule7") == hashlib.sha256(stripped).hexdigest()
    edited.write_bytes(text.replace(b'timestep="0.0001"', b'timestep="0.0002"', 1))
    assert model_file_hash("hule7") != hashlib.sha256(stripped).hexdigest()


def test_joint_axes_and_order(hule: RobotModel) -> None:
    z, x, y = [0, 0, 1], [1, 0, 0], [0, 1, 0]
    np.testing.assert_array_equal(hule.joint_axes, [z, z, z, z, x, z, y])
    for pm in (hule.pin_model, hule.pin_nominal):
        assert [pm.names[i] for i in range(1, pm.njoints)] == [f"j{i}" for i in range(1, 8)]
        kinds = [pm.joints[i].shortname() for i in range(1, pm.njoints)]
        assert kinds == ["JointModelR" + a for a in "ZZZZXZY"]
        assert pm.nq == pm.nv == 7
    np.testing.assert_array_equal(hule.qpos_adr, np.arange(7))
    np.testing.assert_array_equal(hule.dof_adr, np.arange(7))


def test_joint_parameters_match(hule: RobotModel) -> None:
    m = hule.mj_model
    for pm in (hule.pin_model, hule.pin_nominal):
        np.testing.assert_array_equal(pm.armature, hule.armature)
        np.testing.assert_array_equal(pm.damping, hule.damping)
        np.testing.assert_allclose(pm.lowerPositionLimit, hule.q_min, atol=1e-12)
        np.testing.assert_allclose(pm.upperPositionLimit, hule.q_max, atol=1e-12)
        np.testing.assert_array_equal(pm.effortLimit, hule.tau_max)
        np.testing.assert_array_equal(pm.gravity.linear, m.opt.gravity)
    np.testing.assert_array_equal(hule.armature, m.dof_armature[:7])
    assert (hule.armature > 0).all() and (hule.damping > 0).all()
    np.testing.assert_array_equal(hule.tau_max, [60, 60, 40, 30, 10, 10, 10])
    np.testing.assert_array_equal(m.actuator_gear[hule.actuator_ids, 0], np.ones(7))


def test_simulation_options(hule: RobotModel, paddle: RobotModel) -> None:
    for rm in (hule, paddle):
        m = rm.mj_model
        assert m.opt.timestep == pytest.approx(1e-4)
        assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
        assert (m.geom_contype == 0).all() and (m.geom_conaffinity == 0).all()
        assert m.geom_type[rm.wall_geom_id] == mujoco.mjtGeom.mjGEOM_PLANE
    np.testing.assert_array_equal(hule.mj_model.opt.gravity, [0, 0, -9.81])
    np.testing.assert_array_equal(paddle.mj_model.opt.gravity, [0, 0, 0])


def test_kinematics_jacobian_inertia_gravity_agree(hule: RobotModel) -> None:
    m = hule.mj_model
    rng = np.random.default_rng(11)
    robot = hule.dof_adr
    hand = hule.hand_dof_adr
    pm = hule.pin_model
    pd = pm.createData()
    pm0 = pin.Model(pm)
    pm0.armature[:] = 0.0
    pd0 = pm0.createData()
    worst = dict.fromkeys(("pos", "rot", "jac", "M", "g"), 0.0)
    for q in _configs(hule):
        d = _mj_state(hule, q, hand=rng.normal(scale=0.02, size=3))
        p, R = ee_placement(pm, pd, q)
        worst["pos"] = max(worst["pos"], np.abs(p - d.site_xpos[hule.ee_site_id]).max())
        R_mj = d.site_xmat[hule.ee_site_id].reshape(3, 3)
        worst["rot"] = max(worst["rot"], np.abs(R - R_mj).max())

        J_mj = mj_site_jacobian(m, d, hule.ee_site_id, robot)
        worst["jac"] = max(worst["jac"], np.abs(ee_jacobian(pm, pd, q) - J_mj).max())

        M = _full_M(hule, d)
        M_pin = _sym(pin.crba(pm0, pd0, q)) + np.diag(hule.armature)
        worst["M"] = max(worst["M"], np.abs(M[np.ix_(robot, robot)] - M_pin).max())
        # Pinocchio >= 3 adds model.armature inside crba: do not add it twice
        np.testing.assert_allclose(_sym(pin.crba(pm, pd, q)), M_pin, rtol=0, atol=1e-12)
        # the hand is a separate tree: no inertial coupling with the robot
        assert np.abs(M[np.ix_(robot, hand)]).max() == 0.0
        assert np.abs(M[np.ix_(hand, hand)] - 0.45 * np.eye(3)).max() < 1e-12

        g = pin.computeGeneralizedGravity(pm, pd, q)
        worst["g"] = max(worst["g"], np.abs(d.qfrc_bias[robot] - g).max())
    assert max(worst.values()) < TOL, worst


def test_nominal_lacks_exactly_the_human_segments(hule: RobotModel) -> None:
    m = hule.mj_model
    human = sum(float(m.body_mass[m.body(b).id]) for b in HUMAN_SEGMENTS)
    assert human == pytest.approx(2.03 + 1.22, abs=1e-12)
    m_true = pin.computeTotalMass(hule.pin_model)
    m_nom = pin.computeTotalMass(hule.pin_nominal)
    assert m_true - m_nom == pytest.approx(human, abs=1e-12)
    for b in HUMAN_SEGMENTS:
        assert hule.pin_model.existFrame(b) and not hule.pin_nominal.existFrame(b)
    # same kinematics, smaller inertia
    q = _configs(hule, n=1)[0]
    pt, Rt = ee_placement(hule.pin_model, hule.pin_model.createData(), q)
    pn, Rn = ee_placement(hule.pin_nominal, hule.pin_nominal.createData(), q)
    np.testing.assert_allclose(pn, pt, atol=1e-14)
    np.testing.assert_allclose(Rn, Rt, atol=1e-14)
    dM = _sym(pin.crba(hule.pin_model, hule.pin_model.createData(), q)) - _sym(
        pin.crba(hule.pin_nominal, hule.pin_nominal.createData(), q)
    )
    assert np.linalg.eigvalsh(dM).min() > -1e-12 and np.trace(dM) > 0.01


def test_start_pose(hule: RobotModel) -> None:
    m = hule.mj_model
    np.testing.assert_array_equal(hule.qpos_start(), m.qpos0)  # reset is safe
    d = _mj_state(hule, hule.q_start)
    p_ee = d.site_xpos[hule.ee_site_id]
    np.testing.assert_allclose(d.site_xpos[hule.hand_site_id], p_ee, atol=1e-12)
    np.testing.assert_allclose(d.site_xmat[hule.ee_site_id].reshape(3, 3), np.eye(3), atol=1e-12)
    assert 0.25 <= p_ee[0] <= 0.30 and abs(p_ee[1]) < 1e-12 and -0.32 < p_ee[2] < -0.27
    np.testing.assert_allclose(d.mocap_pos[hule.target_mocap_id], p_ee, atol=1e-12)
    z_e = m.geom_pos[hule.wall_geom_id, 2]
    assert 0.02 <= p_ee[2] - z_e <= 0.05
    J = ee_jacobian(hule.pin_model, hule.pin_model.createData(), hule.q_start)
    assert np.linalg.svd(J, compute_uv=False).min() > 0.15
    assert d.ten_length[hule.grip_tendon_id] == pytest.approx(0.0, abs=1e-12)


def test_hand_parameters(hule: RobotModel) -> None:
    m = hule.mj_model
    assert m.body_mass[m.body("human_hand").id] == pytest.approx(0.45)
    np.testing.assert_array_equal(m.dof_damping[hule.hand_dof_adr], [8.0, 8.0, 8.0])
    np.testing.assert_array_equal(m.jnt_stiffness[m.dof_jntid[hule.hand_dof_adr]], [0, 0, 0])
    np.testing.assert_array_equal(m.jnt_axis[m.dof_jntid[hule.hand_dof_adr]], np.eye(3))
    assert m.body_gravcomp[m.body("human_hand").id] == 1.0  # eq. 22: no gravity on the hand


def test_start_pose_is_held_by_gravity_compensation(hule: RobotModel) -> None:
    """0.1 s of simulation with the true gravity torques: the arm and the hand stay put."""
    m = hule.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = hule.qpos_start()
    pd = hule.pin_model.createData()
    for _ in range(1000):
        d.ctrl[:] = pin.computeGeneralizedGravity(hule.pin_model, pd, d.qpos[hule.qpos_adr])
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos, hule.qpos_start(), atol=1e-9)


def test_grip_tendon_is_zero_length_spring(hule: RobotModel) -> None:
    m = hule.mj_model
    t = hule.grip_tendon_id
    K_h = m.tendon_stiffness[t]
    assert K_h == 2000.0
    np.testing.assert_array_equal(m.tendon_lengthspring[t], [0.0, 0.0])
    assert m.tendon_damping[t] == 0.0
    rng = np.random.default_rng(3)
    for q in _configs(hule, n=5, seed=5):
        d = _mj_state(hule, q, hand=rng.normal(scale=0.03, size=3))
        delta = d.site_xpos[hule.hand_site_id] - d.site_xpos[hule.ee_site_id]
        f_ee = K_h * delta  # force on the handle [N], K_h (X_h - X)
        J = mj_site_jacobian(m, d, hule.ee_site_id, hule.dof_adr)[:3]
        np.testing.assert_allclose(d.qfrc_spring[hule.dof_adr], J.T @ f_ee, atol=1e-9)
        np.testing.assert_allclose(d.qfrc_spring[hule.hand_dof_adr], -f_ee, atol=1e-9)


def test_paddle_loads_in_both(paddle: RobotModel) -> None:
    m = paddle.mj_model
    assert paddle.n == 1 and m.nq == 1 and m.nu == 1
    assert paddle.hand_qpos_adr.size == 0 and paddle.hand_dof_adr.size == 0
    assert paddle.grip_tendon_id == -1 and paddle.hand_site_id == -1
    assert m.body_mass[m.body("paddle").id] == pytest.approx(0.2)
    assert paddle.damping[0] == 1.0 and paddle.armature[0] == 0.0
    np.testing.assert_array_equal(paddle.joint_axes, [[0, 0, 1]])
    for pm in (paddle.pin_model, paddle.pin_nominal):
        assert pm.nq == 1 and pm.names[1] == "x"
        assert pm.joints[1].shortname() == "JointModelPZ"
        assert np.abs(pm.gravity.linear).max() == 0.0
        pd = pm.createData()
        q = np.array([0.037])
        p, R = ee_placement(pm, pd, q)
        np.testing.assert_allclose(p, [0, 0, 0.037], atol=1e-15)
        np.testing.assert_allclose(R, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(ee_jacobian(pm, pd, q)[:, 0], [0, 0, 1, 0, 0, 0])
        assert pin.crba(pm, pd, q)[0, 0] == pytest.approx(0.2, abs=1e-12)
    d = _mj_state(paddle, np.array([0.037]))
    assert _full_M(paddle, d)[0, 0] == pytest.approx(0.2, abs=1e-12)
    assert d.site_xpos[paddle.ee_site_id][2] == pytest.approx(0.037)
    assert np.abs(d.qfrc_bias).max() == 0.0
