"""The device non-idealities of the plant against closed forms (docs/device.md)."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

from hule_viz.config import EnvConfig, SessionConfig
from hule_viz.model import load_model
from hule_viz.plant_config import PlantConfig, make_plant_config
from hule_viz.session import Session
from hule_viz.sim import friction
from hule_viz.sim.environment import VirtualWall, kalman_gains
from hule_viz.sim.plant import Plant

T = 1e-3


def paddle_plant(edit: object = None, **fields: object) -> Plant:
    """The paddle (no damping: the closed forms below have none) with device ``fields``."""
    p = Plant(load_model("paddle"), PlantConfig(counts_per_rev=0, **fields), edit=edit)  # type: ignore[arg-type]
    p.m.dof_damping[:] = 0.0
    return p


def velocity(p: Plant) -> float:
    return float(p.d.qvel[int(p.link_vadr[0])])


def push(p: Plant, force: float, seconds: float) -> None:
    for _ in range(round(seconds / T)):
        p.sample()
        p.advance(np.array([force]))


def test_the_ideal_plant_is_the_robots_own_model() -> None:
    robot = load_model("hule7")
    p = Plant(robot, PlantConfig())
    assert not p.device.rebuilt
    assert p.m.nq == robot.mj_model.nq and p.m.nu == robot.mj_model.nu and p.m.na == 0
    np.testing.assert_array_equal(p.m.dof_armature, robot.mj_model.dof_armature)
    np.testing.assert_array_equal(p.m.dof_frictionloss, 0.0)


def test_able_plant_has_rotors_lag_cuffs_and_friction() -> None:
    robot = load_model("hule7")
    cfg = make_plant_config("able")
    p = Plant(robot, cfg)
    rotors = p.device.rotor_of >= 0
    assert rotors.sum() == cfg.compliant_joints
    assert p.m.na == robot.n  # one current-loop state per motor
    # the armature moved from the compliant links to their rotors
    assert np.all(p.m.dof_armature[p.device.link_vadr[rotors]] == 0.0)
    np.testing.assert_allclose(p.m.dof_armature[p.device.motor_vadr], robot.armature)
    # friction is LuGre, applied before each physics step: no dry-friction constraint rows
    np.testing.assert_array_equal(p.m.dof_frictionloss, 0.0)
    assert p.m.nuserdata == friction.size(robot.n)
    f_s = max(cfg.f_coulomb, cfg.f_stiction) * np.asarray(robot.tau_max)
    np.testing.assert_allclose(p.device.sigma0, f_s / cfg.z_presliding)  # not capped here
    np.testing.assert_allclose(p.device.f_coulomb, cfg.f_coulomb * np.asarray(robot.tau_max))
    assert p.m.nv == robot.mj_model.nv + cfg.compliant_joints + 6  # rotors + 2 cuffs x 3


def test_torque_lag_is_first_order() -> None:
    """Step force F through the current loop: v(t) = F/m (t - tau (1 - exp(-t/tau)))."""
    tau, F, t = 1e-3, 2.0, 0.02
    p = paddle_plant(tau_a=tau)
    push(p, F, t)
    m = 0.2
    expected = F / m * (t - tau * (1.0 - math.exp(-t / tau)))
    assert velocity(p) == pytest.approx(expected, rel=1e-2)
    assert abs(velocity(p) - F / m * t) > 3 * abs(velocity(p) - expected)  # the lag is seen


def test_coulomb_friction_holds_then_slides() -> None:
    f_c = 0.5  # [N]: fraction of the paddle's 1000 N limit
    held = paddle_plant(f_coulomb=f_c / 1000.0)
    push(held, 0.8 * f_c, 0.2)
    assert abs(velocity(held)) < 1e-6
    slid = paddle_plant(f_coulomb=f_c / 1000.0)
    push(slid, 2.0 * f_c, 0.1)
    assert velocity(slid) == pytest.approx((2.0 * f_c - f_c) / 0.2 * 0.1, rel=2e-2)


def test_a_held_joint_stays_within_a_few_presliding_displacements() -> None:
    """LuGre at rest: under a push of 0.8 f_c the bristles settle at z = 0.8 f_c / sigma0 =
    0.8 z_ba; the paddle moves that plus the model's presliding micro-slip (dz/dt < v while z
    nears g / sigma0), a few z_ba, and then stays. 2 f_c breaks it away."""
    f_c, z_ba = 0.5, 2e-6
    p = paddle_plant(f_coulomb=f_c / 1000.0, z_presliding=z_ba)
    x0 = float(p.d.qpos[0])
    push(p, 0.8 * f_c, 0.1)
    x1 = float(p.d.qpos[0])
    assert float(p.d.userdata[-1]) == pytest.approx(0.8 * z_ba, rel=1e-6)
    assert 0.8 * z_ba < x1 - x0 < 3.0 * z_ba
    push(p, 0.8 * f_c, 0.1)
    assert abs(float(p.d.qpos[0]) - x1) < 1e-3 * z_ba  # no creep under a constant push
    push(p, 2.0 * f_c, 0.05)
    assert float(p.d.qpos[0]) - x0 > 100 * z_ba


def test_the_bristle_state_travels_with_a_copy_and_an_extra_forward_changes_nothing() -> None:
    """The deflections z live in the data (userdata): a deep copy continues identically, and
    an ``mj_forward`` between two steps (a viewer's, an API query's) leaves the run as it is."""
    p = paddle_plant(f_coulomb=0.5 / 1000.0)
    push(p, 0.3, 0.05)
    q = copy.deepcopy(p)
    z = p.d.userdata.copy()
    mujoco.mj_forward(p.m, p.d)
    np.testing.assert_array_equal(p.d.userdata, z)
    r = copy.deepcopy(p)
    friction.apply(r.d.userdata, r.d.qvel, r.d.qfrc_applied, r.d.time)  # z to the present
    z = r.d.userdata.copy()
    friction.apply(r.d.userdata, r.d.qvel, r.d.qfrc_applied, r.d.time)  # no time since
    np.testing.assert_array_equal(r.d.userdata, z)
    push(p, 0.8, 0.05)
    push(q, 0.8, 0.05)
    np.testing.assert_array_equal(p.d.qpos, q.d.qpos)
    np.testing.assert_array_equal(p.d.userdata, q.d.userdata)


def test_the_friction_sets_no_mujoco_callback_and_acts_on_its_own_data_alone() -> None:
    """The friction is an applied force of the plant's own data, written before each physics
    step: MuJoCo's process-wide callbacks stay unset, and another model steps as without it."""
    p = paddle_plant(f_coulomb=0.01)
    push(p, 0.3, 0.05)
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    assert p.d.qfrc_applied[0] != 0.0  # the bristles hold the push
    xml = (
        "<mujoco><size nuserdata='60'/><worldbody><body><joint type='slide' damping='1'/>"
        "<geom size='.1' mass='1'/></body></worldbody></mujoco>"
    )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.userdata[:] = 1.0
    d.qvel[0] = 1.0
    mujoco.mj_step(m, d)
    assert d.qfrc_passive[0] == -1.0 and d.qfrc_applied[0] == 0.0  # the joint damping alone
    np.testing.assert_array_equal(d.userdata, 1.0)


def test_bristle_stiffness_is_capped_where_the_physics_step_could_not_integrate_it() -> None:
    h = 1e-4
    s0, s1 = friction.bristle_gains(np.array([0.1, 100.0]), np.array([0.01, 0.01]), 1e-5, h)
    assert s0[0] == pytest.approx(0.1 / 1e-5)  # below the cap: f_s / z_ba
    assert s0[1] == pytest.approx(0.01 * (0.5 / h) ** 2)  # capped: omega_0 h = 0.5
    np.testing.assert_allclose(s1, 2.0 * np.sqrt(s0 * 0.01))


def test_stiction_needs_the_breakaway_force_then_drops_to_coulomb() -> None:
    f_c, f_s = 0.5, 1.0
    kw = {"f_coulomb": f_c / 1000.0, "f_stiction": f_s / 1000.0, "v_stribeck": 0.01}
    held = paddle_plant(**kw)
    push(held, 0.9 * f_s, 0.2)  # above Coulomb, below breakaway
    assert abs(velocity(held)) < 1e-6
    slid = paddle_plant(**kw)
    push(slid, 1.5 * f_s, 0.2)
    # once well above v_s the friction is Coulomb's: the late acceleration is (F - f_c) / m
    v1 = velocity(slid)
    push(slid, 1.5 * f_s, 0.05)
    assert (velocity(slid) - v1) / 0.05 == pytest.approx((1.5 * f_s - f_c) / 0.2, rel=2e-2)


def test_friction_compensation_cancels_the_nominal_friction() -> None:
    """Coulomb f_c and the paddle's own viscous b, compensated from the encoder velocity: the
    paddle accelerates as if frictionless; without compensation it does not."""
    f_c, F = 0.5, 1.0
    robot = load_model("paddle")
    for comp in (1.0, 0.0):
        p = Plant(robot, PlantConfig(f_coulomb=f_c / 1000.0, friction_comp=comp))
        push(p, F, 0.1)
        if comp:
            assert velocity(p) == pytest.approx(F / 0.2 * 0.1, rel=2e-2)
        else:
            assert velocity(p) < 0.6 * F / 0.2 * 0.1


def test_encoder_reads_the_motor_side_of_the_transmission() -> None:
    """Force F on the motor of the two-mass paddle: in steady acceleration the spring carries the
    link, k_t (x_m - x_l) = m_l F / (m_m + m_l)."""
    m_m, m_l, k_t, F = 0.1, 0.1, 2000.0, 1.0

    def split(spec: mujoco.MjSpec) -> None:
        spec.body("paddle").mass = m_l
        spec.joint("x").armature = m_m

    p = paddle_plant(edit=split, k_j=k_t, c_j=5.0)
    push(p, F, 0.3)
    s = p.sample()
    defl = float(s.q[0] - p.q_true()[0])
    assert defl == pytest.approx(m_l * F / ((m_m + m_l) * k_t), rel=2e-2)


def test_cuffs_carry_the_arm_at_the_start_pose() -> None:
    p = Plant(load_model("hule7"), PlantConfig(k_cuff=3000.0, c_cuff=10.0))
    m, d = p.m, p.d
    cuffs = [
        int(m.jnt_dofadr[j])
        for j in range(m.njnt)
        if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or "").startswith("cuff_")
    ]
    assert len(cuffs) == 6
    mujoco.mj_forward(m, d)
    # spring force = gravity's pull on each cuff axis (the bias holds gravity at rest)
    np.testing.assert_allclose(d.qfrc_spring[cuffs], d.qfrc_bias[cuffs], atol=1e-9)
    assert np.abs(d.qfrc_bias[cuffs]).max() > 1.0  # the arm's weight is really carried


def test_force_sensor_delay_lowpass_and_seeded_noise() -> None:
    robot = load_model("hule7")

    def readings(**fields: object) -> np.ndarray:
        p = Plant(robot, PlantConfig(**fields))  # type: ignore[arg-type]
        out = []
        for k in range(300):
            out.append(p.sample().f_h[:3].copy())
            p.advance(np.full(robot.n, 2.0 * math.sin(0.05 * k)))
        return np.array(out)

    raw = readings()
    assert np.ptp(raw) > 0.1
    np.testing.assert_array_equal(readings(fs_delay=1)[1:], raw[:-1])
    beta = 1.0 - math.exp(-2.0 * math.pi * 100.0 * T)
    lp = readings(fs_cutoff_hz=100.0)
    ref = np.zeros(3)
    for k in range(len(raw)):
        ref = ref + beta * (raw[k] - ref)
    np.testing.assert_allclose(lp[-1], ref, rtol=1e-12, atol=1e-12)
    n1, n2 = readings(fs_noise=1.0, noise_seed=7), readings(fs_noise=1.0, noise_seed=7)
    np.testing.assert_array_equal(n1, n2)
    assert np.std(n1 - raw) == pytest.approx(1.0, rel=0.1)


def test_accelerometer_reads_the_true_handle_acceleration() -> None:
    F = 1.5
    p = paddle_plant(accel_estimator="accelerometer")
    push(p, F, 0.01)
    acc = p.sample().acc
    assert acc is not None
    assert acc[2] == pytest.approx(F / 0.2, rel=1e-9)
    np.testing.assert_allclose(acc[:2], 0.0, atol=1e-12)


def test_kalman_estimator_converges_on_a_parabola() -> None:
    a_true = -3.0  # penetration acceleration [m/s^2]
    F, K = kalman_gains(T, 2000.0, 1e-5)
    assert F.shape == (3, 3) and K.shape == (3,) and 0.0 < K[0] < 1.0
    wall = VirtualWall(EnvConfig(), 0.0, T, plant=PlantConfig(accel_estimator="kalman"))
    wall.reset(np.zeros(3), np.zeros(3))
    step = None
    for k in range(400):
        t = k * T
        step = wall.update(np.array([0.0, 0.0, -0.5 * a_true * t * t]))  # delta = -z
    assert step is not None
    assert step.a == pytest.approx(a_true, rel=1e-2)


def test_accelerometer_estimator_adds_bias_along_the_normal() -> None:
    wall = VirtualWall(
        EnvConfig(), 0.0, T, plant=PlantConfig(accel_estimator="accelerometer", accel_bias=0.2)
    )
    wall.reset(np.zeros(3), np.zeros(3))
    step = wall.update(np.zeros(3), np.array([0.0, 0.0, 4.0]))
    assert step.a == pytest.approx(-4.0 + 0.2)  # delta = z_e - z: a_delta = -a_z


def test_a_very_stiff_transmission_is_the_rigid_plant() -> None:
    def ee_after(plant: PlantConfig) -> np.ndarray:
        s = Session(SessionConfig(scenario="wall", t_f=1.0, q_offset=0.05, plant=plant))
        s.run(0.3)
        return s.plant.ee_position()

    rigid = ee_after(PlantConfig())
    stiff = ee_after(PlantConfig(k_j=1e6, c_j=2.0))
    soft = ee_after(PlantConfig(k_j=3000.0, c_j=2.0))
    assert np.abs(stiff - rigid).max() < 2e-4
    assert np.abs(soft - rigid).max() > 5 * np.abs(stiff - rigid).max()
