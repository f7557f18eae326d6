"""The live page's figures at several time scales (benchmarks/realtime.py --time-scales).

At each scale s (``set_options time_scale``) the loop ticks every T / s of wall-clock time: at
0.05 a control tick is due every 20 ms. Per scale, over a window of wall-clock time: the tick
lateness (median, p99, max), the trace updates the browser received [Hz], and the simulated
time advanced per wall-clock time (control ticks x T over the window's wall-clock time), which
should be s; ``rate_error_pct`` is its relative error.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["RATE_TOLERANCE_PCT", "measure_scales", "print_scales"]

RATE_TOLERANCE_PCT = 2.0
"""Largest relative error of simulated per wall-clock time against the scale [%]."""


def measure_scales(
    page: Any,
    rt: Any,
    plot_times: list[float],
    scales: list[float],
    seconds: float,
    stats_ms: Callable[[np.ndarray], dict[str, float]],
) -> dict[str, dict[str, Any]]:
    """Measure each of ``scales`` for ``seconds`` [s] of wall-clock time (after 1 s to settle);
    ``plot_times`` the browser's trace-update times (appended to while the page receives);
    the scale is put back to 1 at the end."""
    out: dict[str, dict[str, Any]] = {}
    for scale in scales:
        rt.submit("set_options", time_scale=float(scale)).result(10)
        page.wait_for_timeout(1000)
        n0, d0 = rt.ticks, rt.published["dropped_s"]
        t0 = time.perf_counter()
        page.wait_for_timeout(seconds * 1e3)
        t1 = time.perf_counter()
        n1 = rt.ticks
        late = rt.lateness(n1 - n0)
        rate = (n1 - n0) * rt.T / (t1 - t0)
        traces = sum(1 for t in plot_times if t0 <= t <= t1) / (t1 - t0)
        out[f"{scale:g}"] = {
            "time_scale": float(scale),
            "lateness_ms": stats_ms(late),
            "trace_hz_browser": traces,
            "sim_per_wall": rate,
            "rate_error_pct": 100.0 * (rate / scale - 1.0),
            "dropped_s": rt.published["dropped_s"] - d0,
            "targets_met": {
                "lateness_p99_lt_1ms": stats_ms(late)["p99"] < 1.0,
                "traces_ge_30hz": traces >= 30.0,
                "sim_per_wall_within_2pct": abs(rate / scale - 1.0) * 100.0 < RATE_TOLERANCE_PCT,
            },
        }
    rt.submit("set_options", time_scale=1.0).result(10)
    return out


def print_scales(res: dict[str, Any]) -> None:
    """Print the figures of :func:`measure_scales` beside the bare-machine floor."""
    floor = res.get("bare_loop_lateness_ms")
    spin = res.get("bare_spin_lateness_ms")
    for key, m in res.get("by_time_scale", {}).items():
        lm = m["lateness_ms"]
        beside = ""
        if floor:
            beside = f" (bare sleep loop p99 {floor['p99']:.3f} ms"
            beside += f", busy-wait p99 {spin['p99']:.3f} ms)" if spin else ")"
        print(
            f"time scale {key}: tick lateness over {lm['n']} ticks: median {lm['median']:.3f} ms, "
            f"p99 {lm['p99']:.3f} ms{beside}, max {lm['max']:.1f} ms; traces "
            f"{m['trace_hz_browser']:.1f} Hz in the browser; simulated / wall time "
            f"{m['sim_per_wall']:.4f} ({m['rate_error_pct']:+.2f} % from {key}), dropped "
            f"{m['dropped_s']:.3f} s; targets met: {m['targets_met']}"
        )
