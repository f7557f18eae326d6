"""Figures of the device port (docs/device_port.md), on the simulated Hapkit.

    python benchmarks/device_port.py                # all figures, about a minute
    python benchmarks/device_port.py --seconds 5    # shorter live-loop runs
    python benchmarks/device_port.py --json

Prints:

- the round trip [ms] p50 / p99 over a pty and over UDP loopback, and over UDP with 4 ms of
  injected device -> host delay (``hule-viz device test``'s probe: idle frames, no force);
- the firmware watchdog's cut time over the pty, in trials: in device time (the tick that took
  in the last host frame, as the reports give it, to the first report with the force cut) and
  on the host's clock (that frame's write to the arrival of the cut report, which adds the
  link's latency both ways and the wait for the device's tick);
- the stable wall stiffness against the link's delay (lock-step, exact) and the closed form
  K < (b + B) / (T (1/2 + d)), hand mode at 0, 1, 2, 4 ms and local mode;
- the live loop's tick lateness [ms] (median, p99, max) with the simulated device attached in
  hand mode over a pty, and without a device, the same session and seconds: the runtime of
  ``hule-viz serve`` (its loop in a child process where ``fork`` exists, ``--thread``: in a
  thread), the device connected with the ``device`` command, as ``serve --device URL`` does,
  so the loop's own device port steps it before each control step.
"""

from __future__ import annotations

import argparse
import json
import select
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hule_viz.device.linktest import link_test  # noqa: E402
from hule_viz.device.remote import connect  # noqa: E402
from hule_viz.device.simulate import SimulatedDevice  # noqa: E402
from hule_viz.device.stability import delay_table  # noqa: E402


def round_trips(seconds: float) -> dict[str, Any]:
    out = {}
    for name, kw in (("pty", {"transport": "pty"}), ("udp", {"transport": "udp"}),
                     ("udp_delay4ms", {"transport": "udp", "delay_ms": 4.0})):  # fmt: skip
        with SimulatedDevice(**kw) as sim:
            r = link_test(sim.url, duration=seconds)
        out[name] = {k: r[k] for k in ("rtt_ms_p50", "rtt_ms_p99", "rtt_samples", "rate_hz",
                                       "lost")}  # fmt: skip
    return out


def watchdog_cuts(trials: int) -> dict[str, Any]:
    dev_ms, host_ms = [], []
    with SimulatedDevice(transport="pty") as sim:
        dev = connect(sim.url)
        fd = dev.transport.fileno()
        try:
            for _ in range(trials):
                seen, sent_at = [], {}
                t_end = time.monotonic() + 0.1
                while time.monotonic() < t_end:  # 0.05 N: below the contact force, no fault
                    dev.command(0.05)
                    sent_at[dev.seq] = time.monotonic()
                    select.select([fd], [], [], 1e-3)
                    seen += dev.poll()
                t_end = time.monotonic() + 0.05
                while time.monotonic() < t_end:
                    select.select([fd], [], [], 1e-3)
                    seen += dev.poll()
                last = seen[-1].echo_seq  # the last host frame the device took in
                took = [s for s in seen if s.echo_seq == last]
                cut = next((s for s in took if s.cut), None)
                if cut is None or last not in sent_at:
                    continue
                t_in = took[0].t_device - took[0].rx_age_s  # its take-in, device time
                dev_ms.append(1e3 * (cut.t_device - t_in))
                host_ms.append(1e3 * (cut.t_host - sent_at[last]))
        finally:
            dev.close()
    d, h = np.asarray(dev_ms), np.asarray(host_ms)
    return {
        "trials": int(d.size), "device_ms_max": float(d.max()), "device_ms_mean": float(d.mean()),
        "host_ms_p50": float(np.percentile(h, 50)), "host_ms_max": float(h.max()),
    }  # fmt: skip


def live_lateness(seconds: float, with_device: bool, process: bool | None) -> dict[str, Any]:
    from hule_viz.config import SessionConfig
    from hule_viz.server.runtime.live import LiveRuntime
    from hule_viz.session import Session

    session = Session(SessionConfig(), live=True)
    sim = None
    rt = LiveRuntime(session, realtime=True, process=process, loop_scenario=True)
    try:
        if with_device:
            sim = SimulatedDevice(transport="pty", hand_k=100.0, hand_b=1.0, hand_amp=0.01,
                                  hand_freq=0.5).start()  # fmt: skip
        rt.start()
        if sim is not None:
            rt.submit("device", action="connect", url=sim.url, mode="hand").result(15.0)
        time.sleep(1.0)  # warm-up (compiled kernels, first publish)
        t0 = rt.ticks
        time.sleep(seconds)
        late = rt.lateness(rt.ticks - t0) * 1e3
        state = rt.state()
    finally:
        rt.stop()
        if sim is not None:
            sim.stop()
    out: dict[str, Any] = {
        "ticks": int(late.size), "lateness_ms_p50": float(np.median(late)),
        "lateness_ms_p99": float(np.percentile(late, 99)), "lateness_ms_max": float(late.max()),
        "process": bool(state["process"]),
    }  # fmt: skip
    dev = state.get("device") or {}
    if dev.get("connected"):
        out["device"] = {k: dev[k] for k in ("rtt_ms_p50", "rtt_ms_p99", "received", "lost",
                                             "late_ticks", "cuts", "fault", "phase")}  # fmt: skip
    elif with_device:
        raise SystemExit(f"the device did not stay connected: {dev}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="each live-loop run [s]")
    ap.add_argument("--probe", type=float, default=2.0, help="each round-trip probe [s]")
    ap.add_argument("--trials", type=int, default=20, help="watchdog trials")
    ap.add_argument("--thread", action="store_true", help="the live loop in a thread")
    ap.add_argument("--live-only", action="store_true", help="only the live-loop figures")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    process = False if args.thread else None
    res: dict[str, Any] = {"round_trip": {}, "stable_k": []}
    if not args.live_only:
        res["round_trip"] = round_trips(args.probe)
        res["watchdog"] = watchdog_cuts(args.trials)
        rows = delay_table((0, 1, 2, 4))
        res["stable_k"] = [
            {"mode": r.mode, "delay_ms": r.delay_ms, "d": r.d, "k_measured": r.k_measured,
             "k_closed_form": r.k_closed_form, "ratio": r.ratio} for r in rows
        ]  # fmt: skip
    res["live_without_device"] = live_lateness(args.seconds, False, process)
    res["live_with_device"] = live_lateness(args.seconds, True, process)
    if args.json:
        print(json.dumps(res))
        return
    for name, r in res["round_trip"].items():
        print(
            f"round trip {name:<13} p50 {r['rtt_ms_p50']:.3f} ms  p99 {r['rtt_ms_p99']:.3f} ms "
            f"({r['rtt_samples']} echoes, {r['rate_hz']:.0f} reports/s, {r['lost']} lost)"
        )
    w = res.get("watchdog")
    if w is not None:
        print(
            f"watchdog cut ({w['trials']} trials): device time max {w['device_ms_max']:.3f} ms "
            f"(mean {w['device_ms_mean']:.3f}); host clock p50 {w['host_ms_p50']:.3f} ms, "
            f"max {w['host_ms_max']:.3f} ms"
        )
    for r in res["stable_k"]:
        print(
            f"stable k_e {r['mode']:<5} link delay {r['delay_ms']:.0f} ms (d = {r['d']}): "
            f"{r['k_measured']:7.1f} N/m, closed form {r['k_closed_form']:7.1f} N/m "
            f"(ratio {r['ratio']:.3f})"
        )
    for name in ("live_without_device", "live_with_device"):
        r = res[name]
        print(
            f"{name:<20} lateness p50 {r['lateness_ms_p50']:.3f} ms  p99 "
            f"{r['lateness_ms_p99']:.3f} ms  max {r['lateness_ms_max']:.3f} ms "
            f"({r['ticks']} ticks, loop in a {'process' if r['process'] else 'thread'})"
            + (f"  device {r['device']}" if "device" in r else "")
        )


if __name__ == "__main__":
    main()
