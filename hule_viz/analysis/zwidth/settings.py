"""What a Z-width sweep is asked: the element grids, the search settings, the value lists.

The paper's grids (Sec. VI-A, Fig. 4a): virtual damping b_e = 0..60 Ns/m (step 5) and varying
virtual mass m_d = 0..1.68 kg (step 0.14). :class:`ZwidthSettings` holds everything besides the
element and its values that a sweep's result depends on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from hule_viz.config import EnvConfig
from hule_viz.errors import ParamError

__all__ = [
    "CRITERIA",
    "ELEMENT_PARAM",
    "ENERGIES",
    "K_CAP",
    "MAP_CRITERIA",
    "PAPER_VALUES",
    "SEARCH_VERSION",
    "ZwidthSettings",
    "default_controller",
    "parse_values",
]

PAPER_VALUES: dict[str, list[float]] = {
    "damping": [round(5.0 * i, 10) for i in range(13)],  # b_e [Ns/m]
    "mass": [round(0.14 * i, 10) for i in range(13)],  # m_d [kg]
    "tdpa": [round(5.0 * i, 10) for i in range(13)],  # alpha_max [Ns/m]
}
"""The paper's grids (Sec. VI-A): b_e 0..60 Ns/m step 5, m_d 0..1.68 kg step 0.14. For TDPA
(not in the paper) the value is the passivity controller's damping saturation alpha_max."""

ELEMENT_PARAM: dict[str, tuple[str, str]] = {
    "damping": ("b_e", "Ns/m"),
    "mass": ("m_d", "kg"),
    "tdpa": ("tdpa_alpha_max", "Ns/m"),
}
"""The EnvConfig field each element's value sets, and its unit."""

K_CAP = 1e5
"""Largest k_e searched [N/m] (the upper end of the k_e parameter range)."""

SEARCH_VERSION = 5
"""Version of the search (bracketing, bisection, prediction), part of the cache key: bump it
when a change to :mod:`.search` or :mod:`.scheduler` changes which k_e are tried."""

ENERGIES = ("port", "measured")
"""The energies a passivity criterion can judge (:attr:`ZwidthSettings.energy`)."""

CRITERIA = ("passive", "stable")
"""The two verdicts a trial can give (E_c test, eq. 27; settled contact)."""

MAP_CRITERIA: tuple[str, ...] = ("passive",)
"""What the web page's map searches: it draws k_max (the E_c test, eq. 27) alone. Its k_max has
the guarantee of a sweep of both criteria (a bracket hi/lo - 1 <= rel_tol around the same
boundary), whose cached result also serves the map (:func:`.sweep.run_zwidth_many`); in a sweep
of both every trial narrows both brackets, so the k_e tried differ."""


def default_controller(model: str = "hule7") -> str:
    """The paper's ``vdc`` when it is available, else ``impedance`` (``render`` on the paddle)."""
    if model == "paddle":
        return "render"
    from hule_viz.control import available_controllers

    return "vdc" if "vdc" in available_controllers() else "impedance"


@dataclass(frozen=True, kw_only=True)
class ZwidthSettings:
    """Everything besides the element and its values that a sweep's result depends on."""

    model: str = "hule7"
    controller: str = ""
    """Controller name; empty = :func:`default_controller`."""
    t_f: float = 5.0
    """Approach duration [s]."""
    eps_fraction: float = -1.0
    """Passivity tolerance as a fraction of the peak stored spring energy [-]; < 0 = default
    (the session default 0.02 on hule7; 0.005 on the paddle, where the bounce stores ~1 mJ)."""
    eps_min: float = EnvConfig().eps_min
    """Floor of the passivity tolerance [J]."""
    energy: str = "port"
    """Which energy the passivity criterion judges (eq. 27): ``port`` (E_c, the true handle
    motion) or ``measured`` (E_meas, the measured penetration and the commanded force: what the
    device's own passivity observer sees). A trial with a safety cut fails it either way."""
    rel_tol: float = 0.02
    """Bisection resolution: k_bad / k_ok - 1 <= rel_tol [-] (``--resolution``)."""
    coarse: float = 0.0
    """Coarse-to-fine: every value is first searched to this resolution [-], then each is
    refined to ``rel_tol`` (0: straight to ``rel_tol``)."""
    k_start: float = 1000.0
    """First k_e tried for every value [N/m]."""
    k_floor: float = 10.0
    """Below this k_e [N/m] a value is reported as k_max = 0."""
    snapshot: bool = True
    """Start every trial from a saved pre-contact session (hule7)."""
    criteria: tuple[str, ...] = ("passive", "stable")
    """Which k_max to search: ``passive`` (E_c test) and/or ``stable``."""
    early_stop: bool = True
    """Stop a trial as soon as the verdicts it serves are decided (:func:`.trial.decided_early`;
    exact: the same verdicts as the full run, so not part of the cache key)."""
    session: dict[str, Any] | None = None
    """The trial's base configuration (``SessionConfig.to_dict()``: K_d, B_d, gamma, delay,
    plant profile and fields, ...); None = the defaults. The fields above take precedence
    (model, controller, t_f, eps), the scenario is the wall, and the wall's k_e, element and
    element values are set per trial (:func:`.trial.session_config`)."""

    @classmethod
    def from_data(cls, sd: dict[str, Any]) -> ZwidthSettings:
        """The settings of their plain data (``dataclasses.asdict``, sent to a worker process
        or a cluster node; JSON turns the ``criteria`` tuple into a list)."""
        sd = dict(sd)
        if isinstance(sd.get("criteria"), list):
            sd["criteria"] = tuple(sd["criteria"])
        return cls(**sd)

    def resolved(self) -> ZwidthSettings:
        """Defaults filled in (controller, eps_fraction)."""
        ctrl = self.controller or default_controller(self.model)
        eps = self.eps_fraction
        if eps < 0:
            eps = 0.005 if self.model == "paddle" else EnvConfig().eps_fraction
        return dataclasses.replace(self, controller=ctrl, eps_fraction=eps)

    def validate(self) -> ZwidthSettings:
        """Check the ranges; raises :class:`ParamError` naming the bad field."""
        if self.model not in ("hule7", "paddle"):
            raise ParamError("model", f"must be one of hule7, paddle; got {self.model!r}")
        if not (0.2 <= self.t_f <= 120.0):
            raise ParamError("t_f", f"{self.t_f:g} s out of range [0.2, 120]")
        if self.energy not in ENERGIES:
            raise ParamError("energy", f"must be one of {', '.join(ENERGIES)}; got {self.energy!r}")
        if not (0.001 <= self.rel_tol <= 0.5):
            raise ParamError("rel_tol", f"{self.rel_tol:g} out of range [0.001, 0.5]")
        if self.coarse != 0.0 and not (self.rel_tol < self.coarse <= 0.5):
            raise ParamError(
                "coarse", f"{self.coarse:g} must be 0 or in ({self.rel_tol:g}, 0.5] (rel_tol, 0.5]"
            )
        if not (self.k_floor < self.k_start <= K_CAP):
            raise ParamError("k_start", f"must be in ({self.k_floor:g}, {K_CAP:g}] N/m")
        if not self.criteria or not set(self.criteria) <= set(CRITERIA):
            raise ParamError("criteria", "a non-empty subset of passive, stable")
        return self


def parse_values(text: str | None, element: str) -> list[float]:
    """``paper`` (or None) -> the paper's grid; ``START:STOP:STEP`` (STOP included) or ``a,b,c``."""
    if text is None or text == "paper":
        return list(PAPER_VALUES[element])
    try:
        if ":" in text:
            a, b, c = (float(x) for x in text.split(":"))
            if c <= 0 or b < a:
                raise ValueError
            n = math.floor((b - a) / c + 1e-9) + 1
            vals = [round(a + i * c, 10) for i in range(n)]
        else:
            vals = [float(x) for x in text.split(",")]
    except ValueError as exc:
        raise ParamError(
            "values", f"expected 'paper', START:STOP:STEP or a,b,c; got {text!r}"
        ) from exc
    if not vals or len(vals) > 200 or any(not math.isfinite(v) or v < 0 for v in vals):
        raise ParamError("values", "need 1..200 finite values >= 0")
    param, _ = ELEMENT_PARAM[element]
    from hule_viz.params import TABLE

    spec = TABLE.get(param)
    if spec is not None and any(v > spec.hi for v in vals):
        raise ParamError("values", f"{param} must be <= {spec.hi:g} {spec.unit}")
    return vals
