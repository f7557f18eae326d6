"""Concurrency of the HTTP API: 8 clients change parameters and read traces of the live session.

    python benchmarks/api_concurrency.py                  # 60 s, 8 clients
    python benchmarks/api_concurrency.py --seconds 15     # shorter
    python benchmarks/api_concurrency.py --record         # also record it, then replay --check
    python benchmarks/api_concurrency.py --rate 10        # each client 10 rounds/s (a slider)

The live session runs in real time (LiveRuntime, 1 kHz) and the API is served by uvicorn in the
same process, as ``hule-viz serve`` does. Each client is its own process and owns one parameter
(k_e, b_e, m_d, f_d, t_f, gamma, K_d, B_d): it loops PATCH (a new value, checked in the
answer), GET trace (the last second, every 10th row), and every 5th round GET params (its own
value must still be the one it last wrote); as fast as answers come, or ``--rate`` rounds per
second. Prints (and with --json, one JSON object):

- requests per kind, errors (non-2xx answers or exceptions), latency median / p95 / max [ms];
- lost updates: answers or reads that did not show a client's own last write, and, at the end,
  parameters whose final value is not the last one written;
- the live session: real-time factor (sim time advanced / wall time), tick lateness median /
  p99 / p99.9 / max [ms] over every tick of the run, and wall time dropped [s];
- with --record: events in the recording (must equal the PATCHes) and the replay check.
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing as mp
import queue
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PARAMS = ("k_e", "b_e", "m_d", "f_d", "t_f", "gamma", "K_d", "B_d")
"""One parameter per client, cycled through values that keep the wall contact stable."""


def value_for(name: str, i: int) -> Any:
    """The i-th value client ``name`` writes (all distinct in a cycle of 97)."""
    u = (i % 97) / 96.0
    if name == "k_e":
        return 500.0 + 1500.0 * u  # [N/m]
    if name == "b_e":
        return 1.0 + 19.0 * u  # [Ns/m]
    if name == "m_d":
        return 0.05 + 0.25 * u  # [kg]
    if name == "f_d":
        return 2.0 * u  # [N]
    if name == "t_f":
        return 4.0 + 2.0 * u  # [s]
    if name == "gamma":
        return 5.0 + 15.0 * u  # [-]
    if name == "K_d":
        return [v * (0.8 + 0.4 * u) for v in (200.0, 200.0, 100.0, 100.0, 100.0, 100.0)]
    return [40.0 * (0.8 + 0.4 * u)] * 6  # B_d


def client(url: str, name: str, seconds: float, rate: float, out: Any, ready: Any, go: Any) -> None:
    import httpx

    lat: dict[str, list[float]] = {"patch": [], "trace": [], "params": []}
    errors: list[str] = []
    lost: list[str] = []
    last: Any = None
    i = 0
    with httpx.Client(base_url=url, timeout=10.0) as c:
        c.get("/api/health")
        ready.put(name)
        go.wait()
        deadline = time.monotonic() + seconds
        next_round = time.monotonic()

        def timed(kind: str, method: str, path: str, **kw: Any) -> Any:
            t0 = time.perf_counter()
            try:
                r = c.request(method, path, **kw)
            except httpx.HTTPError as exc:
                errors.append(f"{kind}: {type(exc).__name__}: {exc}")
                return None
            lat[kind].append((time.perf_counter() - t0) * 1e3)
            if r.status_code // 100 != 2:
                errors.append(f"{kind}: {r.status_code} {r.text[:120]}")
                return None
            return r

        while time.monotonic() < deadline:
            if rate > 0:  # a person dragging a slider: `rate` rounds per second
                next_round += 1.0 / rate
                time.sleep(max(0.0, next_round - time.monotonic()))
            value = value_for(name, i)
            r = timed("patch", "PATCH", "/api/sessions/live/params", json={name: value})
            if r is not None:
                last = value
                if r.json()[name] != value:
                    lost.append(f"PATCH {name}={value!r} answered {r.json()[name]!r}")
            timed("trace", "GET", "/api/sessions/live/trace", params={"seconds": 1, "decimate": 10})
            if i % 5 == 4:
                r = timed("params", "GET", "/api/sessions/live/params")
                if r is not None and last is not None and r.json()[name] != last:
                    lost.append(f"GET params: {name} = {r.json()[name]!r}, last written {last!r}")
            i += 1
    out.put({"name": name, "lat": lat, "errors": errors, "lost": lost, "last": last, "rounds": i})


def _pct(x: list[float], q: float) -> float:
    if not x:
        return 0.0
    s = sorted(x)
    return s[min(len(s) - 1, round(q * (len(s) - 1)))]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measurement time [s]")
    parser.add_argument(
        "--clients", type=int, default=8, help="client processes (<= 8; 0: the loop alone)"
    )
    parser.add_argument("--controller", default="vdc", help="controller of the live session")
    parser.add_argument(
        "--rate",
        type=float,
        default=0.0,
        help="rounds per second per client (0: as fast as the server answers)",
    )
    parser.add_argument("--record", action="store_true", help="record, then replay --check")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)

    from hule_viz.config import SessionConfig
    from hule_viz.recording import Recorder, replay
    from hule_viz.server.api import ApiServer, create_app
    from hule_viz.server.runtime import LiveRuntime
    from hule_viz.session import Session

    names = PARAMS[: max(0, min(len(PARAMS), args.clients))]  # 0: the loop alone (baseline)
    ctx = mp.get_context("spawn")  # clients start clean, not as copies of this process
    out: Any = ctx.Queue()
    tmp = Path(tempfile.mkdtemp(prefix="hule-api-bench-"))
    runtime = LiveRuntime(Session(SessionConfig(controller=args.controller)), realtime=True)
    runtime.start()
    server = ApiServer(create_app(runtime, recordings_dir=tmp), port=0).start()
    rec = Recorder(tmp) if args.record else None
    if rec is not None:
        rec.start("bench", runtime, source="api")
    time.sleep(1.0)  # settle
    ready: Any = ctx.Queue()
    go = ctx.Event()
    procs = [
        ctx.Process(target=client, args=(server.url, n, args.seconds, args.rate, out, ready, go))
        for n in names
    ]
    for p in procs:
        p.start()
    for _ in procs:
        ready.get(timeout=60)  # all imported and connected
    samples: list[dict[str, Any]] = []
    st0 = runtime.state()
    t0 = time.perf_counter()
    go.set()
    results: list[dict[str, Any]] = []
    while not procs and time.perf_counter() - t0 < args.seconds:
        time.sleep(0.5)
        samples.append(runtime.state())
    while len(results) < len(procs) and time.perf_counter() - t0 < args.seconds + 60:
        try:
            results.append(out.get(timeout=0.5))
        except queue.Empty:
            samples.append(runtime.state())
    wall = time.perf_counter() - t0
    st1 = runtime.state()
    ticks = runtime.lateness(min(int(wall / runtime.T), 65_000)) * 1e3  # [ms], this window
    import httpx

    final = httpx.get(f"{server.url}/api/sessions/live/params", timeout=10).json()
    rec_path = rec.stop() if rec is not None else None
    for p in procs:
        p.join()
    server.stop()
    runtime.stop()

    lat: dict[str, list[float]] = {"patch": [], "trace": [], "params": []}
    errors: list[str] = []
    lost: list[str] = []
    for r in results:
        for k, v in r["lat"].items():
            lat[k] += v
        errors += r["errors"]
        lost += r["lost"]
        if r["last"] is not None and final[r["name"]] != r["last"]:
            lost.append(f"final {r['name']} = {final[r['name']]!r}, last written {r['last']!r}")
    rtf_samples = [s["realtime_factor"] for s in samples if s.get("realtime_factor")]
    report: dict[str, Any] = {
        "seconds": args.seconds,
        "clients": len(names),
        "rate_per_client": args.rate,
        "controller": args.controller,
        "runtime_process": bool(getattr(runtime, "process", False)),
        "requests": {k: len(v) for k, v in lat.items()},
        "requests_per_s": sum(len(v) for v in lat.values()) / wall,
        "latency_ms": {
            k: {
                "median": statistics.median(v) if v else 0.0,
                "p95": _pct(v, 0.95),
                "max": max(v, default=0.0),
            }
            for k, v in lat.items()
        },
        "errors": len(errors),
        "error_examples": errors[:5],
        "lost_updates": len(lost),
        "lost_examples": lost[:5],
        "live": {
            "sim_time_advanced_s": st1["t"] - st0["t"],
            "wall_time_s": wall,
            "realtime_factor": (st1["t"] - st0["t"]) / wall,
            "realtime_factor_min_sampled": min(rtf_samples, default=0.0),
            "ticks_measured": len(ticks),
            "lateness_median_ms": float(np.median(ticks)) if len(ticks) else 0.0,
            "lateness_p99_ms": float(np.percentile(ticks, 99)) if len(ticks) else 0.0,
            "lateness_p999_ms": float(np.percentile(ticks, 99.9)) if len(ticks) else 0.0,
            "lateness_max_ms": float(ticks.max()) if len(ticks) else 0.0,
            "ticks_late_over_1ms": int((ticks > 1.0).sum()),
            "dropped_s": st1.get("dropped_s", 0.0) - st0.get("dropped_s", 0.0),
            "diverged": st1.get("diverged"),
            "scheduling": st1.get("priority", "?"),
        },
    }
    if rec_path is not None:
        from hule_viz.recording import load

        recording = load(rec_path)
        res = replay(recording)
        report["recording"] = {
            "file_mb": rec_path.stat().st_size / 1e6,
            "rows": recording.header["rows"],
            "events": recording.header["events"],
            "set_params_events": sum(1 for e in recording.events if e["kind"] == "set_params"),
            "replay_exact": res.exact,
            "replay_passed": res.passed,
            "replay_wall_s": res.wall_time_s,
        }
    if args.json:
        print(json.dumps(report))
        return 0
    live = report["live"]
    where = "process" if report["runtime_process"] else "thread"
    print(f"{len(names)} clients x {args.seconds:g} s against the live session "
          f"({args.controller}, loop in a {where})")  # fmt: skip
    print(f"  requests: {report['requests']}  ({report['requests_per_s']:.0f}/s)")
    for k, v in report["latency_ms"].items():
        print(f"  {k:6s} latency: median {v['median']:.1f} ms, p95 {v['p95']:.1f} ms, "
              f"max {v['max']:.1f} ms")  # fmt: skip
    print(f"  errors: {report['errors']}  {report['error_examples']}")
    print(f"  lost updates: {report['lost_updates']}  {report['lost_examples']}")
    print(
        f"  live: {live['sim_time_advanced_s']:.2f} s simulated in {live['wall_time_s']:.2f} s "
        f"(real-time factor {live['realtime_factor']:.4f}, lowest 1 s sample "
        f"{live['realtime_factor_min_sampled']:.3f}; loop scheduling: {live['scheduling']})"
    )
    print(f"  tick lateness over {live['ticks_measured']} ticks: median "
          f"{live['lateness_median_ms']:.3f} ms, p99 {live['lateness_p99_ms']:.2f} ms, p99.9 "
          f"{live['lateness_p999_ms']:.2f} ms, max {live['lateness_max_ms']:.2f} ms; "
          f"{live['ticks_late_over_1ms']} ticks > 1 ms; "
          f"dropped {live['dropped_s']:.3f} s")  # fmt: skip
    if "recording" in report:
        r = report["recording"]
        print(f"  recording: {r['rows']} rows, {r['events']} events ({r['set_params_events']} "
              f"set_params = PATCHes {report['requests']['patch']}), {r['file_mb']:.1f} MB; "
              f"replay exact: {r['replay_exact']} ({r['replay_wall_s']:.1f} s)")  # fmt: skip
    return 0 if report["errors"] == 0 and report["lost_updates"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
