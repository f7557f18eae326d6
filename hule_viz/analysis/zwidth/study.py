"""Parameter studies: Z-width sweeps over a grid of session and plant settings.

A study file (TOML or JSON) names the element(s), their values, fixed settings and the grid::

    name = "device realism, one factor at a time"
    elements = ["damping", "mass"]       # or element = "mass"
    values = "0:60:20"                   # 'paper', START:STOP:STEP, a list, or per element:
                                         # [values] damping = [0, 30] mass = "paper"
    design = "one-factor"                # or "full" (every combination, the default)
    [base]                               # fixed settings (optional)
    t_f = 2.0
    [grid]                               # the factors: non-empty lists
    plant = ["ideal", "able"]
    delay = [0, 1, 2]
    "plant.tau_a" = [0.0, 3e-4]          # a plant field (hule-viz plant --json lists them)
    [search]                             # optional: rel_tol, coarse, energy, eps_fraction,
    rel_tol = 0.05                       # eps_min, k_start, criteria, checks

Settings are the names of the parameter table (:data:`hule_viz.params.TABLE`: K_d, B_d,
gamma, t_f, t_reg, controller, model, plant, delay, counts_per_rev, ...) and ``plant.<field>``;
the ones a sweep sets itself (k_e, element, b_e, m_d, z_e, tdpa_alpha_max, scenario) are
refused. Every point is validated before the first trial: an unknown field, an empty grid or a
value out of range is a :class:`ParamError` naming the field (``grid.delay``). Each point is
one cached :func:`.sweep.run_zwidth_session` per element; the study writes one tidy CSV (one
row per point, element and value) and a figure.
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hule_viz.config import SessionConfig, apply_params
from hule_viz.errors import ParamError
from hule_viz.params import TABLE
from hule_viz.plant_config import plant_fields

from .settings import ELEMENT_PARAM, ZwidthSettings, parse_values
from .trial import PER_TRIAL

__all__ = ["Study", "load_study", "parse_study", "run_study", "write_study"]

log = logging.getLogger(__name__)

_KEYS = ("name", "element", "elements", "values", "design", "base", "grid", "search")
_SEARCH = (
    "rel_tol", "coarse", "energy", "eps_fraction", "eps_min", "k_start", "criteria", "checks",
)  # fmt: skip
_REFUSED = (*PER_TRIAL, "scenario", "plant_set")


@dataclass
class Study:
    """A parsed, validated study: its points (settings by name) and what each sweeps."""

    name: str
    elements: list[str]
    values: dict[str, list[float]]
    factors: list[str]
    """The grid's field names, in file order."""
    points: list[dict[str, Any]]
    """Per point: {field: value} of the factors."""
    base: dict[str, Any] = field(default_factory=dict)
    search: ZwidthSettings = field(default_factory=ZwidthSettings)
    checks: int = 0
    """Interval checks per element and point (0: none)."""

    def config(self, point: Mapping[str, Any]) -> SessionConfig:
        """The SessionConfig of a point (the base settings, then the point's)."""
        return apply_params(apply_params(SessionConfig(), _as_params(self.base)), _as_params(point))


def _as_params(values: Mapping[str, Any]) -> dict[str, Any]:
    """Study names -> :func:`hule_viz.config.apply_params` names (``plant.x`` -> plant_set)."""
    out: dict[str, Any] = {}
    plant_set: dict[str, Any] = {}
    for name, value in values.items():
        if name.startswith("plant."):
            plant_set[name.removeprefix("plant.")] = value
        else:
            out[name] = value
    if plant_set:
        out["plant_set"] = plant_set
    return out


def _check_field(where: str, name: str) -> None:
    if name.startswith("plant."):
        fields = plant_fields()
        if name.removeprefix("plant.") not in fields:
            raise ParamError(f"{where}.{name}", f"unknown plant field; valid: {', '.join(fields)}")
        return
    if name in _REFUSED:
        raise ParamError(f"{where}.{name}", "set by the Z-width sweep itself; not a study field")
    spec = TABLE.get(name)
    if spec is None or not spec.path:
        valid = [n for n, s in TABLE.items() if s.path and n not in _REFUSED]
        raise ParamError(
            f"{where}.{name}", f"unknown field; valid: {', '.join(valid)}, plant.<field>"
        )


def _check_value(where: str, name: str, value: Any) -> None:
    try:
        apply_params(SessionConfig(), _as_params({name: value}))
    except ParamError as exc:
        raise ParamError(f"{where}.{name}", f"{value!r}: {exc.message}") from None


def _values(raw: Any, element: str) -> list[float]:
    if isinstance(raw, list):
        if not raw:
            raise ParamError("values", f"empty list for {element}")
        return parse_values(",".join(str(float(v)) for v in raw), element)
    if raw is None or isinstance(raw, str):
        return parse_values(raw, element)
    raise ParamError("values", f"'paper', START:STOP:STEP or a list; got {raw!r}")


def parse_study(data: Mapping[str, Any], name: str = "study") -> Study:
    """A validated :class:`Study` from the file's parsed content.

    Raises:
        ParamError: an unknown key or field, an empty grid or factor, a value out of range
            (named as in the file: ``grid.<field>``, ``base.<field>``, ``search.<key>``).
    """
    if not isinstance(data, Mapping):
        raise ParamError("study", "must be a table (TOML) or an object (JSON)")
    for key in data:
        if key not in _KEYS:
            raise ParamError(str(key), f"unknown study key; valid: {', '.join(_KEYS)}")
    if "element" in data and "elements" in data:
        raise ParamError("elements", "give element or elements, not both")
    els = data.get("elements", [data.get("element", "mass")])
    els = [els] if isinstance(els, str) else list(els)
    if not els:
        raise ParamError("elements", "empty list")
    for el in els:
        if el not in ELEMENT_PARAM:
            raise ParamError("elements", f"{el!r}: must be one of {', '.join(ELEMENT_PARAM)}")
    raw_values = data.get("values", "paper")
    if isinstance(raw_values, Mapping):
        for el in raw_values:
            if el not in els:
                raise ParamError(f"values.{el}", f"not an element of the study ({', '.join(els)})")
        values = {el: _values(raw_values.get(el, "paper"), el) for el in els}
    else:
        values = {el: _values(raw_values, el) for el in els}
    design = data.get("design", "full")
    if design not in ("full", "one-factor"):
        raise ParamError("design", f"must be full or one-factor; got {design!r}")
    base = dict(data.get("base", {}))
    for k, v in base.items():
        _check_field("base", k)
        _check_value("base", k, v)
    grid = data.get("grid")
    if not isinstance(grid, Mapping) or not grid:
        raise ParamError("grid", "needs at least one factor: [grid] field = [values, ...]")
    factors = list(grid)
    for k in factors:
        _check_field("grid", k)
        vs = grid[k]
        if not isinstance(vs, list):
            raise ParamError(f"grid.{k}", f"must be a list of values; got {vs!r}")
        if not vs:
            raise ParamError(f"grid.{k}", "empty list of values")
        for v in vs:
            _check_value("grid", k, v)
    if design == "full":
        points = [dict(zip(factors, combo, strict=True))
                  for combo in itertools.product(*(grid[k] for k in factors))]  # fmt: skip
    else:  # each factor alone, the others left at the base settings
        points = [{k: v} for k in factors for v in grid[k]]
    search, checks = _search(data.get("search", {}))
    study = Study(str(data.get("name", name)), els, values, factors, points, base, search, checks)
    for p in points:  # combinations can be invalid together (e.g. a profile and its fields)
        try:
            study.config(p)
        except ParamError as exc:
            raise ParamError(f"grid.{exc.name}", f"at {p}: {exc.message}") from None
    return study


def _search(raw: Mapping[str, Any]) -> tuple[ZwidthSettings, int]:
    for k in raw:
        if k not in _SEARCH:
            raise ParamError(f"search.{k}", f"unknown; valid: {', '.join(_SEARCH)}")
    kw = {k: v for k, v in raw.items() if k != "checks"}
    if "criteria" in kw:
        kw["criteria"] = tuple(kw["criteria"])
    for k in ("rel_tol", "coarse", "eps_fraction", "eps_min", "k_start"):
        if k in kw and (not isinstance(kw[k], (int, float)) or not math.isfinite(kw[k])):
            raise ParamError(f"search.{k}", f"must be a finite number; got {kw[k]!r}")
    s = ZwidthSettings(**kw)
    try:
        s.resolved().validate()
    except ParamError as exc:
        raise ParamError(f"search.{exc.name}", exc.message) from None
    checks = raw.get("checks", 0)
    if not isinstance(checks, int) or not 0 <= checks <= 20:
        raise ParamError("search.checks", f"an integer in [0, 20]; got {checks!r}")
    return s, checks


def load_study(path: Path | str) -> Study:
    """:func:`parse_study` of a ``.toml`` or ``.json`` file.

    Raises:
        ParamError: an unreadable file (named ``study``) or a bad study.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        data = tomllib.loads(text) if p.suffix.lower() == ".toml" else json.loads(text)
    except (OSError, ValueError) as exc:  # TOMLDecodeError and JSONDecodeError are ValueErrors
        raise ParamError("study", f"cannot read {p}: {exc}") from None
    return parse_study(data, name=p.stem)


def run_study(
    study: Study,
    *,
    progress: Callable[[int, int], None] | None = None,
    **kwargs: Any,
) -> list[dict[str, Any]]:
    """Every point's sweep (cached per point and element); returns the tidy rows.

    progress: called with (sweeps done, sweeps in all); kwargs: those of
    :func:`.sweep.run_zwidth` (workers, executor, use_cache, cache_dir, ...).
    """
    from .sweep import run_zwidth_session

    rows: list[dict[str, Any]] = []
    total = len(study.points) * len(study.elements)
    done = 0
    for i, point in enumerate(study.points):
        cfg = study.config(point)
        for el in study.elements:
            r = run_zwidth_session(
                cfg, el, study.values[el], settings=study.search,
                interval_points=study.checks, **kwargs,
            )  # fmt: skip
            log.info("study point %d %s %s: %s cache, %d trials", i, point, el, r["cache"],
                     r["trials"])  # fmt: skip
            for p in r["points"]:
                rows.append({
                    "point": i, **{f: _show(point.get(f, "")) for f in study.factors},
                    "element": el, "param": r["param"], "unit": r["unit"], "value": p["value"],
                    "k_max": p["k_max"], "k_max_stable": p["k_max_stable"],
                    "trials": p["trials"], "cache": r["cache"],
                })  # fmt: skip
            done += 1
            if progress is not None:
                progress(done, total)
    return rows


def _show(v: Any) -> Any:
    return ",".join(f"{x:g}" for x in v) if isinstance(v, list) else v


def write_study(study: Study, rows: list[dict[str, Any]], out_dir: Path) -> dict[str, str]:
    """``<name>.csv`` (tidy: one row per point, element and value) and ``<name>.png``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in study.name) or "study"
    csv_path, png_path = out_dir / f"{stem}.csv", out_dir / f"{stem}.png"
    cols = ["point", *study.factors, "element", "param", "unit", "value", "k_max",
            "k_max_stable", "trials", "cache"]  # fmt: skip
    tmp = csv_path.with_suffix(".csv.partial")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    tmp.replace(csv_path)
    _plot(study, rows, png_path)
    return {"csv": str(csv_path), "png": str(png_path)}


def _plot(study: Study, rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(study.elements)
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4.2), squeeze=False)
    for ax, el in zip(axes[0], study.elements, strict=True):
        param, unit = ELEMENT_PARAM[el]
        for i, point in enumerate(study.points):
            pts = [r for r in rows if r["point"] == i and r["element"] == el]
            label = ", ".join(f"{k}={_show(v)}" for k, v in point.items())
            ax.plot([r["value"] for r in pts], [r["k_max"] or 0.0 for r in pts], "o-",
                    ms=3, label=label)  # fmt: skip
        ax.set_xlabel(f"{param} [{unit}]")
        ax.set_ylabel("k_max passive [N/m]")
        ax.set_yscale("symlog", linthresh=100.0)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{study.name}: {el}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
