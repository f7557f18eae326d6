"""The Z-width sweep's scheduler in simulated time, and its workers' memory (the ``--simulate``
and ``--memory`` parts of ``benchmarks/zwidth.py``, which runs them).

    python benchmarks/zwidth.py --simulate     # the scheduler on a verdict oracle
    python benchmarks/zwidth.py --memory       # a pool's workers: forked vs spawned
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from hule_viz.analysis import zwidth
from hule_viz.analysis.zwidth import PAPER_VALUES, ZwidthSettings
from hule_viz.analysis.zwidth import workers as worker_procs
from hule_viz.analysis.zwidth.search import Searcher

ROOT = Path(__file__).resolve().parent.parent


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
        for el in ("damping", "mass", "tdpa"):  # the shipped results of the default settings
            pkey = zwidth.params_key(ZwidthSettings(), el, PAPER_VALUES[el])
            path = zwidth.cache_path(pkey, ROOT / "assets" / "zwidth" / "cache")
            if not path.is_file():
                continue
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


def _pid_after(seconds: float) -> int:
    """In a worker: its process id, after holding the worker ``seconds`` [s]."""
    import time

    time.sleep(seconds)
    return os.getpid()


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
            if worker_procs.start_method() != "forkserver":
                continue
            worker_procs.wait_ready()
            ctx = worker_procs.context()
        else:
            ctx = mp.get_context("spawn")
        with cf.ProcessPoolExecutor(n, mp_context=ctx, initializer=_worker_init) as pool:
            for f in [pool.submit(batch_job, sd, [spec]) for _ in range(n)]:
                f.result()
            # n tasks that each hold their worker a moment: n different processes answer
            pids = sorted({f.result() for f in [pool.submit(_pid_after, 0.5) for _ in range(n)]})
            mem = [_rollup(p) for p in pids]
            total = {k: sum(m[k] for m in mem) for k in ("Rss", "Pss", "Private_Dirty")}
            print(f"  {method:10s} workers: RSS {total['Rss']}, PSS {total['Pss']}, private dirty"
                  f" {total['Private_Dirty']} ({len(pids)} processes)")  # fmt: skip
            if method == "forkserver":
                t = _rollup(forkserver._forkserver._forkserver_pid)  # type: ignore[attr-defined]
                print(f"  {'':10s} template: RSS {t['Rss']}, PSS {t['Pss']} (one per program)")


def _map_run(
    jobs: dict[str, list[float]], workers: int, ok_first: bool
) -> tuple[float, int, float]:
    """The page's map of ``jobs`` (its criterion alone, look-ahead 1) on the oracle at 0.24 s
    per trial, the look-ahead's ok verdict first or not: (last point [s], trials, end [s])."""
    ex = _OracleExecutor("ranked", lambda n: 0.24, workers)
    last = [0.0]

    def point(_el: str, _p: Any) -> None:
        last[0] = ex.t

    Searcher.LOOKAHEAD_OK_FIRST = ok_first
    try:
        zwidth.run_sweeps(ZwidthSettings(criteria=zwidth.MAP_CRITERIA), jobs, executor=ex,
                          interval_points=3, lookahead=1, on_point=point)  # fmt: skip
    finally:
        Searcher.LOOKAHEAD_OK_FIRST = True
    return last[0], ex.runs, ex.t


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
                t_last = _map_run(jobs, workers, ok_first)
                order = "ok verdict's first" if ok_first else "failed verdict's first"
                print(f"  {name:8s} {'map, LA1, ' + order:22s}: {t_last[1]} trials,"
                      f" {t_last[2]:5.1f} s (last point at {t_last[0]:5.1f} s ="
                      f" {t_last[0] / 0.24:.0f} trial times)")  # fmt: skip
        print(f"  {'':8s} longest chain: {el} {c}, {n} search trials one after the other"
              f" (each value's search starts from the previous one's result): the map cannot be"
              f" complete before {n} x CPU per trial = {n * flat(1):.1f} s at 0.24 s, whatever"
              f" the number of workers")  # fmt: skip
