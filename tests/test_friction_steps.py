"""The LuGre friction steps the same numbers however it is run, and leaves MuJoCo's callbacks
to the user.

The plant applies the friction before each physics step: in compiled code calling MuJoCo's
``mj_step`` (:func:`hule_viz.sim.friction.steps`), through the bindings
(:func:`~hule_viz.sim.friction.step_python`), or interpreted without numba's JIT; a batched
trial does the same inside the lockstep engine (``tests/test_batch.py``). A user's
``mjcb_passive`` set before ``import hule_viz`` is still MuJoCo's after an able session (each
case that touches the process-wide callback runs in its own process).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from hule_viz.model import load_model
from hule_viz.plant_config import PlantConfig, make_plant_config
from hule_viz.sim.plant import Plant

_RUN = """
import numpy as np
from hule_viz.model import load_model
from hule_viz.plant_config import PlantConfig
from hule_viz.sim.plant import Plant
p = Plant(load_model("paddle"), PlantConfig(counts_per_rev=0, f_coulomb=0.0005))
for _ in range(50):
    p.sample()
    p.advance(np.array([0.3]))
print(p._direct is not None, repr(float(p.d.userdata[-1])), repr(float(p.d.qvel[0])))
"""

_USER = """
import ctypes, json, mujoco
seen = []
SIG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)

@SIG
def users(m, d):
    seen.append(d)

mujoco.set_mjcb_passive(users)
mine = ctypes.cast(mujoco.get_mjcb_passive(), ctypes.c_void_p).value
XML = "<mujoco><worldbody><body><joint/><geom size='.1' mass='1'/></body></worldbody></mujoco>"
um = mujoco.MjModel.from_xml_string(XML)
ud = mujoco.MjData(um)
from hule_viz import Session, SessionConfig
from hule_viz.plant_config import make_plant_config
s = Session(SessionConfig(plant=make_plant_config("able")))
s.advance(200)
n0 = len(seen)
mujoco.mj_step(um, ud, nstep=10)
print(json.dumps({
    "still_mine": ctypes.cast(mujoco.get_mjcb_passive(), ctypes.c_void_p).value == mine,
    "after": len(seen) - n0, "user_seen": ud._address in seen,
    "friction_time": float(s.plant.d.userdata[1]), "t": s.plant.d.time,
    "diverged": s.summary()["diverge_reason"],
}))
"""


def _child(code: str, **env: str) -> str:
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False,
        env={**os.environ, **env},
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    return run.stdout.strip().splitlines()[-1]


def _able_pair() -> tuple[Plant, Plant]:
    robot = load_model("hule7")
    a, b = (Plant(robot, make_plant_config("able")) for _ in range(2))
    b._direct = None  # through the bindings
    return a, b


def test_the_compiled_steps_equal_the_bindings_steps_to_the_bit() -> None:
    compiled, bound = _able_pair()
    assert compiled._direct is not None
    tau = 0.3 * np.asarray(load_model("hule7").tau_max)
    for k in range(200):
        for p in (compiled, bound):
            p.sample()
            p.advance(tau * np.sin(0.05 * k))
    np.testing.assert_array_equal(compiled.d.qpos, bound.d.qpos)
    np.testing.assert_array_equal(compiled.d.userdata, bound.d.userdata)
    np.testing.assert_array_equal(compiled.d.qfrc_applied, bound.d.qfrc_applied)
    assert np.any(compiled.d.userdata[-7:] != 0.0)  # the bristles moved


def test_without_numbas_jit_the_friction_steps_the_same_numbers() -> None:
    compiled = _child(_RUN).split()
    python = _child(_RUN, NUMBA_DISABLE_JIT="1").split()
    assert compiled[0] == "True" and python[0] == "False"  # compiled mj_step calls / bindings
    assert compiled[1:] == python[1:]
    assert float(python[1]) > 0.0  # the bristles hold the push


def test_a_users_callback_set_before_import_is_still_mujocos_after_an_able_session() -> None:
    out = json.loads(_child(_USER))
    assert out["diverged"] == ""
    assert out["still_mine"]  # hule_viz set no callback of its own
    # the friction ran on the session's data, up to its last physics step
    assert 0.19 < out["friction_time"] <= out["t"]
    assert out["after"] >= 10 and out["user_seen"]  # the user's steps still call it


def test_a_plant_config_without_friction_steps_without_it() -> None:
    p = Plant(load_model("paddle"), PlantConfig(counts_per_rev=0))
    assert p.m.nuserdata == 0 and p._direct is None
    p.sample()
    p.advance(np.array([0.3]))
    assert p.d.qfrc_applied[0] == 0.0
