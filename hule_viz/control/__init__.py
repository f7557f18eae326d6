"""Controllers: the paper's VDC, the classical impedance baseline, and the others.

``make_controller`` is the one place that maps a name to an instance.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING

from hule_viz.control.base import Controller, Kinematics, Measurement, UnknownController

if TYPE_CHECKING:
    from hule_viz.config import SessionConfig
    from hule_viz.model import RobotModel

__all__ = [
    "CONTROLLERS",
    "Controller",
    "Kinematics",
    "Measurement",
    "UnknownController",
    "available_controllers",
    "make_controller",
]

Factory = Callable[["RobotModel", "SessionConfig"], Controller]


def _impedance(robot: RobotModel, cfg: SessionConfig) -> Controller:
    from hule_viz.control.impedance import ImpedanceController

    return ImpedanceController(
        robot.pin_nominal, robot.ee_frame, cfg.impedance, robot.q_start, **cfg.controller_params
    )


def _render(robot: RobotModel, cfg: SessionConfig) -> Controller:
    from hule_viz.control.render import RenderController

    return RenderController()


CONTROLLERS: dict[str, tuple[str, str] | Factory] = {
    # name -> factory, or (module, function) resolved lazily; a missing module means "not built"
    "vdc": ("hule_viz.control.vdc", "make_vdc"),
    "impedance": _impedance,
    "nabic": ("hule_viz.control.nabic", "make_nabic"),
    "mfai": ("hule_viz.control.mfai", "make_mfai"),
    "render": _render,
}


def _resolve(name: str) -> Factory | None:
    entry = CONTROLLERS.get(name)
    if entry is None:
        return None
    if callable(entry):
        return entry
    module, func = entry
    try:
        return getattr(importlib.import_module(module), func)  # type: ignore[no-any-return]
    except (ModuleNotFoundError, AttributeError):
        return None


def available_controllers() -> list[str]:
    """Names whose implementation is present."""
    return [name for name in CONTROLLERS if _resolve(name) is not None]


def make_controller(name: str, robot: RobotModel, cfg: SessionConfig) -> Controller:
    """Build controller ``name`` for ``robot``.

    Raises:
        UnknownController: the name is unknown or its implementation is not available.
    """
    factory = _resolve(name)
    if factory is None:
        valid = ", ".join(available_controllers())
        raise UnknownController(f"controller: {name!r} is not available; available: {valid}")
    return factory(robot, cfg)
