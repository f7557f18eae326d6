"""05 - Your own controller: register it, run it, record its own trace channel.

What it teaches:

- a controller is a class with ``compute(meas, ref) -> tau`` (joint torques [N m]); subclassing
  :class:`hule_viz.Controller` gives the other methods their defaults (docs/controllers.md);
- :func:`hule_viz.register_controller` makes a factory ``(robot, cfg) -> Controller`` available
  under a name: ``SessionConfig(controller=NAME)`` is then valid, as are the API, the page and
  recordings in the same process (an installed package does the same through an entry point:
  ``examples/plugin_controller/``);
- a factory may build on a registered controller: here the classical impedance controller with
  its torques clipped to +-LIMIT N m per joint (a drive's saturation), which records one trace
  channel, ``sat_joints``, the number of joints at the limit;
- an unknown name is a :class:`hule_viz.ParamError` that lists the valid ones.

Run: ``python examples/05_custom_controller.py`` (a few seconds).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hule_viz import (
    Controller,
    Measurement,
    ParamError,
    Reference,
    Session,
    SessionConfig,
    make_controller,
    register_controller,
)

LIMIT = 8.0
"""Torque limit of every joint [N m]."""


class Saturated(Controller):
    """The classical impedance controller with its torques clipped to +-LIMIT N m."""

    name = "saturated"

    def __init__(self, inner: Controller) -> None:
        self.inner, self.at_limit = inner, 0

    def reset(self, meas: Measurement) -> None:
        self.inner.reset(meas)

    def set_params(self, **params: Any) -> None:
        self.inner.set_params(**params)

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        tau = self.inner.compute(meas, ref)
        self.at_limit = int(np.count_nonzero(np.abs(tau) > LIMIT))
        return np.clip(tau, -LIMIT, LIMIT)

    def channels(self) -> tuple[str, ...]:
        return ("sat_joints",)

    def channel_doc(self) -> dict[str, str]:
        return {"sat_joints": f"[-] joints whose torque is at the +-{LIMIT:g} N m limit"}

    def write_channels(self, out: np.ndarray) -> None:
        out[0] = self.at_limit


def main() -> None:
    register_controller(
        "saturated", lambda robot, cfg: Saturated(make_controller("impedance", robot, cfg))
    )
    for name in ("impedance", "saturated"):
        s = Session(SessionConfig(controller=name, scenario="square", t_f=2.0))
        r = s.run()
        tau = np.abs(s.trace["tau"]).max()
        line = f"{name:>10}: x-y RMS {r['rms']['e_pxy_mm']:.2f} mm, peak |tau| {tau:.2f} N m"
        if name == "saturated":
            steps = np.count_nonzero(s.trace["sat_joints"])
            line += f", at the limit in {steps} of {len(s.trace)} steps"
        print(line)
    try:
        SessionConfig(controller="nosuch").validate()
    except ParamError as exc:
        print(f"refused: {exc}")


if __name__ == "__main__":
    main()
