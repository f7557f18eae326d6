"""09 - The parameter table: one name, unit, range and doc for every surface.

What it teaches:

- every parameter (``k_e``, ``element``, ``K_d``, ``gamma``, ``plant``, ``delay``, ...) is one
  :class:`hule_viz.params.ParamSpec` in :data:`hule_viz.params.TABLE`: its unit, range, doc,
  command-line flag, whether a running session takes it live, and its place in the
  configuration; the CLI flags, the API's schema and the page's sliders are built from it;
- :func:`hule_viz.apply_params` sets parameters by name on a configuration (validated, all or
  nothing), :func:`hule_viz.config.params_of` reads them back;
- a bad value is a :class:`hule_viz.ParamError` naming the parameter and its valid range (the
  CLI exits with status 2, the API answers 422, the page shows it beside the control);
- a running session takes live parameters as a command (:mod:`hule_viz.commands`).

Run: ``python examples/09_parameters.py`` (a few seconds).
"""

from __future__ import annotations

import math

from hule_viz import ParamError, Session, SessionConfig, apply_params
from hule_viz.commands import parse_command
from hule_viz.config import params_of
from hule_viz.params import TABLE, live_params


def main() -> None:
    for name in ("k_e", "element", "gamma", "controller"):
        spec = TABLE[name]
        print(f"{name:>10}: {spec.describe()} | flag {spec.flags[0]}, live {spec.live}")
    print(f"live parameters: {', '.join(live_params())}")

    cfg = apply_params(SessionConfig(), {"k_e": 2500, "element": "damping", "b_e": 5,
                                         "plant": "able", "delay": 1})  # fmt: skip
    p = params_of(cfg)
    print(f"configured: k_e {p['k_e']:g} N/m, b_e {p['b_e']:g} Ns/m, plant {p['plant']}, "
          f"fields changed from the profile {p['plant_set']}")  # fmt: skip

    for bad in ({"k_e": -1}, {"element": "foam"}, {"K_d": [1, 2, 3]}, {"delay": 1000}):
        try:
            apply_params(cfg, bad)
        except ParamError as exc:
            print(f"refused {bad}: {exc}")

    session = Session(apply_params(SessionConfig(scenario="wall"), {"t_f": 1.0}))
    session.run(1.0)
    session.apply(parse_command("set_params", {"k_e": 4000.0, "gamma": math.inf}))
    session.run(0.5)
    print(f"after a live change at t = 1 s: k_e {session.cfg.env.k_e:g} N/m, gamma "
          f"{session.cfg.vdc.gamma}, t = {session.trace['t'][-1]:.3f} s")  # fmt: skip


if __name__ == "__main__":
    main()
