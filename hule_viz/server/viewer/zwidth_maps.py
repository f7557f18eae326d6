"""Which Z-width map belongs to the live session: the one keyed by its model, plant and settings.

A map is a cached ``hule-viz zwidth`` result (:mod:`hule_viz.analysis.zwidth.cache`), keyed by
every parameter that affects it. The page looks a map up under exactly the key its **Compute**
button would store (:func:`map_settings`: the session's configuration, the map's criterion, the
energy the page's light judges), so the tab only ever draws the map of the settings the session
runs; with none, it says so (:func:`no_map_text`) and never quotes another one. The per-trial
wall fields (k_e, the element and its value, the wall position) and the scenario are not part of
a map's identity (the trial sets them), so moving k_e does not lose the map.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from dataclasses import dataclass
from typing import Any

from hule_viz.analysis import zwidth
from hule_viz.config import SessionConfig
from hule_viz.server.viewer.zwidth_plot import Band, Curve

__all__ = [
    "PAGE_COARSE",
    "MapTarget",
    "MapView",
    "band_of_result",
    "bracket_of",
    "curve_of_result",
    "find_map",
    "has_energy_setting",
    "map_settings",
    "map_text",
    "no_map_text",
    "scenario_note",
    "target_of",
]

log = logging.getLogger(__name__)

TRIAL_FIELDS = ("k_e", "element", "b_e", "m_d", "tdpa_alpha_max", "z_e", "scenario")
"""Live parameters the Z-width trial sets itself: not part of which map belongs to a session."""

ENERGY_TEXT = {
    "measured": "the measured energy E_meas",
    "port": "the port energy E_c",
}

PAGE_COARSE = 0.10
"""The page computes its maps coarse to fine: every value's bracket first to hi/lo - 1 <= 10 %
(drawn as a band at once), then each refined to the search's 2 %."""


def curve_of_result(data: Any, element: str, model: str) -> Curve | None:
    """The (value, k_max [N/m]) points of a ``hule-viz zwidth --json`` result of ``element`` on
    ``model``, sorted (None: another element or model, or no finite point)."""
    if not isinstance(data, dict) or data.get("element") != element:
        return None
    if data.get("model", model) != model:
        return None
    pts = []
    for p in data.get("points", []):
        try:
            value, k_max = float(p["value"]), float(p["k_max"])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(value) and math.isfinite(k_max):
            pts.append((value, k_max))
    return sorted(pts) or None


def bracket_of(point: Any) -> tuple[float, float, float] | None:
    """(value, lo, hi) [N/m] of one point of a ``hule-viz zwidth --json`` result: its k_max and
    the bracket's top (hi = lo where no k_e above was verified not passive: a capped search);
    None for a point without a finite k_max."""
    try:
        value, lo = float(point["value"]), float(point["k_max"])
        hi = (point.get("k_max_bracket") or [None, None])[1]
        hi = lo if hi is None else float(hi)
    except (KeyError, TypeError, ValueError):
        return None
    if not (math.isfinite(value) and math.isfinite(lo) and math.isfinite(hi)):
        return None
    return value, lo, max(lo, hi)


def band_of_result(data: Any) -> Band:
    """Each point's :func:`bracket_of` of a ``hule-viz zwidth --json`` result, sorted."""
    points = data.get("points", []) if isinstance(data, dict) else []
    return sorted(b for b in map(bracket_of, points) if b is not None)


def has_energy_setting() -> bool:
    """True when the sweep settings can judge another energy than the port's (``energy``)."""
    return "energy" in {f.name for f in dataclasses.fields(zwidth.ZwidthSettings)}


@dataclass(frozen=True)
class MapTarget:
    """The map a session needs: what identifies it, and what the page says about it.

    ``ident``: a hashable identity (model, element, energy, plant, the non-trial parameters);
    ``element``, ``model``, ``energy`` ("port" or "measured": the criterion's energy),
    ``session_model`` (the session's own model), ``plant``, ``plant_set``, ``controller``,
    ``t_f`` [s], ``scenario`` (the session's, for the text).
    """

    ident: tuple[Any, ...]
    element: str
    model: str
    energy: str
    session_model: str
    plant: str
    plant_set: dict[str, Any]
    controller: str
    t_f: float
    scenario: str

    def describe(self) -> str:
        """What the map is of, for the page: model, plant, controller, t_f, energy."""
        extra = ", ".join(
            f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
            for k, v in sorted(self.plant_set.items())
        )
        plant = f"the {self.plant} plant" + (f" with {extra}" if extra else "")
        if self.model != self.session_model:
            return (
                f"the {self.model} model's standard trial (this tab's model; the session runs "
                f"{self.session_model}), passivity judged on {ENERGY_TEXT[self.energy]}"
            )
        # the paddle's trials render the wall alone (its own controller, not the session's)
        ctrl = "" if self.model == "paddle" else f", controller {self.controller}"
        return (
            f"{self.model} on {plant}{ctrl}, t_f = {self.t_f:g} s, "
            f"passivity judged on {ENERGY_TEXT[self.energy]}"
        )


@dataclass(frozen=True)
class MapView:
    """A map found for a :class:`MapTarget`: its curve [(element value, k_max [N/m])] sorted,
    where it came from ("shipped", "cache", "computed", "computing"), each value's bracket
    (``band``; None: k_max alone is known) and, while it is coarser than the search's final
    resolution, that resolution [-] (``coarse``, e.g. 0.1)."""

    curve: Curve
    source: str
    band: Band | None = None
    coarse: float | None = None

    def bands(self) -> Band:
        """[(value, lo, hi) [N/m]]: the brackets, or k_max as a band of no width."""
        return self.band if self.band else [(v, k, k) for v, k in self.curve]


def target_of(
    st: dict[str, Any], energy: str, values: list[float], model: str | None = None
) -> MapTarget:
    """The map status ``st`` (the runtime's published state) needs, judged on ``energy`` over
    the element ``values``; ``model``: the tab's own model (None: the session's)."""
    params = dict(st["params"])
    session_model = str(st.get("model", "hule7"))
    target_model = model or session_model
    if not has_energy_setting():
        energy = "port"  # the sweep judges the port energy only
    rest = {k: v for k, v in params.items() if k not in TRIAL_FIELDS}
    plant_set = dict(st.get("plant_set") or {})
    plant = str(st.get("plant", "ideal"))
    ident = (
        target_model,
        str(params["element"]),
        energy,
        json.dumps(
            {"model": session_model, "plant": plant, "plant_set": plant_set, "params": rest,
             "values": [float(v) for v in values]},
            sort_keys=True, default=str,
        ),
    )  # fmt: skip
    return MapTarget(
        ident=ident,
        element=str(params["element"]),
        model=target_model,
        energy=energy,
        session_model=session_model,
        plant=plant,
        plant_set=plant_set,
        controller=str(params.get("controller", st.get("controller", ""))),
        t_f=float(params.get("t_f", 5.0)),
        scenario=str(params.get("scenario", st.get("scenario", "wall"))),
    )


def map_settings(target: MapTarget, cfg: SessionConfig | None) -> zwidth.ZwidthSettings:
    """The sweep settings of ``target``'s map: the criterion the map draws
    (:data:`~hule_viz.analysis.zwidth.MAP_CRITERIA`), its energy, coarse to fine
    (:data:`PAGE_COARSE`), and ``cfg``'s settings (the session's configuration; None or another
    model: that model's standard trial)."""
    base = zwidth.ZwidthSettings(criteria=zwidth.MAP_CRITERIA, coarse=PAGE_COARSE)
    if has_energy_setting():
        base = dataclasses.replace(base, energy=target.energy)  # type: ignore[call-arg]
    if cfg is None or cfg.model != target.model:
        return dataclasses.replace(
            base, model=target.model, controller=zwidth.default_controller(target.model)
        )
    return zwidth.settings_for_session(cfg, base)


def find_map(target: MapTarget, values: list[float], cfg: SessionConfig | None) -> MapView | None:
    """The cached map of ``target`` over ``values`` under the key the Compute button stores
    (:func:`map_settings`), or a sweep of both criteria of the same settings (which holds the
    map's points); None when there is none. Reads files and hashes the code: not in the
    viewer thread."""
    s = map_settings(target, cfg)
    s = dataclasses.replace(s, controller=s.controller or zwidth.default_controller(s.model))
    s = s.resolved().validate()
    both = dataclasses.replace(s, criteria=zwidth.CRITERIA, coarse=0.0)  # the CLI's sweep
    for settings in (s, both):
        key = zwidth.params_key(settings, target.element, values)
        hit = zwidth.cache_load(key)
        if hit is None:
            continue
        pts = sorted(
            (float(p["value"]), float(p["k_max"]))
            for p in hit.get("points", [])
            if p.get("k_max") is not None
        )
        if pts:
            # the writable cache is read first: a hit without a file there is the package's
            source = "cache" if zwidth.cache_path(key).is_file() else "shipped"
            return MapView(pts, source, band_of_result(hit) or None)
    return None


def no_map_text(target: MapTarget) -> str:
    """What the tab says when no map matches ``target``: which settings lack one, and how to
    get it (never another settings' map)."""
    return (
        f"**No Z-width map for these settings** ({target.describe()}): none is shipped or "
        "cached for them, and a map of other settings would not say where this wall stands. "
        "Press **Compute this Z-width map** to map them." + scenario_note(target)
    )


def scenario_note(target: MapTarget) -> str:
    """A note when the session runs another scenario than the map's wall approach."""
    if target.scenario == "wall":
        return ""
    return f" The map is of the wall-approach trial; the session now runs '{target.scenario}'."


def map_text(
    target: MapTarget,
    view: MapView,
    params: dict[str, Any],
    at: tuple[float, float, bool],
    light: str,
) -> str:
    """The tab's sentence for ``view``, the map of ``target``: what it is of, k_max [N/m] at
    the element's value (``at``: the bracket's lo and hi there and whether the value is inside
    the map's range; while the map is coarse, the band lo..hi) and, for the session's own
    model, where its k_e stands; ``light`` the light's state."""
    name, _unit = zwidth.ELEMENT_PARAM[target.element]
    value, k_e = float(params[name]), float(params["k_e"])
    k_at, k_hi, inside_range = at
    beyond = "" if inside_range else " (beyond the computed range)"
    head = f"**Z-width map of {target.describe()}** ({view.source}). "
    if view.coarse:
        line = (
            f"At {name} = {value:g}{beyond}, k_max is between {k_at:.0f} and {k_hi:.0f} N/m "
            f"(every value within {100.0 * view.coarse:g} %"
            + (" so far; refining)" if view.source == "computing" else "; not refined further)")
        )
    else:
        line = f"At {name} = {value:g}{beyond}, k_max is about {k_at:.0f} N/m"
    if target.model != target.session_model:
        return head + line + "; it is not this session's model: no verdict on your setting."
    energy = "E_meas" if target.energy == "measured" else "E_c"
    if k_e <= k_at:
        verdict = "inside (expect passive)"
    elif view.coarse and k_e <= k_hi:
        verdict = "in the band (passive or not is not decided at this resolution yet)"
    else:
        verdict = f"outside (expect {energy} below -eps: the wall generates energy)"
    text = head + f"{line}; your k_e = {k_e:.0f} N/m is **{verdict}**."
    if k_e <= k_at and light in ("active", "cut"):
        text += (
            " The light says otherwise: the live run is not exactly the map's trial (the "
            "person's pull, a change made in contact, or a setting at the map's edge)."
        )
    return text + scenario_note(target)
