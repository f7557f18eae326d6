"""Z-width speed: serial vs the lockstep engine's two modes on one sub-grid; the paper's grid.

    python benchmarks/zwidth.py [--workers 2] [--grid [--no-batch] [--plant able]] [--write]
    python benchmarks/zwidth.py --eps --contact --write
    python benchmarks/zwidth.py --simulate          # the scheduler on a verdict oracle
    python benchmarks/zwidth.py --map damping --plant able   # one element of the page's map
    python benchmarks/zwidth.py --map mass --coarse 0.1      # the map coarse to fine

Without flags: the sub-grid b_e = 0, 30, 60 Ns/m and m_d = 0.28, 1.4 kg run three times from a
cold start, each with ``--workers`` processes: serially (one ``session.run()`` per trial), by
the lockstep engine (:mod:`hule_viz.batch`) in its ``threads`` mode (``mujoco.batch.Batch``, a
Python round trip per period) and in its ``fused`` mode (the default: the periods in compiled
code that also calls MuJoCo); prints the wall time, trials, trials per second and CPU per
trial of each, the wall ratios, and whether the results are identical (they must be).

--grid      the paper's grid: b_e = 0..60 Ns/m step 5 and m_d = 0..1.68 kg step 0.14 (26 values,
            the value 0 shared by both elements) in one sweep, from a cold start, with the interval
            check at 3 values per element; prints the k_max tables, the number of trials, the mean
            trial time, the wall time and the floor (trials x CPU per trial / workers), with the
            machine's load average beside it. --plant able: the same on the able plant.

--map EL    one element of the page's map as the page computes it (``run_zwidth_session`` on
            the session settings of a fresh page, ``--plant`` ideal or able, the paper's values, the
            criterion the map draws (``MAP_CRITERIA``), no cache, ``--workers``): when the first
            point arrives, when the map is complete (its last point: the page's curve is whole)
            and when the sweep ends (the interval checks run after the searches), with the
            trials and the floor (trials x CPU / workers). The workers are forked from a
            warm template process (hule_viz.analysis.zwidth.workers), which the server starts
            at launch: the benchmark waits for it first, unless --cold-template.
            --warm: twice on the same worker processes, as the page keeps them (the second
            computation starts on workers that hold its settings' snapshot).
--simulate  the sweep's real scheduler on a verdict oracle (each value's verdict threshold
            from the shipped results; it reproduces their trial counts per value exactly) in
            simulated time with a CPU-per-trial model: the old hand-out (a batch per worker
            per flush) on the threads mode's cost vs the ranked hand-out on the fused mode's,
            and the idle-only look-ahead; trials, mean batch size, wall and worker use.
--memory    RSS, PSS and private memory of a pool's workers after a trial each, forked from
            the template vs spawned, and the template's own.
--write     (with --grid) store the results in the bundled cache (``hule-viz zwidth`` and the
            web page then read them) and write assets/zwidth/ (JSON, CSV, PNG per element) and
            docs/figures/zwidth.png.
--eps       k_max vs the passivity tolerance eps at a few values (docs/figures/zwidth_eps.png
            with --write).
--contact   the Fig. 4b-c runs (k_e = 2500 N/m, t_f = 5 s: no element, b_e = 5 Ns/m,
            m_d = 0.14 kg) and the same at k_e = 20000 N/m (docs/figures/contact_*.png).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hule_viz.analysis import zwidth
from hule_viz.analysis.zwidth import PAPER_VALUES, LocalExecutor, ZwidthSettings
from hule_viz.analysis.zwidth import workers as worker_procs

ROOT = Path(__file__).resolve().parent.parent

SUB_GRID = {"damping": [0.0, 30.0, 60.0], "mass": [0.28, 1.4]}
"""The sub-grid of the serial vs batched comparison."""


def _bar(label: str) -> tuple[Any, Any]:
    bar = tqdm(total=1000, desc=label, bar_format="{desc} {bar} {percentage:5.1f} % {elapsed}")

    def update(frac: float) -> None:
        n = round(1000 * frac)
        if n > bar.n:
            bar.update(n - bar.n)

    return bar, update


def _sweep(
    settings: ZwidthSettings,
    workers: int,
    jobs: dict[str, list[float]],
    interval_points: int,
    batch: bool,
    label: str,
    lookahead: int | None = None,
    mode: str = "auto",
) -> tuple[dict[str, dict[str, Any]], float, list[float]]:
    """(results, wall [s], CPU of every trial run [s], look-ahead ones included); mode: the
    lockstep engine's (hule_viz.batch.run_sessions)."""
    bar, update = _bar(label)
    cpu: list[float] = []
    ex = LocalExecutor(workers, batch=batch, mode=mode)
    t0 = time.perf_counter()
    try:
        out = zwidth.run_sweeps(
            settings, jobs, progress=update, interval_points=interval_points, executor=ex,
            lookahead=lookahead, on_trial=lambda r: cpu.append(r.extra["cpu_s"]),
        )  # fmt: skip
    finally:
        bar.close()
        ex.close()
    return out, time.perf_counter() - t0, cpu


def compare(workers: int) -> None:
    """Serial vs the engine's threads and fused modes on :data:`SUB_GRID`, cold starts."""
    load0 = os.getloadavg()[0]
    rows = []
    # the reference: one session.run() per trial (the sweep before batching)
    for batch, mode in ((False, "auto"), (True, "threads"), (True, "fused")):
        label = mode if batch else "serial"
        out, wall, cpu = _sweep(ZwidthSettings(), workers, SUB_GRID, 0, batch, label, 0, mode)
        rows.append((label, out, wall, cpu))
    print(f"\nsub-grid {SUB_GRID}, {workers} worker process(es), cold start")
    for label, out, wall, cpu in rows:
        n = len(cpu)
        used = sum(p["trials"] for r in out.values() for p in r["points"])
        print(f"  {label:>11}: {wall:6.1f} s wall, {n} trials run ({used} asked by the searches,"
              f" the rest look-ahead), {n / wall:5.2f} trials/s, CPU {sum(cpu) / n:.3f} s per"
              f" trial, {sum(cpu):.1f} s in all")  # fmt: skip
    (_, a, wa, _), *others = rows
    same = all(o[el]["points"] == a[el]["points"] for _, o, _, _ in others for el in SUB_GRID)
    ratios = ", ".join(f"{label} {wa / w:.2f}" for label, _, w, _ in others)
    print(
        f"  serial / other wall: {ratios}; identical results: {same};"
        f" load average {load0:.1f} before, {os.getloadavg()[0]:.1f} after"
    )


def grid(
    settings: ZwidthSettings,
    workers: int,
    jobs: dict[str, list[float]] | None = None,
    interval_points: int = 3,
    batch: bool = True,
) -> tuple[dict[str, dict[str, Any]], float]:
    """The paper's grid (both elements, one sweep): tables, trials, wall time and its floor."""
    load0 = os.getloadavg()[0]
    jobs = jobs or {"damping": PAPER_VALUES["damping"], "mass": PAPER_VALUES["mass"]}
    label = "grid " + ("batched" if batch else "serial")
    out, wall, cpus = _sweep(settings, workers, jobs, interval_points, batch, label)
    for r in out.values():
        print(zwidth.format_result(r))
    r0 = next(iter(out.values()))
    n = len(cpus)
    nv = len({v for vals in jobs.values() for v in vals})
    cpu = sum(cpus) / max(1, n)
    per = {el: [p["trials"] for p in r["points"]] for el, r in out.items()}
    print(f"\ntrials per value (both criteria): {per}")
    print(
        f"{nv} distinct values: {wall:.1f} s wall with {workers} workers, {n} trials"
        f" ({n / nv:.1f} per value, {n / wall:.2f} trials/s); mean trial"
        f" {r0['trial_time_s']:.2f} s wall, {cpu:.3f} s CPU; floor {n * cpu / workers:.1f} s"
        f" (trials x CPU per trial / workers, on idle cores); load average {load0:.1f} before,"
        f" {os.getloadavg()[0]:.1f} after"
    )
    return out, wall


def write(out: dict[str, dict[str, Any]]) -> None:
    from hule_viz.analysis.plots import plot_zwidth

    for el, r in out.items():
        key = zwidth.params_key(ZwidthSettings(), el, PAPER_VALUES[el])
        r = dict(r, cache="miss", workers=None)
        path = zwidth.cache_store(key, r, ROOT / "assets" / "zwidth" / "cache")
        print("cached:", path.relative_to(ROOT))
        print("wrote:", zwidth.write_outputs(r, ROOT / "assets" / "zwidth"))
    print("wrote:", plot_zwidth(out, ROOT / "docs" / "figures" / "zwidth.png").relative_to(ROOT))


def eps_study(workers: int, do_write: bool) -> None:
    from hule_viz.analysis.plots import plot_eps_sensitivity

    tolerances = [(0.0, 0.0), (0.0, 1e-5), (0.005, 1e-5), (0.02, 1e-5), (0.05, 1e-5), (0.1, 1e-5)]
    jobs = {"damping": [0.0, 30.0, 60.0], "mass": [0.14, 0.28]}
    t0 = time.perf_counter()
    rows = zwidth.eps_sensitivity(jobs, tolerances, workers=workers)
    print("\nk_max [N/m] vs the passivity tolerance eps = max(eps_min, fraction x E_peak)")
    heads = " ".join(f"{f:g}/{m:g}".rjust(11) for f, m in tolerances)
    print(f"{'value':>16} {heads}   (fraction/eps_min [J])")
    for el, vals in jobs.items():
        for v in vals:
            ks = [r["k_max"] for r in rows if r["element"] == el and r["value"] == v]
            unit = zwidth.ELEMENT_PARAM[el]
            print(f"{unit[0] + ' = ' + format(v, 'g'):>16} " + " ".join(f"{k:>11.5g}" for k in ks))
    print(f"({time.perf_counter() - t0:.1f} s)")
    if do_write:
        out = ROOT / "assets" / "zwidth" / "eps_sensitivity.json"
        out.write_text(json.dumps(rows, indent=1))
        print("wrote:", plot_eps_sensitivity(rows, ROOT / "docs" / "figures" / "zwidth_eps.png"))


def contact(do_write: bool) -> None:
    from hule_viz.analysis.plots import plot_contact_compare
    from hule_viz.config import SessionConfig
    from hule_viz.session import Session

    for k_e in (2500.0, 20000.0):
        runs = []
        for label, el, kw in (("no element", "none", {}), ("b_e = 5 Ns/m", "damping", {"b_e": 5.0}),
                              ("m_d = 0.14 kg", "mass", {"m_d": 0.14})):  # fmt: skip
            cfg = SessionConfig(scenario="wall", t_f=5.0)
            cfg.controller = zwidth.default_controller()  # type: ignore[assignment]
            cfg.env.k_e, cfg.env.element = k_e, el  # type: ignore[assignment]
            for k, v in kw.items():
                setattr(cfg.env, k, v)
            s = Session(cfg)
            r = s.run()
            print(f"k_e = {k_e:g} N/m, {label:>14}: passive {r['passive']}, stable {r['stable']},"
                  f" E_c_min {r['E_c_min']:.3g} J (eps {r['eps']:.3g} J), f_max {r['f_max']:.3g} N,"
                  f" {r['stability']}")  # fmt: skip
            runs.append((label, s))
        if do_write:
            path = ROOT / "docs" / "figures" / f"contact_{k_e:g}.png"
            print("wrote:", plot_contact_compare(runs, path).relative_to(ROOT))


def page_map(
    element: str,
    plant: str,
    workers: int,
    executor: LocalExecutor | None = None,
    start: str = "cold start",
    lookahead: int | None = None,
    coarse: float = 0.0,
) -> dict[str, Any]:
    """One element of the page's map, as its button runs it, timed point by point (on
    ``executor``'s workers if given: the page keeps them between computations; ``start`` says
    whether they are fresh); ``lookahead``: the sweep's (None: the executor's default);
    ``coarse``: coarse to fine (the time when every value's band is within it is printed)."""
    from hule_viz.config import SessionConfig
    from hule_viz.plant_config import make_plant_config

    cfg = SessionConfig()
    cfg.plant = make_plant_config(plant)
    values = list(PAPER_VALUES[element])
    load0 = os.getloadavg()[0]
    cpu: list[float] = []
    points: list[float] = []
    bands: list[float] = []
    t0 = time.perf_counter()
    out = zwidth.run_zwidth_session(
        cfg, element, values, workers=workers, use_cache=False, executor=executor,
        lookahead=lookahead, settings=ZwidthSettings(criteria=zwidth.MAP_CRITERIA, coarse=coarse),
        on_point=lambda *_: points.append(time.perf_counter() - t0),
        on_band=lambda p: bands.append(time.perf_counter() - t0) if p["resolution"] > 0.02 else 0,
        on_trial=lambda r: cpu.append(r.extra["cpu_s"]),
    )  # fmt: skip
    wall = time.perf_counter() - t0
    n = len(cpu)
    per = sum(cpu) / max(1, n)
    searched = sum(p["trials"] for p in out["points"])
    res = {
        "element": element, "plant": plant, "workers": workers, "values": len(values),
        "start": start, "lookahead": lookahead,
        "first_point_s": points[0], "map_complete_s": points[-1], "wall_s": wall,
        "coarse": coarse, "coarse_complete_s": bands[-1] if bands else None,
        "trials": n, "search_trials": searched, "cpu_per_trial_s": per,
        "floor_s": n * per / workers, "map_floor_s": searched * per / workers,
        "load_average_1min": {"before": load0, "after": os.getloadavg()[0]},
    }  # fmt: skip
    print(
        f"{element} map on the {plant} plant, {len(values)} values, {workers} workers, no cache,"
        f" {start}, look-ahead {lookahead if lookahead is not None else 'default'}:"
        + (f" every value within {coarse:g} at {bands[-1]:.1f} s," if bands else "")
        + f" first point {points[0]:.1f} s, map complete {points[-1]:.1f} s, sweep done"
        f" {wall:.1f} s (interval checks included); {n} trials ({searched} by the searches),"
        f" CPU {per:.3f} s per trial; floors {res['map_floor_s']:.1f} s (the searches' trials)"
        f" and {res['floor_s']:.1f} s (all) = trials x CPU per trial / workers; load average"
        f" {load0:.1f} before, {os.getloadavg()[0]:.1f} after"
    )
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--eps", action="store_true")
    ap.add_argument("--contact", action="store_true")
    ap.add_argument("--grid", action="store_true", help="time the paper's grid")
    ap.add_argument("--batch", action=argparse.BooleanOptionalAction, default=True,
                    help="the grid's trials in lockstep batches (default) or serially")  # fmt: skip
    ap.add_argument("--checks", type=int, default=3, help="interval checks per element")
    ap.add_argument("--plant", default="ideal", help="plant profile of the grid (ideal, able)")
    ap.add_argument("--map", choices=sorted(PAPER_VALUES), default=None,
                    help="one element of the page's map, timed point by point")  # fmt: skip
    ap.add_argument(
        "--lookahead",
        type=int,
        default=None,
        help="with --map: the sweep's look-ahead depth (default: the executor's)",
    )
    ap.add_argument("--coarse", type=float, default=0.0,
                    help="with --map: coarse to fine, every value first to this")  # fmt: skip
    ap.add_argument("--cold-template", action="store_true",
                    help="with --map: do not wait for the workers' template first (it starts"
                    " with the first pool, as a command that sweeps at once)")  # fmt: skip
    ap.add_argument("--warm", action="store_true",
                    help="with --map: twice on the same workers, as the page computes")  # fmt: skip
    ap.add_argument(
        "--memory",
        action="store_true",
        help="memory of a pool's workers, forked from the template vs spawned",
    )
    ap.add_argument("--simulate", action="store_true",
                    help="the scheduler on a verdict oracle, simulated time")  # fmt: skip
    args = ap.parse_args()
    if args.write and not (args.grid or args.eps or args.contact):
        ap.error("--write needs --grid, --eps or --contact")
    if args.write and args.plant != "ideal":
        ap.error("--write stores the standard (ideal plant) results only")
    if args.simulate or args.memory:
        from zwidth_sched import simulate, worker_memory  # this folder (a script's first path)

        if args.simulate:
            simulate(args.workers)
        if args.memory:
            worker_memory(args.workers)
        return
    if args.map:
        la = args.lookahead
        if not args.cold_template:  # as on the page: the server starts the template at launch
            worker_procs.wait_ready()
        if not args.warm:
            page_map(args.map, args.plant, args.workers, lookahead=la, coarse=args.coarse)
            return
        ex = LocalExecutor(args.workers, batch=True)
        try:  # the page's first computation, then a second on the same (now warm) workers
            page_map(args.map, args.plant, args.workers, ex, "cold start", la, args.coarse)
            page_map(args.map, args.plant, args.workers, ex, "warm workers", la, args.coarse)
        finally:
            ex.close()
        return
    if args.grid:
        settings = ZwidthSettings()
        if args.plant != "ideal":
            from hule_viz.config import SessionConfig
            from hule_viz.plant_config import make_plant_config

            cfg = SessionConfig()
            cfg.plant = make_plant_config(args.plant)
            settings = zwidth.settings_for_session(cfg)
        out, _ = grid(settings, args.workers, interval_points=args.checks,
                      batch=args.batch)  # fmt: skip
        if args.write:
            write(out)
    elif not (args.eps or args.contact):
        compare(args.workers)
    if args.eps:
        eps_study(args.workers, args.write)
    if args.contact:
        contact(args.write)


if __name__ == "__main__":
    main()
