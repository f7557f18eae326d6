"""A sweep's result: the ``hule-viz zwidth --json`` object, its table, CSV, JSON and figure.

The object (per element): the points (value, k_max and its bracket, k_max_stable and its
bracket, trials; on the paddle the closed forms of :mod:`hule_viz.analysis.paddle` beside each
point), the passivity tolerance rule, the resolution, the critical value (where k_max falls to
0, the paper's Fig. 4a reading), the interval checks, trial counts and times, the settings.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hule_viz.config import SessionConfig
from hule_viz.jsonable import to_json

from .settings import CRITERIA, ELEMENT_PARAM, ZwidthSettings

if TYPE_CHECKING:
    from .search import Searcher

__all__ = [
    "closed_forms",
    "critical_value",
    "format_result",
    "result_dict",
    "settings_echo",
    "write_csv",
    "write_outputs",
]


def closed_forms(element: str, value: float, s: ZwidthSettings | None = None) -> dict[str, Any]:
    """The paddle's closed-form limits [N/m] at damping ``value`` [Ns/m] (None for the mass),
    with the sample period T and the delay d of the settings' plant (default: the defaults)."""
    from hule_viz.analysis.paddle.wall_trial import closed_forms_for

    from .trial import session_config

    plant = session_config(s).plant if s is not None else SessionConfig().plant
    return closed_forms_for(element, value, plant)


def result_dict(
    s: ZwidthSettings,
    element: str,
    values: list[float],
    points: list[dict[str, Any]],
    interval: list[dict[str, Any]],
    searchers: list[Searcher],
    wall: float,
) -> dict[str, Any]:
    """The ``--json`` object of one element's sweep (``wall``: its wall time [s])."""
    param, unit = ELEMENT_PARAM[element]
    crit, source = critical_value(values, points)
    trial_time = [r.wall_time_s for x in searchers for r in x.trials.values()]
    trial_cpu = [r.extra.get("cpu_s", math.nan) for x in searchers for r in x.trials.values()]
    return {
        "element": element,
        "model": s.model,
        "controller": s.controller,
        "t_f": s.t_f,
        "param": param,
        "unit": unit,
        "points": points,
        "eps": {"fraction": s.eps_fraction, "min_J": s.eps_min,
                "rule": "eps = max(min_J, fraction x peak stored spring energy) [J]"},
        "resolution": s.rel_tol,
        "critical_value": crit,
        "critical_source": source,
        "interval_checks": interval,
        "trials": sum(len(x.trials) for x in searchers),
        "trial_time_s": float(np.mean(trial_time)) if trial_time else 0.0,
        "trial_cpu_s": float(np.mean(trial_cpu)) if trial_cpu else 0.0,
        "wall_time_s": wall,
        "settings": settings_echo(s),
    }  # fmt: skip


def settings_echo(s: ZwidthSettings) -> dict[str, Any]:
    """The settings as the result states them: the search settings and, under ``session``,
    every parameter of the trial's configuration by its table name (K_d, B_d, gamma, plant,
    plant_set, delay, ...; :func:`hule_viz.config.params_of`); on the paddle only those its
    trial uses (:data:`PADDLE_SESSION`)."""
    from hule_viz.config import params_of

    from .trial import PER_TRIAL, session_config

    out = dataclasses.asdict(s)
    params = params_of(session_config(s))
    keep = PADDLE_SESSION if s.model == "paddle" else params
    out["session"] = {
        k: v for k, v in params.items() if k in keep and k not in (*PER_TRIAL, "scenario")
    }
    return out


PADDLE_SESSION = ("model", "plant", "plant_set", "delay", "counts_per_rev")
"""The session parameters a paddle trial runs with (its bounce and push take no controller
gains, no trajectory and no hand): the only ones its settings echo."""


def critical_value(values: list[float], points: list[dict[str, Any]]) -> tuple[float, str]:
    """The element value at which the rendered k_max falls to 0 (the paper's critical value).

    The first value after a non-zero k_max where k_max is 0 again; if the grid never gets
    there, its largest value (and the source says so).
    """
    seen = False
    for v, p in zip(values, points, strict=True):
        if (p["k_max"] or 0.0) > 0:
            seen = True
        elif seen and v > 0:
            return v, "first value with k_max = 0"
    return (max(values) if values else 1.0), "largest value of the grid (k_max > 0 throughout)"


def write_outputs(result: dict[str, Any], out_dir: Path) -> dict[str, str]:
    """JSON, CSV and PNG of one sweep into ``out_dir``; returns the paths written."""
    from hule_viz.analysis.plots import plot_zwidth

    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"zwidth_{result['model']}_{result['element']}"
    paths = {"json": out_dir / f"{stem}.json", "csv": out_dir / f"{stem}.csv",
             "png": out_dir / f"{stem}.png"}  # fmt: skip
    tmp = paths["json"].with_suffix(".json.partial")
    tmp.write_text(json.dumps(to_json(result), indent=1))
    tmp.replace(paths["json"])
    write_csv(result, paths["csv"])
    plot_zwidth({result["element"]: result}, paths["png"])
    return {k: str(v) for k, v in paths.items()}


def write_csv(result: dict[str, Any], path: Path) -> None:
    """One row per value: k_max and its bracket, both criteria, trials (closed forms)."""
    param, unit = result["param"], result["unit"]
    cols = [f"{param} [{unit}]", "k_max [N/m]", "k_max_bad [N/m]", "k_max_stable [N/m]",
            "k_max_stable_bad [N/m]", "trials"]  # fmt: skip
    paddle = result["model"] == "paddle"
    if paddle:
        cols += ["k_stability [N/m]", "k_passivity [N/m]"]
    tmp = path.with_suffix(".csv.partial")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for p in result["points"]:
            row = [p["value"], p["k_max"], p["k_max_bracket"][1], p["k_max_stable"],
                   p["k_max_stable_bracket"][1], p["trials"]]  # fmt: skip
            if paddle:
                row += [p.get("k_stability"), p.get("k_passivity")]
            w.writerow(["" if v is None else v for v in row])
    tmp.replace(path)


def format_result(result: dict[str, Any]) -> str:
    """The terminal table of one sweep."""
    param, unit = result["param"], result["unit"]
    paddle = result["model"] == "paddle"
    head = (
        f"Z-width, {result['model']} / {result['controller']}, element {result['element']}, "
        f"t_f {result['t_f']:g} s, eps = max({result['eps']['min_J']:g} J, "
        f"{result['eps']['fraction']:g} x peak spring energy), resolution "
        f"{100 * result['resolution']:g} %"
    )
    cols = f"{param + ' [' + unit + ']':>14} {'k_max [N/m]':>12} {'k_max_stable':>13}"
    if paddle:
        cols += f" {'k_passivity':>12} {'k_stability':>12}"
    lines = [head, cols]
    for p in result["points"]:
        line = f"{p['value']:>14g} {_g(p['k_max']):>12} {_g(p['k_max_stable']):>13}"
        if paddle:
            kp, ks = p.get("k_passivity"), p.get("k_stability")
            line += f" {_g(kp):>12} {_g(ks):>12}"
        lines.append(line)
    for c in result.get("interval_checks", []):
        for crit in CRITERIA:
            v = c.get(crit)
            if v is not None and not v["is_interval"]:
                lines.append(f"  NOT an interval ({crit}) at {param} = {c['value']:g}: "
                             f"k_e {v['violations']}")  # fmt: skip
    if result.get("interval_checks"):
        lines.append(
            f"  interval checks at {param} = "
            f"{', '.join(format(c['value'], 'g') for c in result['interval_checks'])}"
        )
    cpu = result.get("trial_cpu_s")
    sweep = result.get("physical_trials")
    lines.append(f"  {result['trials']} trials"
                 + (f" ({sweep} physical trials in the sweep)" if sweep else "")
                 + f", {result['wall_time_s']:.1f} s wall"
                 + (f", {cpu:.3f} s CPU per trial" if cpu else "")
                 + f" ({result.get('cache', 'miss')} cache)")  # fmt: skip
    return "\n".join(lines)


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.5g}"
