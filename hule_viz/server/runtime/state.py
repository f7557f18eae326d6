"""What the live loop publishes besides the snapshot: its state dict and the scene geometry."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from hule_viz.config import plant_overrides
from hule_viz.jsonable import to_json
from hule_viz.session import session_status
from hule_viz.verdicts import dynamic_status

if TYPE_CHECKING:
    from hule_viz.server.runtime.loop import RuntimeLoop
    from hule_viz.session import Session

__all__ = ["base_status", "make_state", "scene_info"]


def base_status(s: Session) -> dict[str, Any]:
    """:func:`hule_viz.session.session_status` of ``s`` with its plant: ``plant`` (the
    profile) and ``plant_set`` (the fields that differ from it)."""
    return {
        **session_status(s),
        "plant": s.cfg.plant.profile,
        "plant_set": to_json(plant_overrides(s.cfg.plant)),
    }


def make_state(loop: RuntimeLoop, rtf: float) -> dict[str, Any]:
    """The published state of ``loop``: :func:`hule_viz.session.session_status` and the loop's
    own keys (as in :meth:`LiveRuntime.status`, without the timing statistics); ``rtf`` is the
    real-time factor over the last second.

    The dynamic keys (time, energies and their verdicts, the safety cut, the light) are
    :func:`hule_viz.verdicts.dynamic_status`, computed at every publish.
    The status's static part (``t_end``, ``model``, ``scenario``, ``controller``, ``params``,
    ``plant``, ``plant_set``) is the loop's :attr:`~RuntimeLoop.base_status`
    (:func:`base_status`), rebuilt after each change; building the
    parameters costs about as much as a control step, too much for every publish.
    """
    s = loop.session
    dyn = dynamic_status(s)
    intent = loop.intent
    return {
        **loop.base_status,
        **dyn,  # the dynamic keys of session_status
        # the loop's
        "stable": dyn["passive"] and dyn["safety_cut"] is None,
        "paused": loop.paused,
        "realtime_factor": float(rtf),
        "realtime": loop.realtime,
        "process": loop.process,
        "priority": loop.priority,
        "dropped_s": float(loop.dropped_s),
        "steps": loop.steps,
        "loop_scenario": loop.loop_scenario,
        "time_scale": loop.time_scale,
        "hand_target": intent.target,
        "hand_stiffness": intent.stiffness,
        "device": loop.device_port.state(),  # the device port's block (docs/device_port.md)
    }


def scene_info(s: Session, version: int, layout: int = 0) -> dict[str, Any]:
    """Static geometry for the page: ``normal`` wall outward normal (3,), ``z_e`` [m],
    ``wall_centre`` (3,) [m], ``wall_half`` (2,) [m], ``wall_enabled``, ``path`` desired path
    waypoints (k, 3) [m], ``x_start`` hand start (3,) [m], ``t_end`` [s], ``bodies`` the
    model's body names by index (a rebuilt plant may add rotor bodies), ``version``; and the
    rows' ``layout`` (:class:`~hule_viz.server.runtime.loop.RuntimeLoop`): ``model`` (its
    name), ``columns`` and ``channels`` ((name, width) pairs) of the trace, ``nq`` (joint
    positions in a pose row), ``wall_geom_id`` and ``visual`` (the plant's visual MjModel: the
    session's own object; a reader copies it)."""
    m = s.plant.visual  # the geoms' model (the physics model has none); same bodies
    gid = getattr(s.robot, "wall_geom_id", -1)
    if gid >= 0:
        centre = np.array(m.geom_pos[gid], dtype=float)
        half = np.array(m.geom_size[gid][:2], dtype=float)
    else:
        centre = np.asarray(s.x_start, dtype=float) - 0.03 * np.asarray(s.wall.n)
        half = np.array([0.15, 0.2])
    n = np.asarray(s.wall.n, dtype=float)
    # the drawn plane sits at the wall surface z_e along n, under the hand's start position
    centre = centre - (float(n @ centre) - float(s.wall.z_e)) * n
    return {
        "normal": n.copy(),
        "z_e": float(s.wall.z_e),
        "wall_centre": centre,
        "wall_half": half,
        "wall_enabled": bool(getattr(s.wall, "enabled", True)),
        "path": np.array(s.path.positions, dtype=float),
        "x_start": np.asarray(s.x_start, dtype=float).copy(),
        "t_end": float(s.t_end),
        "bodies": tuple(
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) or f"body{i}" for i in range(m.nbody)
        ),
        "version": version,
        "layout": layout,
        "model": s.cfg.model,
        "columns": tuple(s.trace.columns),
        "channels": tuple((name, sl.stop - sl.start) for name, sl in s.trace.channels.items()),
        "nq": int(m.nq),
        "wall_geom_id": int(gid),
        "visual": m,
    }
