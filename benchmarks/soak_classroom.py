"""Classroom capacity: N students, the dashboard and a projector on ``hule-viz serve --classroom``.

    python benchmarks/soak_classroom.py 3                # three students, a 20 s window
    python benchmarks/soak_classroom.py 16 --watchers    # shared mode: 16 pages, one session
    python benchmarks/soak.py --classroom 3 --window 60

The server runs as ``hule-viz serve --classroom --json`` in a child process on loopback (its
sandboxes' loops are its child processes, as in a class). First the dashboard's poll (``GET
/api/classroom/students`` every second) and a projector page client on ``/projector`` run alone
for ``--window`` s: the server's CPU without students. Then N students join with the code
(``POST /api/classroom/join``); each has a page client (a websocket client that receives every
frame a browser would get and renders nothing, with the student's cookie and the page's
Origin) and an API client that changes k_e every 2 s. After ``--settle`` s it measures
``--window`` s: every sandbox's tick lateness p99 (its runtime's published figure), frames per
second per page client, the server's CPU (its process and children: user + system time over
wall time, in cores) and its CPU per student (the difference over N), resident memory at the
start and the end, and the errors (API answers other than 2xx, page clients refused or closed);
and the CPU of this process, the page and API clients, which share the machine with the server
here where a class's browsers run on the students' own machines.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.realtime import bare_baseline, free_port, stats_ms  # noqa: E402

__all__ = ["run_classroom"]


def _call(method: str, url: str, token: str | None = None, body: Any = None) -> tuple[int, Any]:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method=method)
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, None


def first_message() -> bytes:
    """A page's first camera message, encoded (Viser counts a page as connected once it came)."""
    import msgspec
    from viser import _messages

    camera = _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.78, -0.72, 0.02), fov=1.0, near=0.01,
        far=100.0, image_height=800, image_width=1280, look_at=(0.16, 0.02, -0.27),
        up_direction=(0.0, 0.0, 1.0),
    )  # fmt: skip
    return bytes(msgspec.msgpack.encode(camera.as_serializable_dict()))


class Page(threading.Thread):
    """A page client: connects like Viser's page with a cookie and reads every frame."""

    def __init__(self, url: str, cookie: str) -> None:
        super().__init__(name="soak-page", daemon=True)
        self.url, self.cookie = url.replace("http://", "ws://"), cookie
        self.origin = url.split("/projector")[0].rstrip("/")
        self.stop_event = threading.Event()
        self.frames = 0
        self._plots: dict[str, int] = {}
        """Data updates received per plot (uuid)."""
        self.error: str | None = None

    @property
    def trace_updates(self) -> int:
        """Updates received of the most often updated plot (the trace plots, at trace_hz)."""
        return max(self._plots.values(), default=0)

    def _count_traces(self, frame: bytes) -> None:
        """Count the frame's data updates of each plot (Viser's wire format:
        sizes, then zstd-compressed msgpack of {"messages": [...]})."""
        import msgspec
        import zstandard

        size = int.from_bytes(frame[8:16], "little")
        inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + size])
        for m in msgspec.msgpack.decode(inner).get("messages", ()):
            if m.get("type") != "GuiUpdateMessage" or "data" not in (m.get("updates") or {}):
                continue
            uuid = str(m.get("uuid"))
            self._plots[uuid] = self._plots.get(uuid, 0) + 1

    def run(self) -> None:
        import viser
        from websockets.exceptions import ConnectionClosed
        from websockets.sync.client import connect

        try:
            with connect(self.url, subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
                         origin=self.origin, additional_headers={"Cookie": self.cookie},  # type: ignore[arg-type]
                         max_size=None) as ws:  # fmt: skip
                ws.send(first_message())
                while not self.stop_event.is_set():
                    try:
                        frame = ws.recv(timeout=0.5)
                    except TimeoutError:
                        continue
                    self.frames += 1
                    if isinstance(frame, bytes):
                        self._count_traces(frame)
        except ConnectionClosed:
            if not self.stop_event.is_set():
                self.error = "closed by the server"
        except Exception as exc:
            self.error = f"{type(exc).__name__}: {exc}"


class Poller(threading.Thread):
    """Calls ``method url`` every ``period`` s; counts answers other than 2xx."""

    def __init__(self, method: str, url: str, token: str, period: float, body: Any = None) -> None:
        super().__init__(name="soak-poll", daemon=True)
        self.args = (method, url, token)
        self.period, self.body = period, body
        self.stop_event = threading.Event()
        self.calls = self.errors = 0

    def run(self) -> None:
        i = 0
        while not self.stop_event.wait(self.period):
            body = self.body(i) if callable(self.body) else self.body
            status, _ = _call(*self.args, body=body)
            self.calls += 1
            self.errors += not 200 <= status < 300
            i += 1


def _stop(proc: subprocess.Popen[str]) -> None:
    """Stop the server: SIGTERM, then SIGKILL after 60 s."""
    proc.terminate()
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()


def _cpu_s(pid: int) -> float:
    import psutil

    p = psutil.Process(pid)
    total = 0.0
    for q in [p, *p.children(recursive=True)]:
        try:
            t = q.cpu_times()
            total += t.user + t.system
        except psutil.Error:
            continue
    return total


def _rss_mb(pid: int) -> float:
    import psutil

    p = psutil.Process(pid)
    return sum(q.memory_info().rss for q in [p, *p.children(recursive=True)]) / 2**20


def _cores(pid: int, seconds: float) -> float:
    c0, t0 = _cpu_s(pid), time.monotonic()
    time.sleep(seconds)
    return (_cpu_s(pid) - c0) / (time.monotonic() - t0)


def run_classroom(n: int, window: float = 20.0, settle: float = 10.0) -> dict[str, Any]:
    """Measure a class of ``n`` students (see the module's text); the figures as a dict."""
    port, api_port = free_port(), free_port()
    cmd = ["hule-viz", "serve", "--classroom", "--json", "--port", str(port), "--api-port",
           str(api_port), "--max-clients", str(max(n, 1)), "--audit", "/dev/null"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    info = json.loads(proc.stdout.readline())
    teacher, api, page = info["teacher_token"], info["api_url"], info["url"]
    pages: list[Page] = []
    polls: list[Poller] = []
    res: dict[str, Any] = {"students": n}
    try:
        res["rss_start_mb"] = _rss_mb(proc.pid)
        dash = Poller("GET", f"{api}/api/classroom/students", teacher, 1.0)
        polls.append(dash)
        proj_token = info["projector_url"].split("token=", 1)[1]
        pages.append(Page(f"{page}/projector", f"hule_projector={proj_token}"))
        for t in [*polls, *pages]:
            t.start()
        res["cpu_cores_without_students"] = _cores(proc.pid, min(window, 20.0))
        sids = []
        for i in range(n):
            status, j = _call("POST", f"{api}/api/classroom/join", None,
                              {"code": info["join_code"], "name": f"student {i + 1}"})  # fmt: skip
            if status != 200:
                raise RuntimeError(f"join {i + 1} refused: {status}")
            sids.append(j["session"])
            pg = Page(page, f"hule_student={j['token']}")
            api_c = Poller("PATCH", f"{api}/api/sessions/{j['session']}/params", j["token"], 2.0,
                           lambda k: {"k_e": 1000.0 + 50.0 * (k % 4)})  # fmt: skip
            pages.append(pg)
            polls.append(api_c)
            pg.start()
            api_c.start()
        _call("PUT", f"{api}/api/classroom/projector", teacher, {"session": sids[0]})
        time.sleep(settle)
        f0 = [p.frames for p in pages]
        u0 = [p.trace_updates for p in pages]
        res["rss_joined_mb"] = _rss_mb(proc.pid)  # every student in: the memory's baseline
        t0, c0, own0 = time.monotonic(), _cpu_s(proc.pid), time.process_time()
        samples = []
        while (left := window - (time.monotonic() - t0)) > 0:  # a memory sample a minute
            time.sleep(min(60.0, left))
            samples.append(round(_rss_mb(proc.pid), 1))
        dt = time.monotonic() - t0
        cores = (_cpu_s(proc.pid) - c0) / dt
        res["clients_cpu_cores"] = (time.process_time() - own0) / dt
        res["rss_per_minute_mb"] = samples
        _, listed = _call("GET", f"{api}/api/sessions", teacher)
        p99 = [float(s.get("lateness_p99_ms") or 0.0) for s in listed or [] if s["id"] in sids]
        fps = [(p.frames - f) / dt for p, f in zip(pages, f0, strict=True)]
        tps = [(p.trace_updates - u) / dt for p, u in zip(pages, u0, strict=True)]
        res.update(
            cpu_cores=cores,
            cpu_cores_per_student=(cores - res["cpu_cores_without_students"]) / max(n, 1),
            worst_p99_ms=max(p99) if p99 else None,
            p99_ms=p99,
            frames_per_student_page_hz=min(fps[1:]) if n else None,
            frames_projector_hz=fps[0],
            traces_per_student_page_hz=min(tps[1:]) if n else None,
            traces_projector_hz=tps[0],
            rss_end_mb=_rss_mb(proc.pid),
            window_s=dt,
            errors={
                "api": sum(p.errors for p in polls),
                "api_calls": sum(p.calls for p in polls),
                "pages": [p.error for p in pages if p.error],
            },
        )
    finally:
        for t in [*pages, *polls]:
            t.stop_event.set()
        _stop(proc)
    return res


def run_watchers(n: int, window: float = 20.0, settle: float = 10.0) -> dict[str, Any]:
    """Shared mode: ``n`` page clients watch one live session (``hule-viz serve``, no
    sandboxes) while an API client changes k_e every 2 s: the slowest page's trace updates and
    frames per second, the loop's tick lateness p99, the server's CPU."""
    port, api_port = free_port(), free_port()
    cmd = ["hule-viz", "serve", "--json", "--port", str(port), "--api-port", str(api_port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    info = json.loads(proc.stdout.readline())
    api, page = info["api_url"], info["url"]
    pages = [Page(page, "") for _ in range(n)]
    poll = Poller("PATCH", f"{api}/api/sessions/live/params", "", 2.0,
                  lambda k: {"k_e": 1000.0 + 50.0 * (k % 4)})  # fmt: skip
    _call("POST", f"{api}/api/sessions/live/commands", None, {"kind": "play"})
    try:
        for t in [*pages, poll]:
            t.start()
        time.sleep(settle)
        f0, u0 = [p.frames for p in pages], [p.trace_updates for p in pages]
        t0 = time.monotonic()
        cores = _cores(proc.pid, window)
        dt = time.monotonic() - t0
        _, live = _call("GET", f"{api}/api/sessions/live")
        return {
            "watchers": n,
            "traces_slowest_page_hz": min((p.trace_updates - u) / dt
                                          for p, u in zip(pages, u0, strict=True)),
            "frames_slowest_page_hz": min((p.frames - f) / dt
                                          for p, f in zip(pages, f0, strict=True)),
            "p99_ms": float((live or {}).get("lateness_p99_ms") or 0.0),
            "cpu_cores": cores,
            "errors": {"api": poll.errors, "pages": [p.error for p in pages if p.error]},
        }  # fmt: skip
    finally:
        for t in [*pages, poll]:
            t.stop_event.set()
        _stop(proc)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("students", type=int, help="students in the class (1-64)")
    ap.add_argument("--window", type=float, default=20.0, help="measurement [s]")
    ap.add_argument("--settle", type=float, default=10.0, help="wait after the joins [s]")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--watchers", action="store_true",
                    help="shared mode instead: N pages watch one live session")  # fmt: skip
    args = ap.parse_args(argv)
    late, prio = bare_baseline(5.0)  # this machine's floor: a bare 1 kHz sleep loop
    floor = f"bare 1 kHz loop floor p99 {stats_ms(late)['p99']:.3f} ms ({prio})"
    if args.watchers:
        res = run_watchers(args.students, args.window, args.settle)
        res["floor_p99_ms"] = stats_ms(late)["p99"]
        print(json.dumps(res) if args.json else
              f"{res['watchers']} watchers of one session: slowest page "
              f"{res['traces_slowest_page_hz']:.1f} trace updates/s, "
              f"{res['frames_slowest_page_hz']:.0f} frames/s; tick lateness p99 "
              f"{res['p99_ms']:.3f} ms; server CPU {res['cpu_cores']:.2f} cores; errors "
              f"{json.dumps(res['errors'])}; {floor}")  # fmt: skip
        return 0
    res = run_classroom(args.students, args.window, args.settle)
    res["rss_growth_pct"] = 100.0 * (res["rss_end_mb"] / res["rss_joined_mb"] - 1.0)
    res["floor_p99_ms"] = stats_ms(late)["p99"]
    window_min = res["window_s"] / 60.0
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"{res['students']} students: worst tick lateness p99 {res['worst_p99_ms']:.3f} ms "
          f"({', '.join(f'{x:.3f}' for x in res['p99_ms'])}); student pages "
          f"{res['frames_per_student_page_hz']:.0f} frames/s and "
          f"{res['traces_per_student_page_hz']:.1f} trace updates/s (the slowest), projector "
          f"{res['frames_projector_hz']:.0f} frames/s, {res['traces_projector_hz']:.1f} trace "
          "updates/s")  # fmt: skip
    print(f"server CPU {res['cpu_cores']:.2f} cores ({res['cpu_cores_without_students']:.2f} "
          f"without students): {res['cpu_cores_per_student']:.2f} cores per student; memory "
          f"{res['rss_start_mb']:.0f} MB without students, {res['rss_joined_mb']:.0f} MB with "
          "them, "
          f"{res['rss_end_mb']:.0f} MB at the end ({res['rss_growth_pct']:+.1f} % over the "
          f"{window_min:.1f} min window)")  # fmt: skip
    print("errors:", json.dumps(res["errors"]))
    print(f"the page and API clients (this process, on the same machine; a class's browsers run "
          f"on the students' own) used {res['clients_cpu_cores']:.2f} cores")
    print(floor)
    return 0


if __name__ == "__main__":
    sys.exit(main())
