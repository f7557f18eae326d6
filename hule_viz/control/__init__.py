"""Controllers: the paper's VDC, the classical impedance baseline, and the others.

The names come from one registry (:mod:`hule_viz.control.registry`): the built-ins are
registered here, a script adds its own with :func:`register_controller`, an installed package
through the entry-point group ``hule_viz.controllers``. :func:`make_controller` is the one
place that maps a name to an instance. Each built-in factory imports its module when first
called (the compiled VDC kernels are not loaded by ``import hule_viz.control``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hule_viz.control.base import Controller, Measurement
from hule_viz.control.kinematics import Kinematics
from hule_viz.control.registry import (
    ENTRY_POINT_GROUP,
    ControllerInfo,
    ControllerLoadError,
    Factory,
    UnknownController,
    check_controller,
    controller_info,
    controller_names,
    controllers,
    load_factory,
    problems,
    rediscover,
    register_controller,
    unregister_controller,
)

if TYPE_CHECKING:
    from hule_viz.config import SessionConfig
    from hule_viz.model import RobotModel

__all__ = [
    "ENTRY_POINT_GROUP",
    "Controller",
    "ControllerInfo",
    "ControllerLoadError",
    "Factory",
    "Kinematics",
    "Measurement",
    "UnknownController",
    "available_controllers",
    "controller_info",
    "controller_names",
    "controllers",
    "make_controller",
    "problems",
    "rediscover",
    "register_controller",
    "unregister_controller",
]


def _vdc(robot: RobotModel, cfg: SessionConfig) -> Controller:
    """The paper's VDC with the natural adaptation law (eq. 8-20, Lemma 1)."""
    from hule_viz.control.vdc import make_vdc

    return make_vdc(robot, cfg)


def _impedance(robot: RobotModel, cfg: SessionConfig) -> Controller:
    """Classical impedance control on the nominal model (the reference baseline)."""
    from hule_viz.control.impedance import ImpedanceController

    return ImpedanceController(
        robot.pin_nominal, robot.ee_frame, cfg.impedance, robot.q_start, **cfg.controller_params
    )


def _nabic(robot: RobotModel, cfg: SessionConfig) -> Controller:
    """Neural-network adaptive impedance control (RBF network, Table I)."""
    from hule_viz.control.nabic import make_nabic

    return make_nabic(robot, cfg)


def _mfai(robot: RobotModel, cfg: SessionConfig) -> Controller:
    """Model-free adaptive impedance control (time-delay estimation, Table I)."""
    from hule_viz.control.mfai import make_mfai

    return make_mfai(robot, cfg)


def _render(robot: RobotModel, cfg: SessionConfig) -> Controller:
    """Pure haptic rendering tau = J^T f_c (the paddle's controller)."""
    from hule_viz.control.render import RenderController

    return RenderController()


for _name, _factory in (("vdc", _vdc), ("impedance", _impedance), ("nabic", _nabic),
                        ("mfai", _mfai)):  # fmt: skip
    register_controller(_name, _factory, package="hule_viz")
register_controller("render", _render, package="hule_viz", hidden=True)


def available_controllers() -> list[str]:
    """The controller names a person may choose, built-ins first (:func:`controller_names`)."""
    return list(controller_names())


def make_controller(name: str, robot: RobotModel, cfg: SessionConfig) -> Controller:
    """Build controller ``name`` for ``robot`` (hidden ones such as ``render`` too).

    Raises:
        UnknownController: ``name`` is not registered (the message lists the valid names).
        ControllerLoadError: a plug-in that fails to load or builds something that is not a
            :class:`Controller` (the message names its package and entry point).
    """
    controller = load_factory(name)(robot, cfg)
    check_controller(name, controller)
    return controller
