"""``hule-viz device``: the device port (docs/device_port.md).

hule-viz device list [--json]                        serial ports found {"ports": [...]}
hule-viz device simulate [--transport serial|udp] [--delay-ms D] [--jitter-ms J] [--drop P]
    [--stall-at S --stall-ms M] [--push N] [--hand-k K --hand-amp A --hand-freq F]
    [--port N] [--duration S] [--json]               start the simulated device; prints one line
                                                     {"url", "pid", "transport"} and runs until
                                                     stopped (Ctrl-C) or for --duration
hule-viz device test URL [--duration S] [--rate HZ] [--json]
                                                     {spec, rtt_ms_p50, rtt_ms_p99, rate_hz,
                                                     lost, bad, sent} (no force is sent)
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from typing import Any

from hule_viz.cli.common import emit, num
from hule_viz.errors import HuleVizError

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``device`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("device", help="the haptic device port: list ports, simulate, test a link")
    dsub = p.add_subparsers(dest="device_command", required=True)

    ls = dsub.add_parser("list", help="serial ports found (USB devices such as a Hapkit)")
    ls.add_argument("--json", action="store_true", help="print one JSON object")
    ls.set_defaults(func=_cmd_list)

    sim = dsub.add_parser("simulate", help="run the simulated Hapkit (firmware on a paddle model)")
    sim.add_argument(
        "--transport", choices=("serial", "udp"), default="serial",
        help="serial: a pty that acts as a USB serial port; udp: 127.0.0.1",
    )  # fmt: skip
    sim.add_argument("--port", type=int, default=0, help="UDP port (default: any free port)")
    add = sim.add_argument
    add("--delay-ms", type=num, default=0.0, help="device -> host delay [ms], [0, 1000]")
    add("--jitter-ms", type=num, default=0.0, help="uniform extra delay [ms], [0, 1000]")
    add("--drop", type=num, default=0.0, help="frame loss probability, [0, 1]")
    add("--stall-at", type=num, default=0.0, help="start of a link stall [s after start]")
    add("--stall-ms", type=num, default=0.0, help="length of the stall [ms] (0: none)")
    add("--push", type=num, default=0.0, help="scripted hand: constant force [N]")
    add("--hand-amp", type=num, default=0.0, help="scripted hand: target amplitude [m]")
    add("--hand-freq", type=num, default=0.0, help="scripted hand: target frequency [Hz]")
    add("--hand-k", type=num, default=0.0, help="scripted hand: spring to its target [N/m]")
    add("--duration", type=num, default=0.0, help="run time [s] (default: until Ctrl-C)")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(func=_cmd_simulate)

    t = dsub.add_parser("test", help="a device's spec and its link's round trip, rate and losses")
    t.add_argument("url", help="serial:///dev/ttyACM0[?baud=N] or udp://HOST:PORT")
    t.add_argument("--duration", type=num, default=1.0, help="probe time [s], [0.05, 60]")
    t.add_argument("--rate", type=num, default=1000.0, help="probe frames per second, [1, 5000]")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.set_defaults(func=_cmd_test)


def _cmd_list(args: argparse.Namespace) -> int:
    try:
        from serial.tools import list_ports
    except ImportError as exc:
        raise HuleVizError("device list needs pyserial (pip install pyserial)") from exc
    ports = [
        {"device": p.device, "description": p.description, "hwid": p.hwid,
         "url": f"serial://{p.device}"}
        for p in sorted(list_ports.comports(), key=lambda p: p.device)
    ]  # fmt: skip
    emit(args, {"ports": ports}, _format_list)
    return 0


def _format_list(result: dict[str, Any]) -> str:
    if not result["ports"]:
        return "no serial ports found"
    return "\n".join(f"{p['url']:<32}{p['description']}" for p in result["ports"])


def _cmd_simulate(args: argparse.Namespace) -> int:
    from hule_viz.device.simulate import SimOptions, SimulatedDevice

    opts = SimOptions(
        transport="pty" if args.transport == "serial" else "udp", port=args.port,
        delay_ms=args.delay_ms, jitter_ms=args.jitter_ms, drop=args.drop, duration=args.duration,
        stall_at=args.stall_at, stall_ms=args.stall_ms, push=args.push, hand_amp=args.hand_amp,
        hand_freq=args.hand_freq, hand_k=args.hand_k,
    )  # fmt: skip
    sim = SimulatedDevice(opts)
    sim.start()
    info = {"url": sim.url, "pid": sim.pid, "transport": args.transport}
    if args.json:
        print(json.dumps(info), flush=True)
    else:
        print(f"simulated device at {sim.url} (Ctrl-C stops it)", flush=True)
    stop = {"now": False}

    def _stop(*_: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, _stop)
    try:
        t_end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
        while not stop["now"] and time.monotonic() < t_end + 0.5:
            if not sim.running:
                break
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    counters = sim.stop()
    print(json.dumps(counters), file=sys.stderr)
    return 0


def _cmd_test(args: argparse.Namespace) -> int:
    from hule_viz.device.linktest import link_test

    result = link_test(args.url, duration=args.duration, rate_hz=args.rate)
    emit(args, result, _format_test)
    return 0


def _format_test(r: dict[str, Any]) -> str:
    s = r["spec"]
    p50 = "n/a" if r["rtt_ms_p50"] is None else f"{r['rtt_ms_p50']:.3f}"
    p99 = "n/a" if r["rtt_ms_p99"] is None else f"{r['rtt_ms_p99']:.3f}"
    return "\n".join([
        f"device {r['url']}: {s['dof']} DoF, max force {s['max_force']:g} N, max stiffness "
        f"{s['max_stiffness']:g} N/m, max damping {s['max_damping']:g} N s/m, watchdog "
        f"{1e3 * s['watchdog_s']:g} ms",
        f"round trip p50 {p50} ms, p99 {p99} ms ({r['rtt_samples']} echoes)",
        f"{r['rate_hz']:.0f} reports/s, {r['lost']} lost, {r['bad']} bad frames",
    ])  # fmt: skip
