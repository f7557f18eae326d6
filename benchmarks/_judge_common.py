"""Shared helpers of ``benchmarks/judge.py``: running ``hule-viz`` commands (with ``--reuse``),
formatting table cells, and reading the control-rate traces (growth order, encoder-side energy).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIG = ROOT / "docs" / "figures"
PROFILES = ("ideal", "able")


def _cmd(args: list[str], out: Path | None, reuse: bool) -> dict | None:
    """Run ``hule-viz ARGS`` (JSON on stdout), store it at OUT; with reuse, read OUT instead."""
    if reuse and out is not None and out.exists():
        return json.loads(out.read_text())
    shown = [a.replace(f"{ROOT}/", "") for a in args]  # it runs in ROOT: relative paths
    print(f"$ hule-viz {' '.join(shown)}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    p = subprocess.run(["hule-viz", *args], cwd=ROOT, capture_output=True, text=True)
    print(f"  ({time.perf_counter() - t0:.1f} s, exit {p.returncode})", file=sys.stderr, flush=True)
    if p.returncode != 0:
        print(p.stderr[-2000:], file=sys.stderr)
        return None
    data = json.loads(p.stdout)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(data, indent=1))
    return data


def _k(v) -> str:
    """A stiffness [N/m], to the newton per metre."""
    return "-" if v is None else f"{v:.0f}"


def _f(v, nd=3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.{nd}g}"
    return str(v)


CHANNELS = ("f_c", "delta", "delta_true", "v", "a", "imp_res", "vpf_tip",
            *(f"tau{i}" for i in range(7)), *(f"q{i}" for i in range(7)),
            *(f"m_hat_{i}" for i in range(1, 8)), "E_meas")  # fmt: skip


def growth_order(trace: Path, window: float = 0.01, factor: float = 10.0) -> dict:
    """When each channel's peak-to-peak over WINDOW first exceeds FACTOR x its value over the
    first WINDOW of contact (the touch: the channel "starts to grow"), and the first torques
    to saturate. Channels are the trace's columns (CHANNELS); a run the safety layer cut is
    read up to its cut (the rows after it have the drives off)."""
    cols = _read_trace(trace)
    if "cut" in cols and (cols["cut"] > 0.5).any():
        stop = int(np.argmax(cols["cut"] > 0.5))
        cols = {k: v[:stop] for k, v in cols.items()}
    t = cols["t"]
    touch = np.nonzero(cols["f_c"] > 0)[0]
    if not len(touch):
        return {"first_contact": None}
    t0 = t[touch[0]]
    pre = (t >= t0) & (t < t0 + window)  # the touch itself: the reference amplitude
    out: dict = {"first_contact": float(t0), "end": float(t[-1]), "grow": {}}
    starts = np.arange(t0 + window, t[-1], window / 2)
    for name in CHANNELS:
        if name not in cols:
            continue
        x = cols[name]
        base = max(float(np.ptp(x[pre])) if pre.any() else 0.0, 1e-9)
        for a in starts:
            sel = (t >= a) & (t < a + window)
            if sel.sum() > 2 and (
                not np.all(np.isfinite(x[sel])) or np.ptp(x[sel]) > factor * base
            ):
                out["grow"][name] = float(a + window - t0)
                break
    limits = {}
    for i in range(7):
        x = np.abs(cols[f"tau{i}"])
        lim = x.max()
        hit = np.nonzero((x >= 0.999 * lim) & (t >= t0))[0]
        if len(hit) and lim > 0 and np.sum(x >= 0.999 * lim) > 3:  # a plateau: the limit
            limits[f"tau{i}"] = (float(t[hit[0]] - t0), float(lim))
    out["saturation"] = limits
    d, dt = cols["delta"], cols["delta_true"]
    late = t >= t[-1] - 0.03
    out["ptp_delta_over_true"] = float(np.ptp(d[late]) / max(np.ptp(dt[late]), 1e-12))
    return out


def _read_trace(trace: Path) -> dict[str, np.ndarray]:
    import csv

    with trace.open() as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _close(a: float, b: float) -> bool:
    """Within the search's 5 % resolution of each other (two zeros are equal)."""
    return abs(a - b) <= 0.05 * max(abs(a), abs(b))
