"""The scene sends a body's pose only when it moved: a still body costs nothing per frame, a
moved one is sent, and a re-ordered model poses every body again."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from hule_viz.model import load_model
from hule_viz.server.scene import POSE_TOL, MujocoScene


class _Handle:
    def __init__(self, log: list[str], name: str) -> None:
        self.__dict__.update(_log=log, _name=name, color=(0, 0, 0), visible=True)

    def __setattr__(self, key: str, value: Any) -> None:
        if key in ("position", "wxyz"):
            self._log.append(f"{self._name}.{key}")
        self.__dict__[key] = value


class _Scene:
    def __init__(self) -> None:
        self.log: list[str] = []

    def add_frame(self, path: str, **_: Any) -> _Handle:
        return _Handle(self.log, path.rsplit("/", 1)[-1])

    def add_mesh_simple(self, path: str, *_: Any, **__: Any) -> _Handle:
        return _Handle(self.log, path)


def test_only_the_bodies_that_moved_are_sent() -> None:
    m = load_model().mj_model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    sc = _Scene()
    ms = MujocoScene(sc, m)  # type: ignore[arg-type]
    n = len(ms.body_names)
    ms.update(d.xpos, d.xquat)
    assert len(sc.log) == 2 * n  # the first frame: every body
    sc.log.clear()
    ms.update(d.xpos.copy(), d.xquat.copy())
    assert sc.log == []  # nothing moved: nothing sent
    xpos = d.xpos.copy()
    moved = ms.body_names[-1]
    xpos[ms.body_ids[-1]] += 10 * POSE_TOL
    xpos[ms.body_ids[0]] += 0.1 * POSE_TOL  # below the tolerance: still
    ms.update(xpos, d.xquat)
    assert sc.log == [f"{moved}.position", f"{moved}.wxyz"]
    sc.log.clear()
    ms.set_body_order([mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(m.nbody)])
    ms.update(xpos, d.xquat)
    assert len(sc.log) == 2 * n and np.all(ms.body_ids >= 0)
