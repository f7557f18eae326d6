"""Soak test of ``hule-viz serve``, and the per-client capacity of this machine.

    python benchmarks/soak.py                      # 30 minutes, four browsers, an API client
    python benchmarks/soak.py --minutes 3
    python benchmarks/soak.py --capacity           # per-client mode: sessions held in real time
    python benchmarks/soak.py --classroom 3 --window 1800   # a class, 30 min: soak_classroom.py

**Soak** (default). The server (the page, the shared live session, the API) runs in a child process
of this script, as ``hule-viz serve`` runs it. Four headless Chromium pages join and leave on a
schedule (page i is open during seconds [20 i, 20 i + 80) of every 120 s: two to four pages at once,
each leaving and joining again every two minutes) and an API client changes a live parameter every 2
s (``PATCH /api/sessions/live/params``) and reads it back. Printed: resident memory of the server
(its own process, and with its runtime process) at the start and the end; per minute (the last one
may be shorter), the tick lateness p99 and max of the real- time loop (every tick of that minute),
the wall-clock time it dropped, the pages open, the memory; errors (the server's ERROR log records,
the pages' JavaScript errors, API answers other than 2xx) and dropped messages (API changes the
session did not show when read back, wall-clock time the loop dropped, page websockets closed by the
server). **Start** of the memory figures is the server's ready point: the child's "ready" report,
sent once :meth:`hule_viz.server.app.ServeApp.start` returned (runtime process forked and stepping,
trace rings committed, Viser, viewer and API up), before any page or API request. **End**: after the
last page closed and the API client stopped. RSS is summed over the server and its runtime process
(pages both map, the 27 MiB trace ring, count twice); PSS splits shared pages between them. Nothing
subtracted, no collection forced. ``--memlog FILE``: :mod:`hule_viz.server.memlog`.

**Capacity** (``--capacity``). The server runs in per-client mode
(:class:`hule_viz.server.clients.ClientSessions`, each session's loop its own SCHED_FIFO child
process, playing the wall scenario on repeat); k page clients connect one after another (plain
websocket clients that receive every frame a browser would get and render nothing: the browsers of a
class run on the students' machines, not the server's). After each join it waits ``--settle`` s and
measures ``--window`` s: the worst session's tick lateness p99. It stops at the first k whose worst
p99 reaches 1 ms (or ``--max-sessions``) and prints the largest k that held, with the bare 1 kHz
loop floor of this machine measured beforehand (as benchmarks/realtime.py does)."""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.realtime import bare_baseline, free_port, stats_ms  # noqa: E402
from benchmarks.soak_classroom import first_message  # noqa: E402
from hule_viz.server.memlog import MemLog, start_tracing  # noqa: E402
from tests._chromium import CHROMIUM, CHROMIUM_ARGS  # noqa: E402

PERIOD_S = 120.0
"""The browsers' schedule repeats every 2 minutes [s]."""
PAGES = 4


def present(i: int, t: float) -> bool:
    """Page ``i`` is open at ``t`` [s] of the soak."""
    return (t % PERIOD_S - 20.0 * i) % PERIOD_S < 80.0


# ---------------------------------------------------------------------------- the server child
class _ErrorCounter(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.n = 0
        self.last = ""

    def emit(self, record: logging.LogRecord) -> None:
        self.n += 1
        self.last = record.getMessage()[:200]


def _lines(fd: int) -> Any:
    """Lines read from ``fd`` with os.read, not through ``sys.stdin``: a runtime process forked
    while this thread blocks in ``sys.stdin`` would hang closing it (multiprocessing closes the
    child's stdin, whose lock the blocked reader holds)."""
    buf = b""
    while True:
        chunk = os.read(fd, 4096)
        if not chunk:
            return
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            yield line.decode()


def _child(args: argparse.Namespace) -> int:
    """The server: answers one JSON line per line read on stdin ("report" or "stop")."""
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    if args.memlog_trace:
        start_tracing()
    errors = _ErrorCounter()
    logging.getLogger().addHandler(errors)
    out = sys.stdout
    sys.stdout = sys.stderr  # Viser's banner
    if args.child == "soak":
        from hule_viz.server.app import ServeApp

        app = ServeApp("127.0.0.1", args.port, args.api_port)
        app.start()
        runtimes = lambda: {"live": app.runtime}  # noqa: E731
        stop = app.stop
    else:
        import copy

        import viser

        from hule_viz.config import SessionConfig
        from hule_viz.server.clients import ClientSessions
        from hule_viz.session import Session

        server = viser.ViserServer(host="127.0.0.1", port=args.port, verbose=False)
        cfg = SessionConfig().validate()
        manager = ClientSessions(
            server, lambda: Session(copy.deepcopy(cfg), live=True),
            max_clients=args.max_sessions, grace_s=5.0,
        )  # fmt: skip
        manager.start()
        runtimes = manager.runtimes

        def stop() -> None:
            manager.stop()
            server.stop()

    marks: dict[str, int] = {}
    chunks: dict[str, list[np.ndarray]] = {}
    lock = threading.Lock()
    done = threading.Event()

    def sample() -> None:
        """Every tick's lateness, read every 2 s (well inside the ring's minute)."""
        with lock:
            for sid, rt in runtimes().items():
                n = rt.ticks
                since = n - marks.get(sid, 0)
                marks[sid] = n
                chunks.setdefault(sid, []).append(rt.lateness(max(0, since)))

    def sampler() -> None:
        while not done.wait(2.0):
            sample()

    threading.Thread(target=sampler, name="soak-sampler", daemon=True).start()
    if args.memlog and args.child == "soak":
        memlog = MemLog(args.memlog, app.server, done, trace=args.memlog_trace)
        threading.Thread(target=memlog.run, name="soak-memlog", daemon=True).start()
    print(json.dumps({"ready": True, "pid": os.getpid()}), file=out, flush=True)
    for line in _lines(0):
        if line.strip() == "stop":
            break
        sample()
        rep: dict[str, Any] = {"errors": errors.n, "last_error": errors.last, "sessions": {}}
        with lock:
            taken = {sid: np.concatenate(c) if c else np.zeros(0) for sid, c in chunks.items()}
            chunks.clear()
        for sid, rt in runtimes().items():
            st = rt.published
            rep["sessions"][sid] = {
                **stats_ms(taken.get(sid, np.zeros(0))), "dropped_s": float(st["dropped_s"]),
                "t": float(st["t"]), "ticks_total": rt.ticks,
                "params": {k: st["params"][k] for k in ("k_e", "b_e", "m_d", "element")},
                "child_pid": rt._proc.pid if rt._proc is not None else None,
            }  # fmt: skip
        print(json.dumps(rep), file=out, flush=True)
    done.set()
    stop()
    print(json.dumps({"stopped": True}), file=out, flush=True)
    return 0


class Server:
    """The server child process and its report pipe."""

    def __init__(self, kind: str, max_sessions: int = 16, extra: tuple[str, ...] = ()) -> None:
        self.port, self.api_port = free_port(), free_port()
        cmd = [sys.executable, __file__, "--child", kind, "--port", str(self.port), "--api-port",
               str(self.api_port), "--max-sessions", str(max_sessions), *extra]  # fmt: skip
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1
        )
        assert self.proc.stdout is not None
        first = json.loads(self.proc.stdout.readline())
        assert first.get("ready"), first
        self.url = f"http://127.0.0.1:{self.port}"
        self.api = f"http://127.0.0.1:{self.api_port}"

    def report(self) -> dict[str, Any]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write("report\n")
        self.proc.stdin.flush()
        rep: dict[str, Any] = json.loads(self.proc.stdout.readline())
        return rep

    def rss_mb(self) -> dict[str, float]:
        import psutil

        p = psutil.Process(self.proc.pid)
        procs = [p, *p.children(recursive=True)]
        own = p.memory_info().rss / 2**20
        tree = own + sum(c.memory_info().rss for c in procs[1:]) / 2**20
        pss = sum(getattr(c.memory_full_info(), "pss", 0.0) for c in procs) / 2**20
        return {"server_mb": own, "with_children_mb": tree, "with_children_pss_mb": pss}

    def stop(self) -> None:
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write("stop\n")
            self.proc.stdin.flush()
            self.proc.wait(timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()


# ---------------------------------------------------------------------------- the API client
class ApiClient(threading.Thread):
    """Changes a live parameter every ``period`` s and reads it back."""

    def __init__(self, base: str, period: float = 2.0) -> None:
        super().__init__(name="soak-api", daemon=True)
        self.base = base
        self.period = period
        self.stop_event = threading.Event()
        self.changes = 0
        self.errors = 0
        self.not_applied = 0
        self.last_error = ""

    def _call(self, method: str, path: str, body: dict[str, Any] | None = None) -> Any:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})  # fmt: skip
        with urllib.request.urlopen(req, timeout=10) as r:
            return json.loads(r.read())

    def run(self) -> None:
        k = 0
        while not self.stop_event.wait(self.period):
            k += 1
            change = (
                {"k_e": 1000.0 + 50.0 * (k % 10)}
                if k % 2
                else {"b_e": float(k % 7), "element": ("damping", "mass")[k % 2]}
            )
            try:
                self._call("PATCH", "/api/sessions/live/params", change)
                got = self._call("GET", "/api/sessions/live/params")
                got = got.get("params", got)
                self.changes += 1
                if any(got.get(key) != v for key, v in change.items()):
                    self.not_applied += 1
            except (urllib.error.URLError, OSError, ValueError) as exc:
                self.errors += 1
                self.last_error = str(exc)[:200]


# ---------------------------------------------------------------------------- soak
def soak(args: argparse.Namespace) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    log_args = ("--memlog", args.memlog, *(["--memlog-trace"] * args.memlog_trace))
    srv = Server("soak", extra=log_args if args.memlog else ())
    res: dict[str, Any] = {"minutes": args.minutes, "pages": PAGES, "per_minute": []}
    page_errors: dict[str, Any] = {"js": 0, "ws_closed": 0, "last": ""}
    try:
        res["rss_start"] = srv.rss_mb()  # at the server's ready point
        time.sleep(3.0)
        dropped0 = srv.report()["sessions"]["live"]["dropped_s"]  # the first minute starts
        res["dropped_at_start_s"] = dropped0  # while the server started (before minute 1)
        api = ApiClient(srv.api)
        api.start()
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            pages: dict[int, Any] = {}
            closing: set[Any] = set()
            t0 = time.monotonic()
            next_report = t0 + 60.0
            joins = 0
            end = t0 + 60.0 * args.minutes
            while time.monotonic() < end:
                t = time.monotonic() - t0
                for i in range(PAGES):
                    want = present(i, t)
                    if want and i not in pages:
                        pg = browser.new_page(viewport={"width": 1280, "height": 800})

                        def on_err(e: Any) -> None:
                            page_errors["js"] += 1
                            page_errors["last"] = str(e)[:200]

                        def on_ws(ws: Any, pg: Any = pg) -> None:
                            def on_close(_w: Any) -> None:
                                if pg not in closing:  # closed by the server, not by us
                                    page_errors["ws_closed"] += 1

                            ws.on("close", on_close)

                        pg.on("pageerror", on_err)
                        pg.on("websocket", on_ws)
                        pg.goto(srv.url)
                        pages[i] = pg
                        joins += 1
                    elif not want and i in pages:
                        pg = pages.pop(i)
                        closing.add(pg)
                        pg.close()
                if time.monotonic() >= min(next_report, end):
                    next_report += 60.0
                    rep = srv.report()
                    live = rep["sessions"]["live"]
                    res["per_minute"].append({
                        "minute": len(res["per_minute"]) + 1, "p99_ms": live["p99"],
                        "max_ms": live["max"], "ticks": live["n"], "pages_open": len(pages),
                        "api_changes": api.changes, "server_errors": rep["errors"],
                        "dropped_s": live["dropped_s"] - dropped0,
                        "rss_mb": srv.rss_mb()["with_children_mb"],
                    })  # fmt: skip
                    dropped0 = live["dropped_s"]
                    print(json.dumps(res["per_minute"][-1]), file=sys.stderr, flush=True)
                time.sleep(0.2)
            for pg in pages.values():
                closing.add(pg)
                pg.close()
            pages.clear()
            browser.close()
        api.stop_event.set()
        api.join(timeout=15)
        rep = srv.report()
        res["rss_end"] = srv.rss_mb()
        live = rep["sessions"]["live"]
        if live["n"]:  # the last, shorter minute
            res["per_minute"].append({
                "minute": len(res["per_minute"]) + 1, "p99_ms": live["p99"],
                "max_ms": live["max"], "ticks": live["n"], "pages_open": 0,
                "api_changes": api.changes, "server_errors": rep["errors"],
                "dropped_s": live["dropped_s"] - dropped0,
                "rss_mb": res["rss_end"]["with_children_mb"],
            })  # fmt: skip
        res["errors"] = {"server_log": rep["errors"], "server_last": rep["last_error"],
                         "page_js": page_errors["js"], "page_last": page_errors["last"],
                         "api": api.errors, "api_last": api.last_error}  # fmt: skip
        res["dropped"] = {"api_changes_not_applied": api.not_applied,
                          "loop_dropped_s": live["dropped_s"],
                          "loop_dropped_at_start_s": res["dropped_at_start_s"],
                          "page_websockets_closed_by_server": page_errors["ws_closed"]}  # fmt: skip
        res["api_changes"] = api.changes
        res["page_joins"] = joins
    finally:
        srv.stop()
    a, b = res["rss_start"]["with_children_mb"], res["rss_end"]["with_children_mb"]
    res["rss_growth_pct"] = 100.0 * (b - a) / a
    first = res["per_minute"][0]["rss_mb"] if res["per_minute"] else a
    res["rss_growth_after_minute_1_pct"] = 100.0 * (b - first) / first
    return res


# ---------------------------------------------------------------------------- capacity
class WsClient(threading.Thread):
    """A page client without a browser: connects like Viser's page and reads every frame."""

    def __init__(self, url: str) -> None:
        super().__init__(name="soak-ws", daemon=True)
        self.url = url.replace("http://", "ws://")
        self.stop_event = threading.Event()
        self.frames = 0
        self.bytes = 0

    def run(self) -> None:
        import viser
        from websockets.exceptions import ConnectionClosed
        from websockets.sync.client import connect

        with connect(self.url, subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
                     origin=self.url.replace("ws://", "http://"), max_size=None) as ws:  # type: ignore[arg-type]  # fmt: skip
            ws.send(first_message())
            while not self.stop_event.is_set():
                try:
                    msg = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                except ConnectionClosed:
                    return
                self.frames += 1
                self.bytes += len(msg)


def capacity(args: argparse.Namespace) -> dict[str, Any]:
    res: dict[str, Any] = {}
    late, prio = bare_baseline(args.window)
    res["bare_loop_lateness_ms"] = {**stats_ms(late), "priority": prio}
    srv = Server("clients", args.max_sessions)
    clients: list[WsClient] = []
    steps = []
    try:
        for k in range(1, args.max_sessions + 1):
            c = WsClient(srv.url)
            c.start()
            clients.append(c)
            t_end = time.monotonic() + 60.0
            while len(srv.report()["sessions"]) < k and time.monotonic() < t_end:
                time.sleep(0.2)
            time.sleep(args.settle)
            srv.report()  # start of the window
            f0 = sum(c.frames for c in clients)
            time.sleep(args.window)
            rep = srv.report()
            frames = (sum(c.frames for c in clients) - f0) / args.window / k
            p99s = [s["p99"] for s in rep["sessions"].values()]
            if not p99s:
                raise RuntimeError(f"no session started for {k} clients: {rep}")
            step = {"sessions": len(p99s), "worst_p99_ms": max(p99s),
                    "median_p99_ms": float(np.median(p99s)),
                    "worst_max_ms": max(s["max"] for s in rep["sessions"].values()),
                    "frames_per_client_hz": frames, "errors": rep["errors"]}  # fmt: skip
            steps.append(step)
            print(json.dumps(step), file=sys.stderr, flush=True)
            if step["worst_p99_ms"] >= 1.0:
                break
    finally:
        for c in clients:
            c.stop_event.set()
        srv.stop()
    res["steps"] = steps
    held = [s["sessions"] for s in steps if s["worst_p99_ms"] < 1.0]
    res["sessions_held_p99_lt_1ms"] = max(held) if held else 0
    res["cpus"] = os.cpu_count()
    res["load_avg_1min_end"] = os.getloadavg()[0]
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--minutes", type=float, default=30.0, help="soak length [min]")
    ap.add_argument("--capacity", action="store_true", help="per-client capacity instead")
    ap.add_argument("--classroom", type=int, help="N students: benchmarks/soak_classroom.py")
    ap.add_argument("--max-sessions", type=int, default=8, help="capacity: most sessions tried")
    ap.add_argument("--settle", type=float, default=5.0, help="capacity: wait after a join [s]")
    ap.add_argument("--window", type=float, default=20.0, help="capacity: measurement [s]")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--memlog", help="diagnostics: the server's memory log (JSON lines) here")
    ap.add_argument("--memlog-trace", action="store_true", help="--memlog with tracemalloc")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--api-port", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.classroom:  # a class: benchmarks/soak_classroom.py
        fwd = [str(args.classroom), "--window", str(args.window), "--settle", str(args.settle)]
        return __import__("benchmarks.soak_classroom").soak_classroom.main(
            fwd + (["--json"] if args.json else [])
        )
    if args.child:
        return _child(args)
    logging.basicConfig(level=logging.WARNING)
    res = capacity(args) if args.capacity else soak(args)
    if args.json:
        print(json.dumps(res))
        return 0
    if args.capacity:
        b = res["bare_loop_lateness_ms"]
        print(f"bare 1 kHz sleep loop, {b['priority']} (machine floor): p99 {b['p99']:.3f} ms, "
              f"max {b['max']:.1f} ms")  # fmt: skip
        for s in res["steps"]:
            print(f"{s['sessions']} per-client sessions: worst p99 {s['worst_p99_ms']:.3f} ms "
                  f"(median {s['median_p99_ms']:.3f}), worst max {s['worst_max_ms']:.1f} ms, "
                  f"{s['frames_per_client_hz']:.0f} frames/s per client")  # fmt: skip
        print(f"real-time sessions held with p99 < 1 ms on {res['cpus']} CPUs: "
              f"{res['sessions_held_p99_lt_1ms']} (load average at the end "
              f"{res['load_avg_1min_end']:.1f})")  # fmt: skip
        return 0
    a, b = res["rss_start"], res["rss_end"]
    print(f"resident memory: server {a['server_mb']:.0f} -> {b['server_mb']:.0f} MB, with its "
          f"runtime process {a['with_children_mb']:.0f} -> {b['with_children_mb']:.0f} MB "
          f"({res['rss_growth_pct']:+.1f} %; {res['rss_growth_after_minute_1_pct']:+.1f} % "
          "from the end of minute 1, once every page had joined); proportional (PSS) "
          f"{a['with_children_pss_mb']:.0f} -> {b['with_children_pss_mb']:.0f} MB")  # fmt: skip
    for m in res["per_minute"]:
        print(f"minute {m['minute']:3d} ({m['ticks'] / 1000:.0f} s): lateness p99 "
              f"{m['p99_ms']:.3f} ms, max "
              f"{m['max_ms']:.1f} ms, dropped {m['dropped_s']:.3f} s, {m['pages_open']} pages "
              f"open, {m['rss_mb']:.0f} MB")  # fmt: skip
    print(f"{res['page_joins']} page joins, {res['api_changes']} API parameter changes")
    print("errors:", json.dumps(res["errors"]))
    print("dropped:", json.dumps(res["dropped"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
