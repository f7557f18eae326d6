"""The paddle's wall trial from a session configuration: what ``hule-viz run --model paddle
--scenario wall`` runs and what a paddle Z-width trial is made of.

The paddle has no motion controller to carry it into the wall (its controller renders the wall
force and nothing else, :mod:`hule_viz.control.render`), so its wall trial is the pair of
experiments of :mod:`hule_viz.analysis.paddle.experiments`:

- the bounce: the paddle arrives at the wall at 0.1 m/s with no push and leaves it; E_c
  (eq. 27) at the wall's port gives the passivity verdict;
- the push: a constant 1 N push from rest inside the wall; the growth rate sigma [1/s] of the
  contact oscillation gives the stability verdict (sigma < 0: stable).

Both run the configuration's wall (k_e, element, b_e, m_d, passivity tolerance) on the
configuration's plant. Plant fields that have no part on the paddle (arm cuffs, grip and hand,
the handle force sensor no paddle controller reads) are refused by :func:`paddle_plant`,
naming the field, rather than echoed and ignored.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from hule_viz.analysis.paddle.closed_forms import (
    k_passivity_device,
    k_passivity_port,
    k_stability,
    paddle_params,
)
from hule_viz.analysis.paddle.experiments import bounce_energy, push_growth_rate
from hule_viz.config import SessionConfig
from hule_viz.errors import ParamError
from hule_viz.plant_config import PlantConfig

__all__ = [
    "PADDLE_PUSH_S",
    "PADDLE_UNUSED_FIELDS",
    "closed_forms_for",
    "paddle_plant",
    "paddle_wall_trial",
]

PADDLE_PUSH_S = 2.0
"""Duration of the paddle's push experiment [s] (about 30 oscillation periods at 2000 N/m)."""

PADDLE_UNUSED_FIELDS: dict[str, str] = {
    "k_cuff": "the paddle has no arm cuffs",
    "c_cuff": "the paddle has no arm cuffs",
    "k_grip": "the paddle has no hand model (its push is a force on the handle)",
    "b_hand": "the paddle has no hand model (its push is a force on the handle)",
    "fs_cutoff_hz": "the paddle's controller (render) reads no handle force sensor",
    "fs_delay": "the paddle's controller (render) reads no handle force sensor",
    "fs_noise": "the paddle's controller (render) reads no handle force sensor",
}
"""PlantConfig fields with no part on the paddle, and why: a value other than the default is
refused (:func:`paddle_plant`)."""


def paddle_plant(plant: PlantConfig) -> dict[str, Any]:
    """Every user field of ``plant`` for the paddle's experiments (``make_paddle_session``'s
    ``plant``): sample period, substeps, encoder, delay d [samples], drive lag, transmission,
    friction, acceleration estimate, ...

    Raises:
        ParamError: a field of :data:`PADDLE_UNUSED_FIELDS` away from its default (named, with
            the reason), or a profile that sets one (``plant``).
    """
    default = PlantConfig()
    unused = [f for f in PADDLE_UNUSED_FIELDS if getattr(plant, f) != getattr(default, f)]
    if unused and plant.profile != "ideal":
        raise ParamError(
            "plant",
            f"profile {plant.profile!r} sets {', '.join(unused)}, which the paddle has no part "
            f"for ({PADDLE_UNUSED_FIELDS[unused[0]]}); on the paddle use --plant ideal and set "
            "fields with --plant-set",
        )
    if unused:
        f = unused[0]
        raise ParamError(
            f, f"{getattr(plant, f)!r} has no effect on the paddle: {PADDLE_UNUSED_FIELDS[f]}"
        )
    return {
        f.name: getattr(plant, f.name)
        for f in dataclasses.fields(plant)
        if not f.metadata["internal"] and f.name not in PADDLE_UNUSED_FIELDS
    }


def closed_forms_for(element: str, value: float, plant: PlantConfig) -> dict[str, Any]:
    """The paddle's closed-form limits [N/m] at damping ``value`` [Ns/m] with ``plant``'s sample
    period T and delay d (docs/theory.md; None for another element)."""
    if element != "damping":
        return {"k_stability": None, "k_passivity": None, "k_passivity_device": None}
    pp = paddle_params()
    T, d = float(plant.T), int(plant.delay)
    return {
        "k_stability": k_stability(pp.b, value, T, d),
        "k_passivity": k_passivity_port(value, T, d),
        "k_passivity_device": k_passivity_device(pp.b, value, T, d),
    }


def paddle_wall_trial(
    cfg: SessionConfig,
    *,
    need: frozenset[str] = frozenset(("passive", "stable")),
    push_s: float = PADDLE_PUSH_S,
) -> dict[str, Any]:
    """The paddle's wall trial of ``cfg`` (model paddle): the bounce (``passive`` in ``need``)
    and the push (``stable``). Returns the verdicts and figures: ``passive``,
    ``passive_measured`` (bool, or None where not run), ``E_c_min``, ``E_c_end``,
    ``E_spring_peak``, ``eps`` [J], ``safety_cut``, ``stable``, ``sigma`` [1/s], ``diverged``,
    ``stability`` (the reason), ``contact_entries``, ``f_max`` [N] (of the bounce), the plant's
    ``delay`` [samples] and ``T`` [s].

    Raises:
        ParamError: the element tdpa, or a plant field with no part on the paddle.
    """
    env = cfg.env
    element = str(env.element)
    if element == "tdpa":
        raise ParamError("element", "tdpa is not available on the paddle model")
    plant = paddle_plant(cfg.plant)
    B = float(env.b_e) if element == "damping" else 0.0
    m_d = float(env.m_d) if element == "mass" else 0.0
    out: dict[str, Any] = {
        "passive": None, "passive_measured": None, "E_c_min": math.nan, "E_c_end": math.nan,
        "E_meas_min": math.nan, "E_spring_peak": math.nan, "eps": math.nan, "eps_meas": math.nan,
        "safety_cut": None, "stable": None, "sigma": math.nan, "diverged": False,
        "stability": "", "contact_entries": 0, "f_max": 0.0,
        "delay": int(cfg.plant.delay), "T": float(cfg.plant.T),
    }  # fmt: skip
    if "passive" in need:
        b = bounce_energy(
            float(env.k_e), B, element=element, m_d=m_d, eps_fraction=float(env.eps_fraction),
            eps_min=float(env.eps_min), plant=plant,
        )  # fmt: skip
        out.update(
            passive=b.passive, passive_measured=b.passive_measured, E_c_min=b.E_c_min,
            E_c_end=b.E_c_end, E_meas_min=b.E_meas_min, E_spring_peak=b.E_spring_peak,
            eps=b.eps, eps_meas=b.eps_meas, safety_cut=b.safety_cut,
            contact_entries=b.contact_entries, f_max=b.f_max, diverged=b.diverged,
        )  # fmt: skip
    if "stable" in need:
        g = push_growth_rate(
            float(env.k_e), B, element=element, m_d=m_d, duration=push_s, plant=plant
        )
        trend = "decays" if g.sigma < 0.0 else "grows"
        out.update(
            stable=bool(g.sigma < 0.0) and not g.diverged, sigma=g.sigma,
            diverged=bool(out["diverged"] or g.diverged),
            stability="diverged" if g.diverged else "left the wall" if g.left_contact
            else f"contact oscillation {trend}: sigma = {g.sigma:.3g} 1/s",
        )  # fmt: skip
    return out
