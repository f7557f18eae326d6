"""hule_viz: subsystem-based adaptive impedance control of a 7-DoF haptic exoskeleton, made visible.

Implements Hejrati & Mattila, "Nonlinear Subsystem-based Adaptive Impedance Control of Physical
Human-Robot-Environment Interaction in Contact-rich Tasks", IEEE RA-L 2023.

The names a script needs::

    from hule_viz import Session, SessionConfig, Controller, register_controller

    s = Session(SessionConfig(controller="vdc", scenario="wall"))
    result = s.run()                    # the verdicts: passive, stable, E_c_min, ...

- :class:`Session`, :class:`SessionConfig`: one experiment (plant, controller, wall, trace);
  :func:`apply_params` sets parameters by their table names (``k_e``, ``element``, ...).
- :class:`Controller`, :class:`Measurement`, :class:`Reference`: what a controller is, what it
  receives, what it tracks; :func:`register_controller`, :func:`controller_names`,
  :func:`make_controller`: the controller registry (docs/controllers.md).
- :func:`load_model`: the MJCF model and its Pinocchio twins.
- :class:`ParamError`, :class:`HuleVizError`: the errors the package raises on purpose.

The names are imported on first use, so ``import hule_viz`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
__all__ = [
    "Controller",
    "HuleVizError",
    "Measurement",
    "ParamError",
    "Reference",
    "Session",
    "SessionConfig",
    "__version__",
    "apply_params",
    "controller_names",
    "load_model",
    "make_controller",
    "register_controller",
]

if TYPE_CHECKING:
    from hule_viz.config import SessionConfig, apply_params
    from hule_viz.control import (
        Controller,
        Measurement,
        controller_names,
        make_controller,
        register_controller,
    )
    from hule_viz.errors import HuleVizError, ParamError
    from hule_viz.model import load_model
    from hule_viz.session import Session
    from hule_viz.sim.trajectory import Reference


def __getattr__(name: str) -> Any:
    """Import a public name on first use (PEP 562)."""
    if name == "Session":
        from hule_viz.session import Session

        return Session
    if name in ("SessionConfig", "apply_params"):
        from hule_viz import config

        return getattr(config, name)
    if name in ("Controller", "Measurement", "controller_names", "make_controller",
                "register_controller"):  # fmt: skip
        from hule_viz import control

        return getattr(control, name)
    if name in ("HuleVizError", "ParamError"):
        from hule_viz import errors

        return getattr(errors, name)
    if name == "load_model":
        from hule_viz.model import load_model

        return load_model
    if name == "Reference":
        from hule_viz.sim.trajectory import Reference

        return Reference
    raise AttributeError(f"module 'hule_viz' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
