"""``hule-viz serve`` (the live page and the API) and ``hule-viz api`` (the API alone)."""

from __future__ import annotations

import argparse
import json
import signal
from typing import Any

from hule_viz.cli.common import add_plant_args, plant_config
from hule_viz.commands import check_time_scale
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
    app = ServeApp(
        args.host,
        args.port,
        args.api_port or None,
        session=Session(cfg, live=True),
        per_client=args.per_client,
        max_clients=args.max_clients,
        runtime_kw={"time_scale": time_scale},
    )
    app.start()
    info = {
        "url": app.url,
        "api_url": app.api_url,
        "controller": cfg.controller,
        "plant": cfg.plant.profile,
        "per_client": args.per_client,
    }
    if getattr(args, "json", False):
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


def cli_api(args: argparse.Namespace) -> int:
    """``hule-viz api``: serve the HTTP API alone (headless sessions only) until interrupted."""
    import uvicorn

    from hule_viz.analysis.zwidth.workers import start_early
    from hule_viz.server.api import create_app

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
