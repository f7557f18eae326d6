"""The matplotlib figures of ``benchmarks/judge.py``: Fig. 4b-c (contact force and wall energy),
Fig. 4a (Z-width, ideal vs able) and the one-factor study's ranking bars.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _judge_common import PROFILES, _read_trace

ZERO_Y = 5.0  # where the figure marks k_max = 0 on its log axis


def _plot_fig4bc(work: Path, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex="col")
    label = {"none": "none", "damping": "b_e = 5 Ns/m", "mass": "m_d = 0.14 kg"}
    for j, plant in enumerate(PROFILES):
        order = (("mass", "tab:red"), ("damping", "tab:blue"), ("none", "k"))
        for el, color in order:
            f = work / f"trace_{plant}_{el}.csv"
            if not f.exists():
                continue
            c = _read_trace(f)
            t = c["t"]
            axes[0, j].plot(
                t,
                c["f_c"],
                color=color,
                lw=0.8 if el == "mass" else 1.2,
                alpha=0.6 if el == "mass" and plant == "ideal" else 1.0,
                label=label[el],
            )
            axes[1, j].plot(
                t, 1e3 * c["E_meas"], color=color, lw=1.2, label=f"{label[el]}: E_meas (measured)"
            )
            axes[1, j].plot(
                t, 1e3 * c["E_c"], color=color, lw=1, ls="--", label=f"{label[el]}: E_c (port)"
            )
        axes[0, j].set_title(f"{plant}: k_e = 2500 N/m, t_f = 5 s")
        axes[0, j].set_ylabel("contact force f_c [N]")
        axes[1, j].set_ylabel("wall energy [mJ]")
        axes[1, j].set_xlabel("t [s]")
        axes[1, j].axhline(0, color="0.5", lw=0.6)
        for ax in axes[:, j]:
            ax.grid(True, alpha=0.3)
        if plant == "able":
            axes[1, j].set_yscale("symlog", linthresh=1.0)
            for ax in axes[:, j]:
                ax.set_xlim(3.2, 3.47)
    axes[0, 0].legend(fontsize=8)
    axes[1, 1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_fig4a(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    panels = (("damping", "b_e", "Ns/m"), ("mass", "m_d", "kg"))
    for ax, (el, param, unit) in zip(axes, panels, strict=True):
        for p, color in zip(PROFILES, ("tab:blue", "tab:red"), strict=True):
            r = res.get((p, el))
            if not r:
                continue
            v = np.array([q["value"] for q in r["points"]])
            for key, mk, ls, lab in (
                ("k_max", "o", "-", "passive"),
                ("k_max_stable", "s", "--", "stable"),
            ):
                k = np.array([q[key] or 0.0 for q in r["points"]], dtype=float)
                ok = k > 0
                ax.plot(
                    v[ok],
                    k[ok],
                    marker=mk,
                    ls=ls,
                    color=color,
                    mfc=color if mk == "o" else "none",
                    label=f"{p}: {lab}",
                )
                if (~ok).any():  # k_max = 0: not even the search floor (10 N/m) is ok
                    ax.plot(v[~ok], np.full((~ok).sum(), ZERO_Y), "x", color=color, ms=7)
        ax.axhline(2500, color="k", lw=0.8, ls=":", label="2500 N/m (Fig. 4b-c)")
        ax.axhline(ZERO_Y * 1.4, color="0.6", lw=0.5)
        ax.set_ylim(ZERO_Y / 1.5, 5e4)
        ax.text(
            ax.get_xlim()[0],
            ZERO_Y * 1.5,
            " x: k_max = 0 (fails at the 10 N/m floor)",
            fontsize=7,
            va="bottom",
            color="0.3",
        )
        ax.set_xlabel(f"{param} [{unit}]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_title(f"{el}: k_max, ideal vs able")
    axes[0].set_ylabel("k_max [N/m]")
    axes[0].legend(fontsize=8, loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_one_factor(by_point: dict, cols: list, path: Path) -> None:
    """Grouped bars: per study point, k_max at b_e = 0, 20 and m_d = 0.14, 0.28 (log axis;
    k_max = 0 drawn at the bottom with an x)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = list(by_point.values())
    names = [p["factor"].replace("plant.", "").replace("accel_estimator", "accel") for p in pts]
    colors = ("0.25", "tab:blue", "tab:orange", "tab:red")
    labels = ("b_e = 0 (bare)", "b_e = 20 Ns/m", "m_d = 0.14 kg", "m_d = 0.28 kg")
    fig, axes = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    x = np.arange(len(pts))
    w = 0.2
    for row, crit in enumerate(("passive", "stable")):
        ax = axes[row]
        for j, (c, color, lab) in enumerate(zip(cols, colors, labels, strict=True)):
            k = np.array([(p["k"].get(c, (None, None))[row] or 0.0) for p in pts], dtype=float)
            xs = x + (j - 1.5) * w
            ok = k > 0
            ax.bar(xs[ok], k[ok], w, color=color, label=lab)
            ax.plot(xs[~ok], np.full((~ok).sum(), ZERO_Y * 1.2), "x", color=color, ms=6)
        ax.set_yscale("log")
        ax.set_ylim(ZERO_Y, 1.5e5)
        ax.set_ylabel(f"k_max {crit} [N/m]")
        ax.grid(True, axis="y", which="both", alpha=0.3)
        for b in np.arange(len(pts) - 1) + 0.5:
            ax.axvline(b, color="0.85", lw=0.6)
    axes[0].legend(fontsize=8, ncol=4, loc="upper right")
    axes[0].set_title("One factor at a time from the ideal plant (x: k_max = 0)")
    axes[1].set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
