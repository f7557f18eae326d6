"""The physics model without geoms and lights (hule_viz.sim.physics_model) against the full one.

The reference is the previous plant model, built as before: the robot's own model (a copy) for
the ideal plant, the device's MjSpec edits compiled as they are for the others. The physics
model must agree with it in every number MuJoCo's physics reads, and a session on it must
follow the same trajectory to the last bit.
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np
import pytest

import hule_viz.sim.device as device_mod
from hule_viz.config import SessionConfig
from hule_viz.model import load_model
from hule_viz.plant_config import PlantConfig, make_plant_config
from hule_viz.session import Session
from hule_viz.sim.physics_model import PHYSICS_ARENA

EXCLUDED_FIELDS = {
    # what a body's geoms are: where they start in geom_* and how many (none left)
    "body_geomadr",
    "body_geomnum",
    # the names buffer lost the geoms' and lights' names, so the other names' offsets in it,
    # its size and its hash map differ (the names themselves are compared by id below)
    "names_map",
    "nnames",
    "nnames_map",
    # the size of the model's one allocation, and the hash of its sizes (ngeom, nlight, ...)
    "nbuffer",
    "signature",
    # the counts of the deleted elements
    "ngeom",
    "nlight",
    # the arena of each MjData: 1 MiB instead of the compiler's 14 MiB (no number depends on it)
    "narena",
}
"""Numeric MjModel fields allowed to differ, besides those of the deleted elements."""

EXCLUDED_PREFIXES = ("geom_", "light_", "mesh_", "name_")
"""Fields of the deleted elements (geoms, lights; meshes are only drawn through geoms) and the
names buffer's per-object offsets (``name_<object>adr``)."""

NAMED = (
    mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR,
    mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_KEY,
    mujoco.mjtObj.mjOBJ_CAMERA, mujoco.mjtObj.mjOBJ_SENSOR, mujoco.mjtObj.mjOBJ_EQUALITY,
)  # fmt: skip
"""Object types whose names and ids must be unchanged."""

PROFILES = ("ideal", "able")


def _profile(name: str) -> PlantConfig:
    return PlantConfig() if name == "ideal" else make_plant_config(name)


def _use_full_models(mp: pytest.MonkeyPatch) -> None:
    """Make the device build its model as before: the spec compiled as it is (the ideal
    plant's cached pair bypassed, so that the cache never holds a full model)."""
    mp.setattr(device_mod, "split_models", _full_models)
    mp.setattr(device_mod, "_plain_models", lambda p: _full_models(mujoco.MjSpec.from_file(p)))


def _full_models(spec: mujoco.MjSpec) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """``split_models`` as the device built its model before: the spec compiled as it is."""
    return spec.compile(), spec.compile()


def _numeric_fields(m: mujoco.MjModel) -> dict[str, Any]:
    """Every numeric field of ``m``: arrays, sizes, and those of ``opt``, ``stat``, ``vis``."""
    out: dict[str, Any] = {}
    for name in dir(m):
        if name.startswith("_") or name in ("names", "paths", "text_data"):  # bytes
            continue
        value = getattr(m, name)
        if callable(value):
            continue
        if isinstance(value, (np.ndarray, int, float)):
            out[name] = value
        elif name in ("opt", "stat"):
            out.update(_struct(value, name))
        elif name == "vis":
            for group in dir(value):
                if not group.startswith("_"):
                    out.update(_struct(getattr(value, group), f"vis.{group}"))
        else:
            raise AssertionError(f"MjModel.{name}: a field this test does not compare")
    return out


def _struct(obj: object, prefix: str) -> dict[str, Any]:
    fields = {}
    for f in dir(obj):
        if not f.startswith("_") and not callable(getattr(obj, f)):
            fields[f"{prefix}.{f}"] = getattr(obj, f)
    return fields


def _equal(a: Any, b: Any) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    return bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))


def _old_model(profile: str, monkeypatch: pytest.MonkeyPatch) -> mujoco.MjModel:
    """The plant model as the device built it before it dropped the geoms."""
    robot = load_model("hule7")
    cfg = _profile(profile)
    if profile == "ideal":
        m = copy.deepcopy(robot.mj_model)
        device_mod._set_hand(m, robot, cfg)
        return m
    with monkeypatch.context() as mp:
        _use_full_models(mp)
        return device_mod.build_device(robot, cfg).m


@pytest.mark.parametrize("profile", PROFILES)
def test_the_physics_model_has_every_number_of_the_full_one(
    profile: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    old = _old_model(profile, monkeypatch)
    dev = device_mod.build_device(load_model("hule7"), _profile(profile))
    new = dev.m
    assert old.ngeom > 0 and old.nlight > 0
    assert new.ngeom == 0 and new.nlight == 0
    assert new.narena == PHYSICS_ARENA < old.narena
    a, b = _numeric_fields(old), _numeric_fields(new)
    assert a.keys() == b.keys()
    compared = [k for k in a if k not in EXCLUDED_FIELDS and not k.startswith(EXCLUDED_PREFIXES)]
    assert len(compared) > 300  # bodies, joints, dofs, actuators, tendons, sites, opt, stat...
    differ = [k for k in compared if not _equal(a[k], b[k])]
    assert differ == []
    # the derived constants a constraint's regularization (the joint limits') depends on
    for k in ("dof_invweight0", "body_invweight0", "stat.meaninertia", "dof_M0", "body_mass"):
        assert k in compared
    for obj in NAMED:
        n = {
            mujoco.mjtObj.mjOBJ_BODY: old.nbody, mujoco.mjtObj.mjOBJ_JOINT: old.njnt,
            mujoco.mjtObj.mjOBJ_ACTUATOR: old.nu, mujoco.mjtObj.mjOBJ_TENDON: old.ntendon,
            mujoco.mjtObj.mjOBJ_SITE: old.nsite, mujoco.mjtObj.mjOBJ_KEY: old.nkey,
            mujoco.mjtObj.mjOBJ_CAMERA: old.ncam, mujoco.mjtObj.mjOBJ_SENSOR: old.nsensor,
            mujoco.mjtObj.mjOBJ_EQUALITY: old.neq,
        }[obj]  # fmt: skip
        names = [mujoco.mj_id2name(old, obj, i) for i in range(n)]
        assert [mujoco.mj_id2name(new, obj, i) for i in range(n)] == names
    # the visual model is the full one: every number, geoms and lights included
    va, vb = _numeric_fields(old), _numeric_fields(dev.visual)
    assert [k for k in va if not _equal(va[k], vb[k])] == []


def _trajectory(profile: str, periods: int) -> tuple[np.ndarray, np.ndarray, int, Session]:
    """qpos, qvel after each of ``periods`` control periods of the wall scenario, shortened
    (the wall 5 mm below the start, reached after ~0.1 s), the periods in contact, the session."""
    cfg = SessionConfig(scenario="wall", controller="vdc", t_reg=0.05, t_f=0.4)
    cfg.plant = _profile(profile)
    s = Session(cfg, channels=False)
    s.set_params(z_e=s.default_z_e() + 0.025)  # 5 mm below the hand's start
    qpos = np.empty((periods, s.plant.m.nq))
    qvel = np.empty((periods, s.plant.m.nv))
    contact = 0
    for k in range(periods):
        assert s.step()
        qpos[k], qvel[k] = s.plant.d.qpos, s.plant.d.qvel
        contact += bool(s.in_contact)
    return qpos, qvel, contact, s


@pytest.mark.parametrize("profile", PROFILES)
def test_a_session_on_the_physics_model_follows_the_full_models_trajectory_bit_for_bit(
    profile: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    periods = 400
    with monkeypatch.context() as mp:
        _use_full_models(mp)
        q_full, v_full, _, full = _trajectory(profile, periods)
    q, v, contact, s = _trajectory(profile, periods)
    assert full.plant.m.ngeom > 0 and s.plant.m.ngeom == 0
    assert contact > 100  # well into the wall
    assert np.array_equal(q, q_full) and np.array_equal(v, v_full)
    assert np.array_equal(s.trace.table(), full.trace.table())
    # in a fraction of the smaller arena (constraint rows of the able plant's friction)
    assert s.plant.m.narena < full.plant.m.narena
    assert 0 < s.plant.d.maxuse_arena < s.plant.m.narena // 50
    # the wall is drawn from the visual model, where the session moved it
    gid = s.robot.wall_geom_id
    assert np.array_equal(s.plant.visual.geom_pos[gid], full.plant.visual.geom_pos[gid])


_CONTACT_XML = """
<mujoco>
  <option density="{density}"><flag contact="{contact}"/></option>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body pos="0 0 0.2"><freejoint/><geom type="sphere" size="0.05" mass="1"/></body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize(
    ("contact", "density", "message"),
    [("enable", 0.0, "contacts"), ("disable", 1.2, "medium")],
)
def test_a_model_whose_geoms_do_more_than_draw_is_refused(
    contact: str, density: float, message: str
) -> None:
    from hule_viz.sim.physics_model import split_models

    xml = _CONTACT_XML.format(contact=contact, density=density)
    with pytest.raises(ValueError, match=message):
        split_models(mujoco.MjSpec.from_string(xml))
    # without contacts and a medium the same model splits, and falls alike in both
    physics, visual = split_models(
        mujoco.MjSpec.from_string(_CONTACT_XML.format(contact="disable", density=0.0))
    )
    assert physics.ngeom == 0 and visual.ngeom == 2
    dp, dv = mujoco.MjData(physics), mujoco.MjData(visual)
    mujoco.mj_step(physics, dp, nstep=200)
    mujoco.mj_step(visual, dv, nstep=200)
    assert np.array_equal(dp.qpos, dv.qpos) and dp.qpos[2] < 0.2
