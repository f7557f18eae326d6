"""The ``hule-viz`` command line (DESIGN.md "Public surface").

Every command takes ``--json`` to print one JSON object. Bad input exits with status 2 and a
message naming the parameter and its valid range; a diverged simulation is a result
(``diverged: true``), not a crash.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz.jsonable import to_json
from hule_viz.params import CHOICES, PARAMS, ParamError

__all__ = ["build_parser", "main"]

log = logging.getLogger(__name__)


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc


def _num(text: str) -> float:
    try:
        return float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from exc


def _help(name: str) -> str:
    return PARAMS[name].describe()


def add_session_args(p: argparse.ArgumentParser) -> None:
    """Flags shared by ``run`` and ``record``."""
    p.add_argument(
        "--scenario",
        choices=CHOICES["scenario"],
        default="wall",
        help="wall: approach into a wall (Fig. 3-4); square: the square path of "
        "Fig. 5-7 with a wall in z; free: the square path without a wall",
    )
    p.add_argument("--model", choices=CHOICES["model"], default="hule7")
    p.add_argument(
        "--controller", default="vdc", help="vdc (the paper's), impedance (classical), nabic, mfai"
    )
    p.add_argument("--tf", type=_num, default=5.0, help=_help("t_f"))
    p.add_argument("--ke", type=_num, default=1000.0, help=_help("k_e"))
    p.add_argument(
        "--element",
        choices=CHOICES["element"],
        default="mass",
        help="damping element of the wall (default: varying virtual mass)",
    )
    p.add_argument("--be", type=_num, default=5.0, help=_help("b_e"))
    p.add_argument("--md", type=_num, default=0.14, help=_help("m_d"))
    p.add_argument(
        "--kd",
        type=_floats,
        default=None,
        help="K_d diagonal, 6 comma-separated values [N/m x3, Nm/rad x3]",
    )
    p.add_argument(
        "--bd",
        type=_floats,
        default=None,
        help="B_d diagonal, 6 comma-separated values [Ns/m x3, Nms/rad x3]",
    )
    p.add_argument(
        "--gamma",
        type=_num,
        default=None,
        help="NAL adaptation gain (inf freezes the estimates at the nominal model)",
    )
    p.add_argument("--delay", type=int, default=0, help="measurement delay d [samples]")
    p.add_argument("--counts", type=int, default=None, help="encoder counts per revolution")
    p.add_argument("--t-reg", type=_num, default=1.0, help="joint regulation time [s]")
    p.add_argument(
        "--q-offset",
        type=_num,
        default=0.0,
        help="random initial joint offset the regulator removes [rad]",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--duration",
        type=_num,
        default=None,
        help="simulated time [s] (default: to the end of the scenario)",
    )


def session_config(args: argparse.Namespace) -> Any:
    """SessionConfig from the shared flags (validated)."""
    from hule_viz.config import SessionConfig

    cfg = SessionConfig(
        model=args.model,
        scenario=args.scenario,
        controller=args.controller,
        t_f=args.tf,
        t_reg=args.t_reg,
        q_offset=args.q_offset,
        seed=args.seed,
    )
    cfg.env.k_e, cfg.env.element, cfg.env.b_e, cfg.env.m_d = args.ke, args.element, args.be, args.md
    if args.kd is not None:
        cfg.impedance.K_d = np.asarray(args.kd)
    if args.bd is not None:
        cfg.impedance.B_d = np.asarray(args.bd)
    if args.gamma is not None:
        cfg.vdc.gamma = args.gamma
    cfg.plant.delay = args.delay
    if args.counts is not None:
        cfg.plant.counts_per_rev = args.counts
    return cfg.validate()


def _cmd_run(args: argparse.Namespace) -> int:
    from hule_viz.session import Session

    cfg = session_config(args)
    session = Session(cfg)
    result = session.run(args.duration)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        _write_trace_csv(session, out)
        result["trace_file"] = str(out)
    if getattr(args, "plot", None):
        from hule_viz.analysis.plots import plot_contact

        result["plot_file"] = str(plot_contact(session, Path(args.plot)))
    _emit(args, result, _format_run)
    return 0


def _write_trace_csv(session: Any, out: Path) -> None:
    """Write the trace as CSV atomically (a temp file renamed into place)."""
    tmp = out.with_suffix(out.suffix + ".partial")
    tr = session.trace
    np.savetxt(tmp, tr.table(), delimiter=",", header=",".join(tr.columns), comments="", fmt="%.9g")
    tmp.replace(out)


def _format_run(r: dict[str, Any]) -> str:
    rms = r["rms"]
    lines = [
        f"{r['controller']} on '{r['scenario']}', element {r['element']}, k_e {r['k_e']:g} N/m",
        f"  passive: {r['passive']}  (min E_c {r['E_c_min']:.4g} J, eps {r['eps']:.3g} J)",
        f"  stable:  {r['stable']}  ({r['stability']})",
        f"  F_max {r['f_max']:.3g} N; RMS e_pz {rms['e_pz_mm']:.2f} mm, e_pxy {rms['e_pxy_mm']:.2f}"
        f" mm, e_o {rms['e_o_deg']:.3f} deg, |tau| {rms['tau']:.3g} N m",
        f"  {r['sim_time_s']:.2f} s simulated in {r['wall_time_s']:.2f} s"
        f" ({r['realtime_factor']:.1f}x real time)",
    ]
    if r["diverged"]:
        lines.append(f"  DIVERGED: {r['diverge_reason']}")
    return "\n".join(lines)


def _emit(
    args: argparse.Namespace, result: dict[str, Any], fmt: Callable[[dict[str, Any]], str]
) -> None:
    if args.json:
        print(json.dumps(to_json(result)))
    else:
        print(fmt(result))


def _delegate(module: str, func: str) -> Callable[[argparse.Namespace], int]:
    """A command implemented in another module (imported only when used)."""

    def run(args: argparse.Namespace) -> int:
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            raise ParamError(args.command, "this command is not available in this build") from exc
        return int(getattr(mod, func)(args))

    return run


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hule-viz",
        description="Subsystem-based adaptive impedance control (VDC + natural adaptation) of a "
        "7-DoF haptic upper-limb exoskeleton: run, sweep Z-width, compare, serve.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run one scenario headless and print its summary")
    add_session_args(p)
    p.add_argument("--out", help="write the control-rate trace as CSV to this file")
    p.add_argument("--plot", help="write the contact-force and E_c(t) figure (PNG) here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("serve", help="the live web page (Viser) and the HTTP API")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1; another exposes the page and API)",
    )
    p.add_argument("--port", type=int, default=8080, help="Viser page port")
    p.add_argument("--api-port", type=int, default=8000, help="HTTP API port (0 = no API)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_delegate("hule_viz.server.app", "cli_serve"))

    p = sub.add_parser("api", help="the HTTP API alone (FastAPI under uvicorn)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; another exposes the API)")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--recordings", default="recordings", help="recordings directory")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_delegate("hule_viz.server.api", "cli_api"))

    p = sub.add_parser("zwidth", help="Z-width sweep: largest passive k_e per damping value")
    p.add_argument("--element", choices=("damping", "mass", "tdpa"), default="mass")
    p.add_argument("--values", default="paper", help="'paper' or START:STOP:STEP")
    p.add_argument("--model", choices=CHOICES["model"], default="hule7")
    p.add_argument("--controller", default="vdc")
    p.add_argument("--tf", type=_num, default=5.0, help=_help("t_f"))
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    p.add_argument("--eps", type=_num, default=None,
                   help="passivity tolerance, fraction of the peak spring energy (default 0.02)")
    p.add_argument("--checks", type=int, default=None,
                   help="number of damping values at which the passive set is checked to be an"
                        " interval")
    p.add_argument("--no-cache", action="store_true", help="recompute even if cached")
    p.add_argument("--out", help="directory for JSON, CSV and PNG")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_delegate("hule_viz.analysis.zwidth", "cli_zwidth"))

    p = sub.add_parser("compare", help="Table I: controllers on the square path")
    p.add_argument("--out", help="write Markdown (.md) or JSON (.json) here")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_delegate("hule_viz.analysis.compare", "cli_compare"))

    p = sub.add_parser("record", help="run a scenario and record it to a file")
    add_session_args(p)
    p.add_argument("--out", required=True, help="recording file")
    p.add_argument("--decimate", type=int, default=1,
                   help="store every N-th control-rate row (all rows are hashed)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_delegate("hule_viz.recording", "cli_record"))

    p = sub.add_parser("replay", help="re-run a recording headless")
    p.add_argument("file")
    p.add_argument(
        "--check",
        action="store_true",
        help="verify the traces match the recording; exit 1 otherwise",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_delegate("hule_viz.recording", "cli_replay"))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    from hule_viz.control import UnknownController

    try:
        return int(args.func(args))
    except (ParamError, UnknownController) as exc:
        if getattr(args, "json", False):
            print(json.dumps({"error": str(exc)}))
        print(f"hule-viz {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
