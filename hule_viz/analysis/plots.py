"""Matplotlib figures: the Z-width map (Fig. 4a) and contact force / wall energy (Fig. 4b-c).

All figures are written as PNG with the non-interactive Agg backend, axes labelled with units.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from hule_viz.session import Session

__all__ = ["plot_contact", "plot_contact_compare", "plot_eps_sensitivity", "plot_zwidth"]

log = logging.getLogger(__name__)

COLORS = {"mass": "#3b8bd0", "damping": "#b5773a", "tdpa": "#3a9a5b", "none": "#c0392b"}
"""Varying virtual mass light blue and virtual damping light brown, as in the paper's Fig. 4a."""
LABELS = {"mass": "varying virtual mass m_d", "damping": "virtual damping b_e", "tdpa": "TDPA"}


def _save(fig: Any, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".partial.png")
    fig.savefig(tmp, dpi=130, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path


def _curve(result: dict[str, Any], key: str) -> tuple[np.ndarray, np.ndarray]:
    v = np.array([p["value"] for p in result["points"]], dtype=float)
    k = np.array([p[key] for p in result["points"]], dtype=float)
    return v, k


def _draw(
    ax: Axes, x: np.ndarray, result: dict[str, Any], color: str, label: str, floor: float = 0.0
) -> None:
    _, k = _curve(result, "k_max")
    _, ks = _curve(result, "k_max_stable")
    if floor > 0:  # log axis: zeros drawn at the floor
        k, ks = np.maximum(k, floor), np.maximum(ks, floor)
    ax.fill_between(x, floor, k, color=color, alpha=0.22, lw=0)
    ax.plot(x, k, "o-", color=color, lw=1.8, ms=4, label=f"{label}: passive (E_c >= -eps)")
    ax.plot(x, ks, "s--", color=color, lw=1.0, ms=3, alpha=0.8, label=f"{label}: stable")
    if result["model"] == "paddle":
        kp = [p.get("k_passivity") for p in result["points"]]
        kst = [p.get("k_stability") for p in result["points"]]
        if all(v is not None for v in kp):
            ax.plot(x, kp, ":", color="k", lw=1.2, label="closed form 2 B / T (E_c port)")
        if all(v is not None for v in kst):
            ax.plot(
                x, kst, "-.", color="0.4", lw=1.2, label="closed form 2 (b + B) / T (stability)"
            )


def plot_zwidth(results: dict[str, dict[str, Any]], path: Path | str) -> Path:
    """Fig. 4a: k_max [N/m] vs the element value, raw and normalized by the critical value.

    ``results`` maps element -> the ``zwidth --json`` object. The passive region (under the
    k_max line) is shaded; dashed lines are the stability boundary. The normalized panel has a
    logarithmic k_e axis (k_max = 0 drawn at 10 N/m) so that small regions stay visible.
    """
    fig, (ax_raw, ax_n) = plt.subplots(1, 2, figsize=(12.5, 4.8))
    elements = list(results)
    twin = None
    for i, el in enumerate(elements):
        r = results[el]
        v, _ = _curve(r, "k_max")
        color = COLORS.get(el, f"C{i}")
        ax = ax_raw
        if i == 1 and r["unit"] != results[elements[0]]["unit"]:
            twin = ax_raw.twiny()
            ax = twin
        _draw(ax, v, r, color, LABELS.get(el, el))
        if ax is ax_raw and i > 0:  # a second element on the first one's axis: name both
            names = ax.get_xlabel().rsplit(" [", 1)[0]
            ax.set_xlabel(f"{names}, {r['param']} [{r['unit']}]", color="black")
        else:
            ax.set_xlabel(f"{r['param']} [{r['unit']}]", color=color)
        crit = float(r.get("critical_value") or (v.max() if v.size else 1.0)) or 1.0
        _draw(ax_n, v / crit, r, color, f"{LABELS.get(el, el)} / {crit:g} {r['unit']}", 10.0)
    first = results[elements[0]]
    ax_raw.set_ylabel("largest wall stiffness k_e [N/m]")
    ax_raw.set_ylim(bottom=0)
    ax_raw.grid(alpha=0.3)
    handles, labels = ax_raw.get_legend_handles_labels()
    if twin is not None:
        h2, l2 = twin.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    ax_raw.legend(handles, labels, fontsize=7, loc="upper left")
    trial = "" if first["model"] == "paddle" else f", t_f = {first['t_f']:g} s"
    ax_raw.set_title(f"Z-width ({first['model']}, {first['controller']}{trial})", fontsize=10)
    ax_n.set_xlabel("element value / its critical value [-]")
    ax_n.set_ylabel("largest wall stiffness k_e [N/m] (log)")
    ax_n.set_yscale("log")
    ax_n.set_ylim(bottom=10.0)
    ax_n.grid(alpha=0.3, which="both")
    ax_n.legend(fontsize=7, loc="lower left")
    ax_n.set_title(
        "normalized; shaded: passive region, eps = max("
        f"{first['eps']['min_J']:g} J, {first['eps']['fraction']:g} x peak spring energy)",
        fontsize=9,
    )
    return _save(fig, Path(path))


def _contact_window(t: np.ndarray, delta: np.ndarray, before: float = 0.3) -> np.ndarray:
    touch = np.flatnonzero(delta > 0.0)
    t0 = t[touch[0]] - before if touch.size else t[0]
    return t >= t0


def plot_contact(session: Session, path: Path | str) -> Path:
    """Fig. 4b-c for one run: contact force f_c [N] and wall energy E_c [J] vs time [s]."""
    tr = session.trace
    t, f, E, delta = tr["t"], tr["f_c"], tr["E_c"], tr["delta_true"]
    sel = _contact_window(t, delta) if len(t) else np.zeros(0, bool)
    s = session.summary()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True)
    a1.plot(t[sel], f[sel], color="C0", lw=1.0)
    a1.set_ylabel("contact force f_c [N]")
    a1.grid(alpha=0.3)
    a2.plot(t[sel], 1e3 * E[sel], color="C3", lw=1.0, label="E_c (eq. 27)")
    a2.axhline(-1e3 * s["eps"], color="k", ls=":", lw=1, label=f"-eps = {-1e3 * s['eps']:.3g} mJ")
    a2.axhline(0.0, color="0.5", lw=0.6)
    a2.set_ylabel("wall energy E_c [mJ]")
    a2.set_xlabel("time t [s]")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    env = session.cfg.env
    el = {"none": "no element", "damping": f"b_e = {env.b_e:g} Ns/m",
          "mass": f"m_d = {env.m_d:g} kg", "tdpa": "TDPA"}[env.element]  # fmt: skip
    a1.set_title(
        f"k_e = {env.k_e:g} N/m, {el}, t_f = {session.cfg.t_f:g} s ({session.cfg.controller}): "
        f"{_verdict(s)}",
        fontsize=9,
    )
    return _save(fig, Path(path))


def _verdict(s: dict[str, Any]) -> str:
    """A run's verdicts for a title: a diverged run is neither passive nor stable by rule."""
    if s.get("diverged"):
        return "diverged (neither passive nor stable)"
    yes = {True: "yes", False: "no"}
    passive, stable = yes.get(s["passive"], s["passive"]), yes.get(s["stable"], s["stable"])
    return f"passive {passive}, stable {stable}"


def plot_contact_compare(runs: Sequence[tuple[str, Session]], path: Path | str) -> Path:
    """Fig. 4b-c overlay: f_c [N] and E_c [J] of several runs (label, session) vs time [s]."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
    t_lo = np.inf
    for i, (label, session) in enumerate(runs):
        tr = session.trace
        t, delta = tr["t"], tr["delta_true"]
        touch = np.flatnonzero(delta > 0.0)
        if touch.size:
            t_lo = min(t_lo, float(t[touch[0]]) - 0.3)
        s = session.summary()
        lab = f"{label} ({_verdict(s)})"
        a1.plot(t, tr["f_c"], color=f"C{i}", lw=0.8, alpha=0.7, label=lab)
        a2.plot(t, 1e3 * tr["E_c"], color=f"C{i}", lw=1.0, label=lab)
    if np.isfinite(t_lo):
        a1.set_xlim(left=t_lo)
    a1.set_ylabel("contact force f_c [N]")
    a2.set_ylabel("wall energy E_c [mJ]")
    a2.set_xlabel("time t [s]")
    a2.axhline(0.0, color="0.5", lw=0.6)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    a1.legend(fontsize=7)
    return _save(fig, Path(path))


def plot_eps_sensitivity(rows: Sequence[dict[str, Any]], path: Path | str) -> Path:
    """k_max [N/m] vs the passivity tolerance; rows as returned by ``zwidth.eps_sensitivity``.

    Lines: eps = max(eps_min, fraction x peak spring energy) vs the fraction (eps_min > 0);
    crosses at 0: the strict test E_c >= 0 (eps = 0).
    """
    fig, ax = plt.subplots(figsize=(6.8, 4.4))
    series: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for r in rows:
        series.setdefault((r["element"], float(r["value"])), []).append(r)
    markers = "osD^v<>"
    strict_label = "strict: E_c >= 0 (eps = 0)"
    for i, ((_el, value), rs) in enumerate(series.items()):
        color = f"C{i}"
        soft = sorted((r for r in rs if r["eps_min"] > 0), key=lambda r: r["eps_fraction"])
        label = f"{rs[0]['param']} = {value:g} {rs[0]['unit']}"
        ax.plot([r["eps_fraction"] for r in soft], [r["k_max"] for r in soft],
                marker=markers[i % len(markers)], color=color, label=label)  # fmt: skip
        for r in rs:
            if r["eps_min"] == 0 and r["eps_fraction"] == 0:
                ax.plot([0.0], [r["k_max"]], "x", color=color, ms=9, label=strict_label)
                strict_label = "_nolegend_"
    ax.set_xscale("symlog", linthresh=1e-3)
    ax.set_xlabel("eps as a fraction of the peak stored spring energy [-] (eps_min = 1e-5 J)")
    ax.set_ylabel("k_max [N/m] (E_c criterion)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, Path(path))
