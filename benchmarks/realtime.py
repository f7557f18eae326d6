"""Real-time figures of the live page, with a headless Chromium connected.

    python benchmarks/realtime.py                 # 60 s of measurement
    python benchmarks/realtime.py --seconds 15    # shorter
    python benchmarks/realtime.py --plant able    # on the ABLE-like device (python app.py's)
    python benchmarks/realtime.py --screenshot docs/screenshot.png --seconds 10
    python benchmarks/realtime.py --seconds 30 \
        --screenshot-subsystems docs/screenshot_subsystems.png \
        --screenshot-lesson docs/screenshot_lesson.png
    python benchmarks/realtime.py --seconds 15 --time-scales 1,0.05   # slow motion too

The page's Subsystems tab is open while it measures (``--no-subsystems``: the Traces tab).
The served session is the configuration defaults on plant profile ``--plant`` (default
``ideal``; ``python app.py`` serves ``able``, docs/device.md), as ``hule-viz serve --plant``
builds it.

Prints (and with --json, one JSON object):

- control-tick lateness [ms]: median, p99, max over the measurement window. Lateness of tick k
  is when its computation started minus its wall-clock due time (see hule_viz.server.runtime);
- the same for a bare 1 kHz loop in a separate process (no simulation, no page) run
  beforehand, once sleeping until each tick and once busy-waiting on the clock: the floor this
  machine sets (the busy-wait has no wake-up latency: what remains is time the machine takes
  from a running process);
- real-time factor and control-step compute time;
- scene update rate, trace update rate and Subsystems update rate [Hz] as received by the
  browser (websocket frames carrying body poses / uPlot data / the flow bars, decoded);
- slider-to-session latency [ms]: a k_e slider key press in the page until the session's k_e
  changed;
- with ``--time-scales 1,0.05``: at each live time scale, tick lateness, the trace rate the
  browser received and simulated per wall-clock time (benchmarks/_time_scale.py);
- with ``--zwidth``: the same lateness figures while the page's "Compute this Z-width map"
  button runs a sweep (worker processes beside the loop's), and how far the sweep got.

Targets (issues 5 and 14): lateness median < 0.2 ms and p99 < 1 ms with the Subsystems panel
open, scene >= 30 Hz, traces >= 30 Hz, slider-to-session <= 100 ms; at time scales 1 and
0.05 (issue 25): p99 < 1 ms, traces >= 30 Hz, and at 0.05 simulated time advancing 0.05x
wall-clock time within 2 %.
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing as mp
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _time_scale import measure_scales, print_scales  # noqa: E402

from hule_viz.plant_config import PLANT_PROFILES  # noqa: E402
from tests._chromium import CHROMIUM, CHROMIUM_ARGS  # noqa: E402

LOAD_TIMEOUT_MS = 240_000
"""Longest wait for the page to load in the browser [ms] (minutes on a loaded shared machine;
the load is not measured)."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _bare_loop(seconds: float, out: Any, spin: bool = False) -> None:
    """A 1 kHz loop doing nothing but wait for each tick: the machine's own lateness.

    It asks for the same scheduling as the runtime loop (SCHED_FIFO when permitted) and waits by
    sleeping until due, or (``spin``) by busy-waiting on the clock, which removes the sleep's
    wake-up latency and leaves only what the machine itself takes away from a running process.
    """
    from hule_viz.server.runtime import raise_priority

    prio = raise_priority(10)
    T = 1e-3
    n = int(seconds / T)
    late = np.empty(n)
    perf = time.perf_counter
    t0 = perf()
    for k in range(n):
        due = t0 + k * T
        if spin:
            while perf() < due:
                pass
        else:
            wait = due - perf()
            if wait > 0:
                time.sleep(wait)
        late[k] = perf() - due
    out.put((late, prio))


def bare_baseline(seconds: float, spin: bool = False) -> tuple[np.ndarray, str]:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_bare_loop, args=(seconds, q, spin))
    p.start()
    late, prio = q.get(timeout=seconds + 30)
    p.join()
    return np.asarray(late), prio


def stats_ms(late_s: np.ndarray) -> dict[str, float]:
    ms = np.asarray(late_s) * 1e3
    if ms.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    return {
        "median": float(np.median(ms)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
        "over_1ms_pct": float(100.0 * np.mean(ms > 1.0)),
        "n": int(ms.size),
    }


class FrameCounter:
    """Decodes Viser websocket frames and timestamps pose and uPlot updates."""

    def __init__(self, pose_prefix: str = "/hule/") -> None:
        import zstandard

        self._dec = zstandard.ZstdDecompressor()
        self.pose_prefix = pose_prefix
        self.pose_t: list[float] = []
        self.plot_t: list[float] = []
        self.plot_uuids: set[str] = set()
        self.html_t: list[float] = []
        self.html_uuid = ""
        """The uuid of an HTML element whose content updates are counted (the flow bars)."""
        self.errors = 0

    def on_frame(self, payload: bytes | str) -> None:
        import msgspec

        t = time.perf_counter()
        if isinstance(payload, str):
            return
        try:
            dlen = int.from_bytes(payload[0:8], "little")
            clen = int.from_bytes(payload[8:16], "little")
            inner = self._dec.decompress(payload[16 : 16 + clen], max_output_size=dlen)
            frame = msgspec.msgpack.decode(inner)
            msgs = frame["messages"]
            t = float(frame.get("timestampSec", t))  # the server's send time, same clock
        except Exception:
            self.errors += 1
            return
        pose = plot = html = False
        for m in msgs:
            typ = m.get("type", "")
            if typ in ("SetPositionMessage", "SetOrientationMessage"):
                pose = pose or str(m.get("name", "")).startswith(self.pose_prefix)
            elif typ == "GuiUplotMessage":
                self.plot_uuids.add(m.get("uuid", ""))
            elif typ == "GuiUpdateMessage" and m.get("uuid") in self.plot_uuids:
                plot = plot or "data" in m.get("updates", {})
            elif typ == "GuiUpdateMessage" and m.get("uuid") == self.html_uuid:
                html = html or "content" in m.get("updates", {})
        if html:
            self.html_t.append(t)
        if pose:
            self.pose_t.append(t)
        if plot:
            self.plot_t.append(t)

    @staticmethod
    def rate(ts: list[float], t0: float, t1: float) -> float:
        n = sum(1 for t in ts if t0 <= t <= t1)
        return n / max(t1 - t0, 1e-9)


def slider_latency(page: Any, runtime: Any, presses: int = 10) -> list[float]:
    """k_e slider key presses in the page: from the browser's keydown until the runtime
    reports the new k_e applied to the session [ms] (same wall clock on both sides)."""
    applied: list[tuple[float, dict[str, Any]]] = []
    runtime.add_listener(lambda ev: applied.append((time.time(), ev)))
    page.evaluate(
        "window.__hule_kd = [];"
        "document.addEventListener('keydown', () => window.__hule_kd.push(Date.now()), true);"
    )
    label = page.locator("label", has_text="k_e [N/m]").first
    slider_id = label.get_attribute("for")
    thumb = page.locator(f'[id="{slider_id}"] [role="slider"]')
    out = []
    for i in range(presses):
        thumb.focus()
        n = len(applied)
        page.keyboard.press("ArrowRight" if i % 2 == 0 else "ArrowLeft")
        t_end = time.time() + 3.0
        hit = None
        while hit is None and time.time() < t_end:
            for t, ev in applied[n:]:
                if ev["kind"] == "set_params" and "k_e" in ev["payload"]:
                    hit = t
                    break
            if hit is None:
                page.wait_for_timeout(2)
        t_key = page.evaluate("window.__hule_kd[window.__hule_kd.length - 1]") / 1e3
        out.append(((hit if hit is not None else t_end) - t_key) * 1e3)
        page.wait_for_timeout(250)
    return out


def zwidth_window(page: Any, app: Any, seconds: float) -> dict[str, Any]:
    """Lateness while the page's Z-width button runs a sweep, over ``seconds`` [s] from its first
    finished trial (or a minute after the start; cancelled afterwards): the trials run in
    worker processes next to the loop's process, at a lowered priority."""
    rt, panel = app.runtime, app.viewer.zwidth
    rt.submit("set_params", element="damping").result(5)
    panel.compute()  # what the button does
    # measure once the worker processes are up: the first trial finished, or a minute on
    t_end = time.perf_counter() + 60.0
    while time.perf_counter() < t_end:
        job = panel.sweep.job if panel.sweep is not None else None
        if job is not None and not job.active:
            raise RuntimeError(f"the Z-width job ended early: {job.status} {job.error}")
        if job is not None and job.progress > 0.0:
            break
        page.wait_for_timeout(50)
    n0 = rt.ticks
    page.wait_for_timeout(seconds * 1e3)
    late = rt.lateness(rt.ticks - n0)
    job = panel.sweep.job
    out = {"lateness_ms": stats_ms(late), "progress": job.progress,
           "points": len(panel.sweep.points), "values": len(panel.sweep.values),
           "workers": panel.workers, "status": job.status}  # fmt: skip
    panel.cancel()
    return out


def _close_notifications(page: Any) -> None:
    close = page.locator(".mantine-Notification-closeButton")
    for i in range(close.count()):  # e.g. the software-rendering notice
        close.nth(i).click()
    page.wait_for_timeout(300)


def wall_screenshot(page: Any, rt: Any, out: Path) -> str:
    """The page 5.6 s into the wall scenario at k_e = 1000 N/m (in contact), paused."""
    out.parent.mkdir(parents=True, exist_ok=True)
    rt.submit("set_params", k_e=1000.0, scenario="wall").result(5)
    rt.submit("reset").result(5)
    rt.submit("play").result(5)
    # in the wall, traces filled; then pause so the page catches up and holds still
    while rt.published["t"] < 5.6:
        page.wait_for_timeout(50)
    rt.submit("pause").result(5)
    page.wait_for_timeout(4000)
    _close_notifications(page)
    page.screenshot(path=str(out))
    return str(out)


def lesson_screenshot(page: Any, app: Any, out: Path, lesson_id: str) -> str:
    """The Lessons tab on lesson ``lesson_id``: applied, run 3 s, paused, answer shown."""
    out.parent.mkdir(parents=True, exist_ok=True)
    page.get_by_role("tab", name="Lessons").click()
    panel = app.viewer.lessons
    ids = [ls["id"] for ls in panel.lessons]
    while panel.index < ids.index(lesson_id):
        page.get_by_role("button", name="Next", exact=True).click()
        page.wait_for_timeout(300)
    while panel.index > ids.index(lesson_id):
        page.get_by_role("button", name="Previous", exact=True).click()
        page.wait_for_timeout(300)
    page.get_by_role("button", name="Apply the lesson").click()
    rt = app.runtime
    t_end = time.perf_counter() + 20.0
    while time.perf_counter() < t_end and (rt.published["paused"] or rt.published["t"] < 3.0):
        page.wait_for_timeout(50)
    rt.submit("pause").result(5)
    page.get_by_text("Show the answer").click()
    page.wait_for_timeout(3000)
    _close_notifications(page)
    page.screenshot(path=str(out))
    return str(out)


def run(args: argparse.Namespace) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    from hule_viz.config import SessionConfig
    from hule_viz.plant_config import make_plant_config
    from hule_viz.server.app import ServeApp
    from hule_viz.session import Session

    result: dict[str, Any] = {"seconds": args.seconds, "plant": args.plant}
    if not args.no_baseline:
        late, prio = bare_baseline(min(args.seconds, 20.0))
        result["bare_loop_lateness_ms"] = {**stats_ms(late), "priority": prio}
        late, prio = bare_baseline(min(args.seconds, 20.0), spin=True)
        result["bare_spin_lateness_ms"] = {**stats_ms(late), "priority": prio}

    runtime_kw: dict[str, Any] = {}
    if args.thread:
        runtime_kw["process"] = False
    if args.no_rt:
        runtime_kw["rt_priority"] = 0
    cfg = SessionConfig()
    cfg.plant = make_plant_config(args.plant)
    session = Session(cfg.validate(), live=True)
    app = ServeApp(
        "127.0.0.1",
        free_port(),
        free_port() if args.api else None,
        session=session,
        runtime_kw=runtime_kw,
    )
    app.start()
    rt = app.runtime
    frames = FrameCounter()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.set_default_timeout(LOAD_TIMEOUT_MS)  # waits for the page; not measured
            page.on("websocket", lambda ws: ws.on("framereceived", frames.on_frame))
            page.goto(app.url)
            page.wait_for_selector("canvas", timeout=LOAD_TIMEOUT_MS)
            page.wait_for_selector("text=k_e [N/m]", timeout=LOAD_TIMEOUT_MS)
            frames.html_uuid = app.viewer.subsystems.html_flows._impl.uuid
            if not args.no_subsystems:
                page.get_by_role("tab", name="Subsystems").click()
            time.sleep(2.0)  # page settled, plots created
            if args.preset:
                rt.submit("set_params", scenario="square", t_f=2.0).result(5)
            n0, d0 = rt.ticks, rt.published["dropped_s"]
            t0 = time.perf_counter()
            page.wait_for_timeout(args.seconds * 1e3)  # keeps receiving websocket frames
            t1 = time.perf_counter()
            n1 = rt.ticks
            late = rt.lateness(n1 - n0)
            st = rt.state()
            result["lateness_ms"] = stats_ms(late)
            result["step_ms_median"] = st["step_ms"]
            result["realtime_factor"] = (n1 - n0) * rt.T / (t1 - t0)  # over the whole window
            result["dropped_s"] = st["dropped_s"] - d0
            result["runtime"] = {"process": st["process"], "priority": st["priority"]}
            result["scene_hz_browser"] = FrameCounter.rate(frames.pose_t, t0, t1)
            result["trace_hz_browser"] = FrameCounter.rate(frames.plot_t, t0, t1)
            result["subsystems_hz_browser"] = FrameCounter.rate(frames.html_t, t0, t1)
            result["subsystems_open"] = not args.no_subsystems
            result["viewer_rates_server"] = app.viewer.rates()
            if args.time_scales:
                scales = [float(v) for v in args.time_scales.split(",")]
                result["by_time_scale"] = measure_scales(
                    page, rt, frames.plot_t, scales, args.seconds, stats_ms
                )
            if args.zwidth:
                result["zwidth"] = zwidth_window(page, app, args.seconds)
            lat = slider_latency(page, rt)
            result["slider_to_session_ms"] = {
                "median": float(np.median(lat)),
                "max": float(np.max(lat)),
                "n": len(lat),
            }
            shots = [
                ("screenshot", args.screenshot, "Traces"),
                ("screenshot_subsystems", args.screenshot_subsystems, "Subsystems"),
            ]
            for key, path, tab in shots:
                if path:
                    page.get_by_role("tab", name=tab).click()
                    result[key] = wall_screenshot(page, rt, Path(path))
            if args.screenshot_lesson:
                result["screenshot_lesson"] = lesson_screenshot(
                    page, app, Path(args.screenshot_lesson), args.lesson
                )
            browser.close()
    finally:
        app.stop()
    lm = result["lateness_ms"]
    result["targets_met"] = {
        "lateness_median_lt_0.2ms": lm["median"] < 0.2,
        "lateness_p99_lt_1ms": lm["p99"] < 1.0,
        "scene_ge_30hz": result["scene_hz_browser"] >= 30.0,
        "traces_ge_30hz": result["trace_hz_browser"] >= 30.0,
        "slider_le_100ms": result["slider_to_session_ms"]["max"] <= 100.0,
    }
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="measurement window [s]")
    ap.add_argument(
        "--plant",
        default="ideal",
        choices=sorted(PLANT_PROFILES),
        help="plant profile of the served session (default ideal; python app.py serves able)",
    )
    ap.add_argument("--screenshot", help="save a screenshot of the page here (PNG)")
    ap.add_argument("--screenshot-subsystems", help="a screenshot of the Subsystems tab (PNG)")
    ap.add_argument("--screenshot-lesson", help="a screenshot of a lesson (PNG)")
    ap.add_argument("--lesson", default="vdc_power_flows", help="the lesson of that screenshot")
    ap.add_argument(
        "--no-subsystems", action="store_true", help="measure with the Traces tab open instead"
    )
    ap.add_argument("--api", action="store_true", help="also serve the HTTP API, if built")
    ap.add_argument("--preset", action="store_true", help="measure on the fast square path")
    ap.add_argument("--no-baseline", action="store_true", help="skip the bare-loop baseline")
    ap.add_argument(
        "--thread",
        action="store_true",
        help="run the loop in a thread of the server process (for comparison)",
    )
    ap.add_argument(
        "--no-rt", action="store_true", help="do not ask for real-time scheduling (for comparison)"
    )
    ap.add_argument(
        "--zwidth",
        action="store_true",
        help="also measure while the page's Z-width button runs a sweep (for --seconds)",
    )
    ap.add_argument(
        "--time-scales",
        default="",
        help="also measure at these live time scales, comma-separated (e.g. 1,0.05), each for "
        "--seconds",
    )
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    res = run(args)
    if args.json:
        print(json.dumps(res))
        return 0
    lm = res["lateness_ms"]
    for key, what in (("bare_loop_lateness_ms", "sleep"), ("bare_spin_lateness_ms", "busy-wait")):
        b = res.get(key)
        if b:
            print(
                f"bare 1 kHz {what} loop, {b['priority']} (machine floor): median "
                f"{b['median']:.3f} ms, p99 {b['p99']:.3f} ms, max {b['max']:.1f} ms, "
                f">1 ms {b['over_1ms_pct']:.2f} %"
            )
    print(
        f"plant {res['plant']}: control-tick lateness over {res['seconds']:g} s ({lm['n']} "
        f"ticks): median "
        f"{lm['median']:.3f} ms, p99 {lm['p99']:.3f} ms, max {lm['max']:.1f} ms, "
        f">1 ms {lm['over_1ms_pct']:.2f} %"
    )
    print(
        f"step compute median {res['step_ms_median']:.3f} ms, real-time factor "
        f"{res['realtime_factor']:.3f} (simulated / wall time over the window), dropped "
        f"{res['dropped_s']:.3f} s; loop in "
        f"{'a child process' if res['runtime']['process'] else 'a thread'}, "
        f"{res['runtime']['priority']}"
    )
    rates = {k: round(v, 1) for k, v in res["viewer_rates_server"].items()}
    print(
        f"browser received: scene {res['scene_hz_browser']:.1f} Hz, traces "
        f"{res['trace_hz_browser']:.1f} Hz, Subsystems bars {res['subsystems_hz_browser']:.1f} "
        f"Hz (tab {'open' if res['subsystems_open'] else 'closed'}; server sent {rates})"
    )
    s = res["slider_to_session_ms"]
    print(
        f"slider -> session: median {s['median']:.1f} ms, max {s['max']:.1f} ms ({s['n']} presses)"
    )
    print_scales(res)
    z = res.get("zwidth")
    if z:
        zl = z["lateness_ms"]
        print(
            f"while the page's Z-width sweep ran ({z['workers']} workers): lateness median "
            f"{zl['median']:.3f} ms, p99 {zl['p99']:.3f} ms, max {zl['max']:.1f} ms, "
            f">1 ms {zl['over_1ms_pct']:.2f} %; the sweep reached {100 * z['progress']:.1f} % "
            f"({z['points']} of {z['values']} values)"
        )
    for key in ("screenshot", "screenshot_subsystems", "screenshot_lesson"):
        if key in res:
            print(f"{key}: {res[key]}")
    print("targets met:", json.dumps(res["targets_met"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
