"""Z-width speed: serial vs the lockstep engine's two modes on one sub-grid; the paper's grid.

    python benchmarks/zwidth.py [--workers 2] [--grid [--no-batch] [--plant able]] [--write]
    python benchmarks/zwidth.py --eps --contact --write
    python benchmarks/zwidth.py --simulate          # the scheduler on a verdict oracle
    python benchmarks/zwidth.py --map damping --plant able   # one element of the page's map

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
from hule_viz.analysis.zwidth import PAPER_VALUES, LocalExecutor, ZwidthSettings, workers
from hule_viz.analysis.zwidth.search import Searcher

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
) -> dict[str, Any]:
    """One element of the page's map, as its button runs it, timed point by point (on
    ``executor``'s workers if given: the page keeps them between computations; ``start`` says
    whether they are fresh); ``lookahead``: the sweep's (None: the executor's default)."""
    from hule_viz.config import SessionConfig
    from hule_viz.plant_config import make_plant_config

    cfg = SessionConfig()
    cfg.plant = make_plant_config(plant)
    values = list(PAPER_VALUES[element])
    load0 = os.getloadavg()[0]
    cpu: list[float] = []
    points: list[float] = []
    t0 = time.perf_counter()
    out = zwidth.run_zwidth_session(
        cfg, element, values, workers=workers, use_cache=False, executor=executor,
        lookahead=lookahead, settings=ZwidthSettings(criteria=zwidth.MAP_CRITERIA),
        on_point=lambda *_: points.append(time.perf_counter() - t0),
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
        "trials": n, "search_trials": searched, "cpu_per_trial_s": per,
        "floor_s": n * per / workers, "map_floor_s": searched * per / workers,
        "load_average_1min": {"before": load0, "after": os.getloadavg()[0]},
    }  # fmt: skip
    print(
        f"{element} map on the {plant} plant, {len(values)} values, {workers} workers, no cache,"
        f" {start}, look-ahead {lookahead if lookahead is not None else 'default'}:"
        f" first point {points[0]:.1f} s, map complete {points[-1]:.1f} s, sweep done"
        f" {wall:.1f} s (interval checks included); {n} trials ({searched} by the searches),"
        f" CPU {per:.3f} s per trial; floors {res['map_floor_s']:.1f} s (the searches' trials)"
        f" and {res['floor_s']:.1f} s (all) = trials x CPU per trial / workers; load average"
        f" {load0:.1f} before, {os.getloadavg()[0]:.1f} after"
    )
    return res


class _OracleExecutor:
    """Trials answered from the shipped results (a verdict threshold per value: the geometric
    middle of each final bracket) on ``workers`` simulated workers, in simulated time.

    policy "chunks": the trials queued at a flush split into one batch per worker (the sweep's
    old hand-out), a batch of n costing n x cost(n); "ranked": one trial per free worker, the
    most urgent first (the executor's hand-out now). ``flush`` advances the clock to the next
    job's end and delivers it, so the real scheduler runs unchanged.
    """

    def __init__(self, policy: str, cost: Any, workers: int = 2) -> None:
        import heapq

        self._heap = heapq
        self.policy, self.cost, self.workers = policy, cost, workers
        self.prioritized = policy == "ranked"
        self.queue: list[tuple[int, int, tuple[str, float, float], Any]] = []
        self.running: list[tuple[float, list[Any]]] = []
        self.t = self.busy = 0.0
        self.runs = self._seq = 0
        self.sizes: list[int] = []
        self.th: dict[tuple[str, float], tuple[float, float]] = {}
        self.chain: dict[tuple[str, str], int] = {}
        """(element, criterion) -> search trials it waited for, one after the other."""
        for path in sorted((ROOT / "assets" / "zwidth" / "cache").glob("hule7_*.json")):
            r = json.loads(path.read_text())["result"]
            for p in r["points"]:
                key = ("none", 0.0) if p["value"] == 0 else (r["element"], p["value"])
                self.th[key] = tuple(  # type: ignore[assignment]
                    (max(lo or 0.0, 1.0) * hi) ** 0.5 if hi else 1e9
                    for lo, hi in (p["k_max_bracket"], p["k_max_stable_bracket"])
                )

    def submit(self, s: Any, el: str, v: float, k: float, need: Any, priority: int = 0) -> Any:
        import concurrent.futures as cf

        fut: cf.Future[Any] = cf.Future()
        if priority < 1:  # a search's trial: one more link in each asking criterion's chain
            for c in need:
                self.chain[(el, c)] = self.chain.get((el, c), 0) + 1
        self._heap.heappush(self.queue, (priority, self._seq, (el, v, k), fut))
        self._seq += 1
        return fut

    def _start(self, batch: list[Any]) -> None:
        # running: no longer cancellable (as the pool's hand-out marks them)
        batch = [it for it in batch if it[3].set_running_or_notify_cancel()]
        if batch:
            d = self.cost(len(batch)) * len(batch)
            self.running.append((self.t + d, batch))
            self.busy += d
            self.runs += len(batch)
            self.sizes.append(len(batch))

    def flush(self) -> None:
        from hule_viz.analysis.zwidth import TrialResult

        if self.policy == "chunks" and self.queue:
            items = [self._heap.heappop(self.queue) for _ in range(len(self.queue))]
            n = min(self.workers, len(items))
            self.pending = getattr(self, "pending", []) + [items[i::n] for i in range(n)]
        while len(self.running) < self.workers:
            if self.policy == "chunks" and getattr(self, "pending", []):
                self._start(self.pending.pop(0))
            elif self.policy == "ranked" and self.queue:
                self._start([self._heap.heappop(self.queue)])
            else:
                break
        while self.running:
            self.running.sort(key=lambda r: r[0])
            self.t, batch = self.running.pop(0)
            live = [it for it in batch if not it[3].done()]
            for _, _, (el, v, k), fut in live:
                tp, ts = self.th[("none", 0.0) if v == 0 else (el, v)]
                fut.set_result(TrialResult(el, v, k, k <= tp, k <= ts, 0.0, 0.0, 0.0, False, "",
                                           0.0))  # fmt: skip
            if live:
                return

    def close(self) -> None:
        pass


def _rollup(pid: int) -> dict[str, int]:
    """Rss, Pss and Private_Dirty [kB] of process ``pid`` (Linux /proc)."""
    out: dict[str, int] = {}
    with open(f"/proc/{pid}/smaps_rollup") as f:
        for line in f:
            key, _, rest = line.partition(":")
            if key in ("Rss", "Pss", "Private_Dirty"):
                out[key] = int(rest.split()[0])
    return out


def worker_memory(n: int = 2) -> None:
    """Memory of a pool of ``n`` workers after one trial each: forked from the template vs
    spawned (``/proc/PID/smaps_rollup``: RSS, PSS = each shared page divided among its users,
    private dirty pages)."""
    import concurrent.futures as cf
    import dataclasses
    import multiprocessing as mp
    from multiprocessing import forkserver

    from hule_viz.analysis.zwidth.batched import batch_job
    from hule_viz.analysis.zwidth.executor import _worker_init

    s = ZwidthSettings().resolved()
    sd = dataclasses.asdict(s)
    spec = ("mass", 0.28, 5000.0, frozenset({"passive"}))
    print(f"{n} workers after one trial each (kB):")
    for method in ("forkserver", "spawn"):
        if method == "forkserver":
            if workers.start_method() != "forkserver":
                continue
            workers.wait_ready()
            ctx = workers.context()
        else:
            ctx = mp.get_context("spawn")
        with cf.ProcessPoolExecutor(n, mp_context=ctx, initializer=_worker_init) as pool:
            for f in [pool.submit(batch_job, sd, [spec]) for _ in range(n)]:
                f.result()
            pids = sorted({pool.submit(os.getpid).result() for _ in range(4 * n)})
            mem = [_rollup(p) for p in pids]
            total = {k: sum(m[k] for m in mem) for k in ("Rss", "Pss", "Private_Dirty")}
            print(f"  {method:10s} workers: RSS {total['Rss']}, PSS {total['Pss']}, private dirty"
                  f" {total['Private_Dirty']} ({len(pids)} processes)")  # fmt: skip
            if method == "forkserver":
                t = _rollup(forkserver._forkserver._forkserver_pid)  # type: ignore[attr-defined]
                print(f"  {'':10s} template: RSS {t['Rss']}, PSS {t['Pss']} (one per program)")


def simulate(workers: int) -> None:
    """The sweep's scheduler on a verdict oracle (the shipped results) in simulated time:
    trials, batch sizes, wall and worker use of the paper's grid and of each element alone,
    for the old hand-out on the old engine's cost and the ranked hand-out on the fused one."""
    old = lambda n: 0.283 + 0.377 / n  # noqa: E731 - s CPU per trial at batch n, threads mode
    flat = lambda n: 0.24  # noqa: E731 - fused mode, any batch size
    grids = {"grid": {"damping": PAPER_VALUES["damping"], "mass": PAPER_VALUES["mass"]},
             "mass": {"mass": PAPER_VALUES["mass"]},
             "damping": {"damping": PAPER_VALUES["damping"]}}  # fmt: skip
    print(f"simulated, {workers} workers, 3 interval checks per element; CPU per trial"
          " 0.283 + 0.377/n s (threads mode, batch n) or 0.24 s (fused)")  # fmt: skip
    for name, jobs in grids.items():
        chains: dict[tuple[str, str], int] = {}
        runs = (
            ("old: chunks, threads", "chunks", old, 0),
            ("ranked, fused, LA0", "ranked", flat, 0),
            ("ranked, fused, LA1 (default)", "ranked", flat, 1),
        )
        for label, policy, cost, lookahead in runs:
            ex = _OracleExecutor(policy, cost, workers)
            last: list[float] = [0.0]

            def point(
                _el: str, _p: Any, ex: _OracleExecutor = ex, last: list[float] = last
            ) -> None:
                last[0] = ex.t

            zwidth.run_sweeps(ZwidthSettings(), jobs, executor=ex, interval_points=3,
                              lookahead=lookahead, on_point=point)  # fmt: skip
            print(f"  {name:8s} {label:22s}: {ex.runs} trials, mean batch"
                  f" {ex.runs / max(1, len(ex.sizes)):.2f}, {ex.t:5.1f} s (last point at"
                  f" {last[0]:5.1f} s), workers busy"
                  f" {ex.busy / (workers * max(ex.t, 1e-9)):.0%}")  # fmt: skip
            if lookahead == 0 and policy == "ranked":
                chains = dict(ex.chain)
        (el, c), n = max(chains.items(), key=lambda kv: kv[1])
        if name != "grid":  # the page's map: its criterion alone
            for ok_first in (False, True):
                Searcher.LOOKAHEAD_OK_FIRST = ok_first
                ex = _OracleExecutor("ranked", flat, workers)
                last = [0.0]
                zwidth.run_sweeps(ZwidthSettings(criteria=zwidth.MAP_CRITERIA), jobs,
                                  executor=ex, interval_points=3, lookahead=1,
                                  on_point=lambda _e, _p, ex=ex, last=last: last.__setitem__(
                                      0, ex.t))  # fmt: skip
                order = "ok verdict's first" if ok_first else "failed verdict's first"
                print(f"  {name:8s} {'map, LA1, ' + order:22s}: {ex.runs} trials, {ex.t:5.1f} s"
                      f" (last point at {last[0]:5.1f} s = {last[0] / flat(1):.0f} trial"
                      f" times)")  # fmt: skip
            Searcher.LOOKAHEAD_OK_FIRST = True
        print(f"  {'':8s} longest chain: {el} {c}, {n} search trials one after the other"
              f" (each value's search starts from the previous one's result): the map cannot be"
              f" complete before {n} x CPU per trial = {n * flat(1):.1f} s at 0.24 s, whatever"
              f" the number of workers")  # fmt: skip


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
    if args.simulate:
        simulate(args.workers)
        return
    if args.memory:
        worker_memory(args.workers)
        return
    if args.map:
        la = args.lookahead
        if not args.cold_template:  # as on the page: the server starts the template at launch
            workers.wait_ready()
        if not args.warm:
            page_map(args.map, args.plant, args.workers, lookahead=la)
            return
        ex = LocalExecutor(args.workers, batch=True)
        try:  # the page's first computation, then a second on the same (now warm) workers
            page_map(args.map, args.plant, args.workers, ex, "cold start", la)
            page_map(args.map, args.plant, args.workers, ex, "warm workers", la)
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
