"""The friction callback shares MuJoCo's one ``mjcb_passive`` with a user's own callback.

A user's C callback set before ``import hule_viz`` keeps running for the user's models after
an able session (the friction chains it and hands it every data that is not its own); one set
during a session is detected at the next period (a divergence naming the cause) and chained at
Reset; a Python callable is refused with a message saying why. Each case runs in its own
process: the callback is process-wide. The offsets the callback reads come from MuJoCo's
declarations, and a layout that does not match the library is refused naming the version.
"""

from __future__ import annotations

import ctypes
import json
import subprocess
import sys

import mujoco
import pytest

from hule_viz.sim import mjlayout

_USER = """
import ctypes, json, mujoco
seen = []
SIG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)

@SIG
def users(m, d):
    seen.append(d)

mujoco.set_mjcb_passive(users)
XML = "<mujoco><worldbody><body><joint/><geom size='.1' mass='1'/></body></worldbody></mujoco>"
um = mujoco.MjModel.from_xml_string(XML)
ud = mujoco.MjData(um)
"""

_BEFORE = (
    _USER
    + """
from hule_viz import Session, SessionConfig
from hule_viz.plant_config import make_plant_config
from hule_viz.sim import friction
s = Session(SessionConfig(plant=make_plant_config("able")))
s.advance(200)
ours = s.plant.d._address
during = len(seen)
n0 = len(seen)
mujoco.mj_step(um, ud, nstep=10)
print(json.dumps({
    "during": during, "after": len(seen) - n0,
    "ours_seen": ours in seen, "user_seen": ud._address in seen,
    "friction_time": float(s.plant.d.userdata[2]), "t": s.plant.d.time,
    "chained": friction.callback() is not None,
    "diverged": s.summary()["diverge_reason"],
}))
"""
)

_DURING = (
    """
import ctypes, json, mujoco
from hule_viz import Session, SessionConfig
from hule_viz.plant_config import make_plant_config
s = Session(SessionConfig(plant=make_plant_config("able")))
s.advance(50)
"""
    + _USER
    + """
s.advance(50)
first = s.summary()["diverge_reason"]
s.reset()
n_reset = len(seen)
s.advance(50)
ours_after = s.plant.d._address in seen[n_reset:]
n0 = len(seen)
mujoco.mj_step(um, ud, nstep=10)
print(json.dumps({
    "first": first, "after_reset": s.summary()["diverge_reason"],
    "user_after": len(seen) - n0, "ours_seen": ours_after,
}))
"""
)

_PYTHON = """
import mujoco
mujoco.set_mjcb_passive(lambda m, d: None)
from hule_viz.sim import friction
try:
    friction.install()
except friction.CallbackError as exc:
    print("refused:", exc)
finally:
    mujoco.set_mjcb_passive(None)
"""


def _child(code: str) -> str:
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert run.returncode == 0, run.stderr[-3000:]
    return run.stdout.strip().splitlines()[-1]


def test_a_users_callback_set_before_import_still_runs_after_an_able_session() -> None:
    out = json.loads(_child(_BEFORE))
    assert out["diverged"] == ""
    assert out["chained"]
    # the friction ran on the session's data, up to its last physics step
    assert out["friction_time"] > 0.19 and out["friction_time"] <= out["t"]
    # the user's callback never saw the session's data, and sees the user's own steps
    assert not out["ours_seen"]
    assert out["after"] >= 10 and out["user_seen"]


def test_a_callback_set_during_a_session_is_detected_then_chained_at_reset() -> None:
    out = json.loads(_child(_DURING))
    assert "mjcb_passive was replaced" in out["first"]
    assert out["after_reset"] == ""
    assert out["user_after"] >= 10 and not out["ours_seen"]


def test_a_python_callable_as_mjcb_passive_is_refused_with_the_reason() -> None:
    line = _child(_PYTHON)
    assert line.startswith("refused:") and "Python callable" in line and "CFUNCTYPE" in line


def test_the_offsets_are_mujocos_declared_layout_and_read_live_data() -> None:
    off = mjlayout.offsets()
    assert set(off) == set(mjlayout.FIELDS)
    d = mujoco.MjData(mujoco.MjModel.from_xml_string("<mujoco><size nuserdata='2'/></mujoco>"))
    d.time = 0.375
    base = int(d._address)
    assert ctypes.c_double.from_address(base + off["time"]).value == 0.375
    assert ctypes.c_void_p.from_address(base + off["userdata"]).value == d.userdata.ctypes.data


def test_a_layout_that_does_not_match_the_library_is_refused_naming_the_version(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    mjlayout.offsets.cache_clear()
    mjlayout._struct.cache_clear()
    monkeypatch.setitem(mjlayout._SCALARS, "mjtSize", ctypes.c_int32)  # a wrong declaration
    try:
        with pytest.raises(mjlayout.LayoutError, match=f"MuJoCo {mujoco.__version__}"):
            mjlayout.offsets()
    finally:
        mjlayout.offsets.cache_clear()
        mjlayout._struct.cache_clear()
