"""``hule-viz serve`` (the live page and the API) and ``hule-viz api`` (the API alone)."""

from __future__ import annotations

import argparse
import json
import signal
from typing import Any

from hule_viz.cli.common import add_plant_args, plant_config
from hule_viz.commands import DEVICE_MODES, DeviceCommand, check_time_scale
from hule_viz.config import SessionConfig
from hule_viz.errors import ParamError

__all__ = ["cli_api", "cli_serve", "register"]


def register(sub: Any) -> None:
    """Add the ``serve`` and ``api`` commands to the sub-parsers ``sub``."""
    p = sub.add_parser("serve", help="the live web page (Viser) and the HTTP API")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1; another exposes the page and API)",
    )
    p.add_argument("--port", type=int, default=8080, help="Viser page port")
    p.add_argument("--api-port", type=int, default=8000, help="HTTP API port (0 = no API)")
    p.add_argument(
        "--per-client",
        action="store_true",
        help="a sandbox per browser: each gets its own live session and loop",
    )
    p.add_argument(
        "--max-clients",
        type=int,
        default=4,
        help="most sandboxes at once with --per-client, range [1, 64] (default 4)",
    )
    p.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        help="simulated time per wall-clock time of the live session, range [0.01, 1] "
        "(default 1: real time; 0.05: twenty times slower, the same control steps)",
    )
    p.add_argument(
        "--classroom",
        action="store_true",
        help="a class on the LAN: a sandbox per student, a join code, teacher, student and "
        "projector tokens (required for a --host beyond loopback)",
    )
    p.add_argument("--join-code", default=None, help="the class's code (default: a random one)")
    p.add_argument(
        "--audit",
        default="classroom-audit.jsonl",
        help="the classroom's audit log, JSON lines (default classroom-audit.jsonl)",
    )
    p.add_argument(
        "--allow-host",
        action="append",
        default=[],
        help="another name the servers answer to (a reverse proxy's); repeatable",
    )
    p.add_argument(
        "--device",
        default=None,
        metavar="URL",
        help="a haptic device as the hand (docs/device_port.md): serial:///dev/ttyACM0, "
        "udp://HOST:PORT or haply://HOST:PORT; hule-viz device simulate prints one",
    )
    p.add_argument(
        "--device-mode",
        choices=DEVICE_MODES,
        default="hand",
        help="hand: the device moves the hand and feels the coupling (default); local: its "
        "firmware renders the wall itself (slow links)",
    )
    add_plant_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cli_serve)

    p = sub.add_parser("api", help="the HTTP API alone (FastAPI under uvicorn)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1; another exposes the API)",
    )
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--recordings", default="recordings", help="recordings directory")
    add_plant_args(p)  # the plant of new sessions that do not name one
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cli_api)


def _base_config(args: argparse.Namespace) -> SessionConfig:
    """The defaults with the plant flags applied (ParamError naming the field and its range)."""
    cfg = SessionConfig()
    cfg.plant = plant_config(args)
    return cfg.validate()


def cli_serve(args: argparse.Namespace) -> int:
    """``hule-viz serve``: run until Ctrl-C. ``--json`` prints {"url", "api_url"} once started."""
    from hule_viz.server.app import ServeApp  # the page's stack loads only when used
    from hule_viz.session import Session

    cfg = _base_config(args)  # ParamError: exit 2, before any server starts
    if not 1 <= args.max_clients <= 64:
        raise ParamError("max_clients", f"{args.max_clients} out of range [1, 64]")
    time_scale = check_time_scale(getattr(args, "time_scale", 1.0))  # ParamError: exit 2
    room = _classroom(args) if getattr(args, "classroom", False) else None
    device = getattr(args, "device", None)
    if device is not None:
        device = device_url(device)  # ParamError "--device": exit 2, before any server starts
        if args.per_client or room is not None:
            raise ParamError("--device", "one device drives one session: not with --per-client "
                             "or --classroom")  # fmt: skip
    app = ServeApp(
        args.host,
        args.port,
        args.api_port or None,
        session=Session(cfg, live=True),
        per_client=args.per_client or room is not None,
        max_clients=args.max_clients,
        runtime_kw={"time_scale": time_scale},
        room=room,
        allow_hosts=tuple(getattr(args, "allow_host", None) or ()),
    )
    app.check_bind()  # ParamError "host": exit 2, saying how to bind safely
    app.start()
    if device is not None:
        _connect_device(app, device, getattr(args, "device_mode", "hand"))
    info = {
        "url": app.url,
        "api_url": app.api_url,
        "controller": cfg.controller,
        "plant": cfg.plant.profile,
        "per_client": app.per_client,
        **({"device": device} if device is not None else {}),
    }
    if room is not None:
        print_classroom(room, getattr(args, "json", False))
    elif getattr(args, "json", False):
        print(json.dumps(info), flush=True)
    else:
        tail = f", API at {app.api_url}" if app.api_url else ""
        print(f"hule-viz: live page at {app.url}{tail} (Ctrl-C stops)", flush=True)

    def _on_signal(signum: int, frame: Any) -> None:
        app.request_stop()

    old_term = signal.signal(signal.SIGTERM, _on_signal)
    old_int = signal.getsignal(signal.SIGINT)
    try:
        app.wait()
    except KeyboardInterrupt:
        pass
    finally:
        # a second Ctrl-C must not cut the shutdown short (ports and the loop process)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            app.stop()
        finally:
            signal.signal(signal.SIGTERM, old_term)
            signal.signal(signal.SIGINT, old_int)
    return 0


DEVICE_URLS = (
    "serial:///dev/ttyACM0[?baud=N] (a Hapkit on USB), udp://HOST:PORT (the port's frames "
    "over UDP) or haply://HOST:PORT[?axis=y] (a Haply Inverse3's service)"
)
"""The forms of a device URL, as ``--device``'s errors state them."""


def device_url(url: str) -> str:
    """``url`` when it is a device URL of one of :data:`DEVICE_URLS`' forms (raises
    :class:`ParamError` naming ``--device`` otherwise)."""
    from hule_viz.device.transport import parse_url

    url = url.strip()
    if url.startswith("haply://"):
        rest = url[len("haply://") :].split("?", 1)[0]
        host, _, port = rest.rpartition(":")
        if host and port.isdigit() and 1 <= int(port) <= 65535:
            return url
        raise ParamError("--device", f"{url!r} is not a device URL: {DEVICE_URLS}")
    try:
        parse_url(url)
    except ParamError as exc:
        raise ParamError(
            "--device", f"{url!r} is not a device URL ({exc.message}); {DEVICE_URLS}"
        ) from None
    return url


def _connect_device(app: Any, url: str, mode: str) -> None:
    """Attach the device at ``url`` to the live session; a failure stops the app and raises
    :class:`ParamError` naming ``--device``."""
    from hule_viz.errors import HuleVizError

    try:
        app.runtime.apply(DeviceCommand("connect", url, mode), timeout=15.0)
    except (HuleVizError, TimeoutError, RuntimeError) as exc:
        app.stop()
        raise ParamError("--device", f"{url}: could not connect: {exc}") from None


def _classroom(args: argparse.Namespace) -> Any:
    """The classroom of ``serve --classroom`` (ParamError for a bad join code)."""
    from hule_viz.server.classroom import Classroom
    from hule_viz.server.classroom.join import CODE_ALPHABET, CODE_LENGTH

    code = getattr(args, "join_code", None)
    if code is not None and (
        len(code) != CODE_LENGTH or any(c not in CODE_ALPHABET for c in code.upper())
    ):
        raise ParamError(
            "join_code", f"{CODE_LENGTH} characters of {CODE_ALPHABET} (no 0, O, 1 or I)"
        )
    return Classroom(join_code=code, audit_path=getattr(args, "audit", None))


def print_classroom(room: Any, as_json: bool) -> None:
    """The classroom's start: one JSON line, or the LAN URLs, code, QR code and teacher URL."""
    from hule_viz.server.classroom.qr import qr_text

    u = room.urls
    info = {
        "url": u.get("url"),
        "api_url": u.get("api_url"),
        "lan_urls": u.get("lan_urls", []),
        "join_code": room.join_code,
        "teacher_token": room.teacher.token,
        "teacher_url": u.get("teacher_url"),
        "join_url": u.get("join_url"),
        "projector_url": u.get("projector_url"),
    }
    if as_json:
        print(json.dumps(info), flush=True)
        return
    lan = ", ".join(info["lan_urls"]) or "(loopback only: this machine)"
    print(
        f"hule-viz classroom (Ctrl-C stops)\n"
        f"  live page on the LAN: {lan}\n"
        f"  join code:            {room.join_code}\n"
        f"  students join at:     {info['join_url']}\n"
        f"{qr_text(str(info['join_url']))}\n"
        f"  teacher's dashboard (keep it to yourself): {info['teacher_url']}\n"
        f"  projector view:       {info['projector_url']}",
        flush=True,
    )


def cli_api(args: argparse.Namespace) -> int:
    """``hule-viz api``: serve the HTTP API alone (headless sessions only) until interrupted."""
    import uvicorn

    from hule_viz.analysis.zwidth.workers import start_early
    from hule_viz.server.api import create_app
    from hule_viz.server.classroom.hosts import is_loopback

    if not is_loopback(args.host):  # before anything binds
        raise ParamError(
            "host",
            f"{args.host!r} would expose the API to the network without any token: keep "
            "--host 127.0.0.1, or run hule-viz serve --classroom (tokens and roles)",
        )

    app = create_app(
        recordings_dir=getattr(args, "recordings", None) or "recordings", base=_base_config(args)
    )
    url = f"http://{args.host}:{args.port}"
    info = {"url": url, "docs": f"{url}/docs", "openapi": f"{url}/openapi.json"}
    if getattr(args, "json", False):
        print(json.dumps(info), flush=True)
    else:
        print(f"hule-viz API on {url} (docs at {url}/docs); Ctrl-C stops", flush=True)
    start_early()  # the Z-width sweeps' worker template, from this (main) thread
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")
    return 0
