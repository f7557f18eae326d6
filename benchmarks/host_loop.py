"""One process stepping N sandboxes at 1 kHz each: what a shared host loop would cost.

    python benchmarks/host_loop.py --sessions 6              # able, sleep and spin, 5 s each
    python benchmarks/host_loop.py --sessions 3 --plant ideal --seconds 10

Today every classroom sandbox's loop is a process of its own that sleeps until its tick
(:mod:`hule_viz.server.runtime.loop`; docs/classroom.md). This measures the alternative a
larger class would need: one process holding N live sessions, each tick stepping every one of
them once, back to back, then waiting for the next 1 ms tick either by sleeping (``sleep``) or
by spinning on the clock (``spin``: the core never idles, so it never goes cold, and it is
taken whole). Printed per mode: the ticks run against those due (a ratio below 1 means the
loop fell behind real time), the median and p90 step [us], the tick lateness median and p99
[ms], the process's CPU [cores] and the load average. Not a feature of the server: a
measurement for sizing one.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def run(n: int, mode: str, seconds: float, plant: str) -> str:
    """One mode's figures as a line."""
    from hule_viz import Session, SessionConfig
    from hule_viz.plant_config import make_plant_config

    cfg = SessionConfig()
    cfg.plant = make_plant_config(plant)
    sessions = [Session(cfg.validate(), live=True) for _ in range(n)]
    for s in sessions:  # warm: kernels loaded, the arm regulating
        for _ in range(300):
            s.step()
    T = 1e-3
    clock = time.perf_counter
    steps: list[float] = []
    late: list[float] = []
    t0, c0, k = clock(), time.process_time(), 0
    while clock() - t0 < seconds:
        due = t0 + k * T
        if mode == "sleep":
            wait = due - clock()
            if wait > 0:
                time.sleep(wait)
        else:
            while clock() < due:
                pass
        late.append(clock() - due)
        for s in sessions:
            a = clock()
            s.step()
            steps.append(clock() - a)
            if s.plant.time >= s.t_end - 0.01:
                s.reset()
        k += 1
    wall = clock() - t0
    cpu = (time.process_time() - c0) / wall
    st, lt = np.asarray(steps) * 1e6, np.asarray(late) * 1e3
    return (
        f"{mode:5s} {n} x {plant}: ticks {k} of {wall / T:.0f} due ({k * T / wall:.3f}), step"
        f" median {np.median(st):.0f} us, p90 {np.percentile(st, 90):.0f} us; lateness median"
        f" {np.median(lt):.3f} ms, p99 {np.percentile(lt, 99):.3f} ms; {cpu:.2f} cores;"
        f" load {os.getloadavg()[0]:.2f}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=6)
    ap.add_argument("--plant", default="able", choices=("ideal", "able"))
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--modes", default="sleep,spin")
    a = ap.parse_args(argv)
    for mode in a.modes.split(","):
        if mode not in ("sleep", "spin"):
            ap.error(f"--modes: sleep or spin, got {mode!r}")
        print(run(a.sessions, mode, a.seconds, a.plant), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
