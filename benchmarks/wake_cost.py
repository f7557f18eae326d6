"""What a sleep between control steps costs a step: the live loop's case.

    python benchmarks/wake_cost.py                 # able, 2000 steps per case
    python benchmarks/wake_cost.py --plant ideal --steps 5000
    python benchmarks/wake_cost.py --sessions 3   # + three sessions stepped per wake

The live loop sleeps until each 1 ms tick is due and then steps the session
(:mod:`hule_viz.server.runtime.loop`). On a machine whose idle CPU is taken away while it sleeps
(a virtual machine's vCPU halts; caches and branch predictors go cold), the step after a sleep
costs more than the same step run back to back. This prints, for one session, the median step
time [us] back to back, after a sleep of ``--gap`` ms before each step, and after the same
sleep before each batch of ``--batch`` steps (the mean per step), in interleaved rounds, with
the load average; and the same for a bare arithmetic loop of about the step's length (the
machine's own wake-up cost, without the simulation). With ``--sessions N`` (N > 1) it also
steps N sessions one after another after each sleep, as one loop serving N sandboxes would,
and prints the first session's step and the others' apart.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _bare(n: int = 3000) -> float:
    acc = 0.0
    for i in range(n):
        acc += i * 1e-9
    return acc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", default="able", choices=("ideal", "able"))
    ap.add_argument("--steps", type=int, default=2000, help="timed steps per case and round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--gap", type=float, default=0.8, help="sleep before a step [ms]")
    ap.add_argument("--batch", type=int, default=4, help="steps per wake in the batched case")
    ap.add_argument("--sessions", type=int, default=1, help="sessions stepped per wake (> 1)")
    a = ap.parse_args(argv)

    from hule_viz import Session, SessionConfig
    from hule_viz.plant_config import make_plant_config

    cfg = SessionConfig()
    cfg.plant = make_plant_config(a.plant)
    sessions = [Session(cfg.validate(), live=True) for _ in range(max(1, a.sessions))]
    s = sessions[0]

    def step_of(x: Session) -> None:
        x.step()
        if x.plant.time >= x.t_end - 0.01:
            x.reset()

    def step() -> None:
        step_of(s)

    for x in sessions:
        for _ in range(500):
            step_of(x)
    gap = a.gap * 1e-3
    cases: dict[str, list[float]] = {"back to back": [], f"after {a.gap:g} ms": [],
                                     f"{a.batch} per wake": [], "bare, back to back": [],
                                     f"bare, after {a.gap:g} ms": []}  # fmt: skip
    load0 = os.getloadavg()[0]
    perf = time.perf_counter
    for _ in range(a.rounds):
        for name, fn, sleep in (("back to back", step, 0.0), (f"after {a.gap:g} ms", step, gap),
                                ("bare, back to back", _bare, 0.0),
                                (f"bare, after {a.gap:g} ms", _bare, gap)):  # fmt: skip
            ts = []
            for _ in range(a.steps):
                if sleep:
                    time.sleep(sleep)
                t0 = perf()
                fn()
                ts.append(perf() - t0)
            cases[name].append(statistics.median(ts))
        ts = []
        for _ in range(a.steps // a.batch):
            time.sleep(gap * a.batch)
            t0 = perf()
            for _ in range(a.batch):
                step()
            ts.append((perf() - t0) / a.batch)
        cases[f"{a.batch} per wake"].append(statistics.median(ts))
        if len(sessions) > 1:
            first, others = [], []
            for _ in range(a.steps // len(sessions)):
                time.sleep(gap)
                for j, x in enumerate(sessions):
                    t0 = perf()
                    step_of(x)
                    (first if j == 0 else others).append(perf() - t0)
            cases.setdefault(f"{len(sessions)} sessions: the first", []).append(
                statistics.median(first)
            )
            cases.setdefault(f"{len(sessions)} sessions: the others", []).append(
                statistics.median(others)
            )
    print(f"{a.plant} plant, {a.steps} steps per case x {a.rounds} interleaved rounds")
    for name, meds in cases.items():
        us = sorted(1e6 * m for m in meds)
        print(f"  {name:22s} median per step {us[len(us) // 2]:7.1f} us"
              f"  (rounds {us[0]:.1f}-{us[-1]:.1f})")  # fmt: skip
    print(f"load average (1 min) {load0:.1f} before, {os.getloadavg()[0]:.1f} after")
    return 0


if __name__ == "__main__":
    sys.exit(main())
