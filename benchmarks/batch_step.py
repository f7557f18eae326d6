"""Per-trial cost of one 1 ms control period in a lockstep batch of N trials vs one Session.step.

    python benchmarks/batch_step.py                     # N = 1, 8, 32; 300 periods; both modes
    python benchmarks/batch_step.py --sizes 32 --periods 1000 --modes fused --json
    python benchmarks/batch_step.py --sizes --grid 16      # 16 whole Z-width trials both ways

Every trial is a Z-width trial branched from the paper's pre-contact snapshot (t_f = 5 s, VDC,
varying mass 0..1.68 kg, k_e 1000..3000 N/m), so the timed periods are in contact, where a
sweep spends its time. "serial" is ``Session.step`` on one such branch; "batch N" is
``hule_viz.batch.run_sessions`` on N branches, its time divided by N x periods, in each mode:

* ``fused`` (the default engine): the periods in one compiled call (``hule_viz.batch.fused``),
  MuJoCo's C functions called from it; split into physics (the same trials' ``mj_step`` x
  substeps + ``mj_kinematics`` alone, timed separately), the kernel (the rest of the compiled
  call) and Python (outside it);
* ``threads``: ``mujoco.batch.Batch`` on ``--threads`` threads, one Python round trip per
  period; split into the compiled period kernel, MuJoCo's batch step and the rest (the
  reference, Python bookkeeping).

Each figure is the best of ``--repeats`` runs of process CPU time (the machine may be shared:
wall time is printed too), with the cost of 10 bare ``mj_step`` calls plus one
``mj_kinematics`` on the same model (one period of physics on one core) as the yardstick.

``--grid K`` also runs K whole Z-width trials (snapshot to the scenario's end; mass and damping
values of the paper's grid, k_e 500..8000 N/m) serially and as one batch, checks that every
trace is the same to the bit, and prints trials per second and CPU per trial both ways.

Target (issue 13): <= 50 us per trial per period at N = 32 (>= 20x real time per trial).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hule_viz.analysis.zwidth import ZwidthSettings  # noqa: E402
from hule_viz.analysis.zwidth.trial import (  # noqa: E402
    apply_element,
    precontact_session,
    share_robot,
)
from hule_viz.batch import engine, run_sessions  # noqa: E402


def _branches(base: Any, n: int, settle: int) -> list[Any]:
    out = []
    for j in range(n):
        s = copy.deepcopy(base, share_robot(base))
        apply_element(s, "mass", 0.14 * (j % 13), 1000.0 + 2000.0 * j / max(n - 1, 1))
        for _ in range(settle):  # into contact
            s.step()
        out.append(s)
    return out


def bare_physics_us(base: Any, reps: int = 5, periods: int = 200) -> float:
    """Best CPU time [us] of one period's physics (``substeps`` bare mj_step calls and one
    mj_kinematics, as ``Plant.advance``), one core."""
    p = copy.deepcopy(base.plant)
    best = float("inf")
    for _ in range(reps):
        c0 = time.process_time()
        for _ in range(periods):
            mujoco.mj_step(p.m, p.d, nstep=p.cfg.substeps)
            mujoco.mj_kinematics(p.m, p.d)
        best = min(best, (time.process_time() - c0) / periods)
    return best * 1e6


def serial_us(base: Any, periods: int, repeats: int, settle: int) -> float:
    """Best mean CPU cost [us] of ``Session.step`` over ``periods`` periods."""
    best = float("inf")
    for _ in range(repeats):
        (s,) = _branches(base, 1, settle)
        c0 = time.process_time()
        for _ in range(periods):
            s.step()
        best = min(best, (time.process_time() - c0) / periods)
    return best * 1e6


class _Timers:
    """Wall time spent in the threads mode's period kernel and batch step, and in the fused
    mode's compiled calls [s]."""

    def __init__(self) -> None:
        self.kernel = self.physics = self.compiled = 0.0
        self._call = engine._Lockstep._call
        self._physics = engine._Lockstep._physics
        self._periods = engine._Lockstep._periods

    def install(self) -> None:
        timers = self

        def call(lk: Any, *a: Any) -> None:
            t0 = time.perf_counter()
            timers._call(lk, *a)
            timers.kernel += time.perf_counter() - t0

        def physics(lk: Any, *a: Any) -> Any:
            t0 = time.perf_counter()
            out = timers._physics(lk, *a)
            timers.physics += time.perf_counter() - t0
            return out

        def periods(lk: Any, *a: Any) -> Any:
            t0 = time.perf_counter()
            out = timers._periods(lk, *a)
            timers.compiled += time.perf_counter() - t0
            return out

        engine._Lockstep._call = call  # type: ignore[method-assign,assignment]
        engine._Lockstep._physics = physics  # type: ignore[method-assign,assignment]
        engine._Lockstep._periods = periods  # type: ignore[method-assign,assignment]


def fused_physics_us(base: Any, n: int, periods: int, settle: int, repeats: int) -> float:
    """Best CPU [us] per trial and period of the fused mode's physics alone
    (hule_viz.batch.fused.physics on n branches, their controls held)."""
    best = float("inf")
    for _ in range(repeats):
        sessions = _branches(base, n, settle)
        lk = engine._Lockstep(sessions, 1, 512, True)
        ids = np.arange(n, dtype=np.int64)
        lk._fused_physics(ids)  # load the compiled function
        c0 = time.process_time()
        for _ in range(periods):
            lk._fused_physics(ids)
        best = min(best, (time.process_time() - c0) / (n * periods) * 1e6)
    return best


def batch_us(
    base: Any,
    n: int,
    periods: int,
    repeats: int,
    settle: int,
    threads: int,
    mode: str,
    timers: _Timers,
) -> dict[str, float]:
    """Best per-trial cost [us per period] of a batch of n in ``mode``, and its split."""
    best: dict[str, float] = {}
    phys = fused_physics_us(base, n, periods, settle, repeats) if mode == "fused" else 0.0
    for _ in range(repeats):
        sessions = _branches(base, n, settle)
        for s in sessions:
            s.t_end = s.plant.time + periods * s.cfg.plant.T
        timers.kernel = timers.physics = timers.compiled = 0.0
        t0, c0 = time.perf_counter(), time.process_time()
        outs = run_sessions(sessions, threads=threads, mode=mode)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        assert all(o.batched for o in outs), [o.fallback for o in outs]
        k = 1e6 / (n * periods)
        if mode == "fused":  # CPU split: physics timed alone, the kernel the compiled rest
            py = max(0.0, wall - timers.compiled) * k
            row = {"wall": wall * k, "cpu": cpu * k, "physics": phys,
                   "kernel": cpu * k - phys - py, "rest": py}  # fmt: skip
        else:
            row = {"wall": wall * k, "cpu": cpu * k, "kernel": timers.kernel * k,
                   "physics": timers.physics * k,
                   "rest": (wall - timers.kernel - timers.physics) * k}  # fmt: skip
        if not best or row["cpu"] < best["cpu"]:
            best = row
    return best


def grid(base: Any, k: int, threads: int) -> dict[str, float]:
    """k whole trials serially and batched: wall [s], CPU [s], and whether all traces agree."""

    def branches() -> list[Any]:
        out = []
        for j in range(k):
            s = copy.deepcopy(base, share_robot(base))
            el = ("mass", "damping")[j % 2]
            val = (0.14, 5.0)[j % 2] * (j % 13)
            apply_element(s, el, val, 500.0 * 16.0 ** (j / max(k - 1, 1)))
            out.append(s)
        return out

    ser = branches()
    t0, c0 = time.perf_counter(), time.process_time()
    for s in ser:
        engine._run_serial(s)
    ts, cs = time.perf_counter() - t0, time.process_time() - c0
    bat = branches()
    t0, c0 = time.perf_counter(), time.process_time()
    run_sessions(bat, threads=threads)
    tb, cb = time.perf_counter() - t0, time.process_time() - c0
    same = all(
        np.array_equal(a.trace.table(), b.trace.table(), equal_nan=True)
        for a, b in zip(ser, bat, strict=True)
    )
    return {"serial_s": ts, "serial_cpu_s": cs, "batch_s": tb, "batch_cpu_s": cb, "same": same}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 8, 32])
    ap.add_argument("--periods", type=int, default=300, help="timed periods per run")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    ap.add_argument("--threads", type=int, default=1, help="MuJoCo threads (threads mode)")
    ap.add_argument("--modes", nargs="*", default=["fused", "threads"],
                    choices=("fused", "threads"))  # fmt: skip
    ap.add_argument("--grid", type=int, default=0, help="also run this many whole trials")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    base, info = precontact_session(ZwidthSettings().resolved())
    settle = 50  # periods from the snapshot into contact before timing
    for mode in args.modes:  # warm-up: compile or load the kernels
        warm = _branches(base, 2, 1)
        for s in warm:
            s.t_end = s.plant.time + 0.01
        run_sessions(warm, threads=args.threads, mode=mode)
    timers = _Timers()
    timers.install()
    load0 = os.getloadavg()
    phys = bare_physics_us(base)
    ser = serial_us(base, args.periods, args.repeats, settle)
    rows = {(mode, n): batch_us(base, n, args.periods, args.repeats, settle, args.threads,
                                mode, timers)
            for n in args.sizes for mode in args.modes}  # fmt: skip
    g = grid(base, args.grid, args.threads) if args.grid else None
    load = (load0[0], os.getloadavg()[0])
    if args.json:
        out = {"bare_physics_us": phys, "serial_us": ser, "load_average": load, "grid": g,
               "batch": {f"{m} {n}": r for (m, n), r in rows.items()}}  # fmt: skip
        print(json.dumps(out, indent=1))
        return 0
    print(
        f"snapshot t = {info['t_snapshot']:.3f} s; {args.periods} periods, best of "
        f"{args.repeats} (CPU time); load average {load[0]:.1f} before, {load[1]:.1f} after"
    )
    print(f"bare physics of one period (10 mj_step + mj_kinematics, 1 core): {phys:7.1f} us")
    print(f"serial Session.step:                               {ser:7.1f} us per period")
    print(f"{'mode':>7} {'N':>4} {'cpu/trial':>10} {'wall/trial':>11} {'kernel':>8} "
          f"{'physics':>8} {'python':>7} {'x serial':>9} {'x real time':>12}")  # fmt: skip
    for (mode, n), r in rows.items():
        print(
            f"{mode:>7} {n:4d} {r['cpu']:8.1f}us {r['wall']:9.1f}us {r['kernel']:6.1f}us "
            f"{r['physics']:6.1f}us {r['rest']:5.1f}us {ser / r['cpu']:8.2f}x "
            f"{1e3 / r['cpu']:11.1f}x"
        )
    for mode in args.modes:
        if (mode, 32) in rows:
            r = rows[(mode, 32)]
            ok = r["cpu"] <= 50.0
            print(f"target <= 50 us per trial per period at N = 32 ({mode}): "
                  f"{'met' if ok else 'NOT met'} ({r['cpu']:.1f} us CPU; the physics alone "
                  f"{phys:.1f} us)")  # fmt: skip
    if g is not None:
        k = args.grid
        print(
            f"{k} whole trials: serial {g['serial_s']:.2f} s ({k / g['serial_s']:.2f} trials/s, "
            f"CPU {g['serial_cpu_s'] / k:.3f} s/trial); batched {g['batch_s']:.2f} s "
            f"({k / g['batch_s']:.2f} trials/s, CPU {g['batch_cpu_s'] / k:.3f} s/trial); "
            f"ratio {g['serial_s'] / g['batch_s']:.2f}x; traces identical: {g['same']}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
