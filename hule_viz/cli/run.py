"""``hule-viz run``: one scenario headless, its summary printed (``--json`` for one object).

On the paddle the wall scenario is the paddle's wall trial
(:func:`hule_viz.analysis.paddle.wall_trial.paddle_wall_trial`: a bounce at 0.1 m/s for the
passivity verdict, a 1 N push for the stability verdict; ``--duration`` is the push's length):
the paddle's controller renders the wall force and nothing else, so no trajectory would carry
it into the wall.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz.cli.common import add_session_args, emit, session_config

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``run`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("run", help="run one scenario headless and print its summary")
    add_session_args(p)
    p.add_argument(
        "--preset",
        metavar="ID",
        help="start from a classroom preset (assets/presets.json: its parameters, plant and hand "
        "intent; flags given beside it override them) and report its expected outcome",
    )
    p.add_argument("--out", help="write the control-rate trace as CSV to this file")
    p.add_argument("--plot", help="write the contact-force and E_c(t) figure (PNG) here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_run)


def _cmd_run(args: argparse.Namespace) -> int:
    from hule_viz.session import Session

    preset: dict[str, Any] | None = None
    if args.preset:
        from hule_viz.presets import get_preset, preset_config

        preset = get_preset(args.preset)
        cfg = session_config(args, base=preset_config(preset))
    else:
        cfg = session_config(args)
        if cfg.model == "paddle" and cfg.scenario == "wall":
            return _paddle_wall(args, cfg)
    session = Session(cfg)
    if preset is not None:
        _apply_hand(session, preset)
    result = session.run(args.duration)
    if preset is not None:
        from hule_viz.presets import check_expect

        result["preset"] = preset["id"]
        result["expect"] = dict(preset.get("expect") or {})
        result["expect_failures"] = check_expect(preset, result)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        _write_trace_csv(session, out)
        result["trace_file"] = str(out)
    if getattr(args, "plot", None):
        from hule_viz.analysis.plots import plot_contact

        result["plot_file"] = str(plot_contact(session, Path(args.plot)))
    emit(args, result, _format_run)
    return 0


def _paddle_wall(args: argparse.Namespace, cfg: Any) -> int:
    """The paddle's wall trial of ``cfg``: its verdicts, the closed forms beside them."""
    import time

    from hule_viz.analysis.paddle.wall_trial import (
        PADDLE_PUSH_S,
        closed_forms_for,
        paddle_wall_trial,
    )
    from hule_viz.errors import ParamError

    for flag in ("out", "plot"):
        if getattr(args, flag, None):
            raise ParamError(flag, "the paddle's wall trial is two experiments, not one trace")
    t0 = time.perf_counter()
    push_s = PADDLE_PUSH_S if args.duration is None else float(args.duration)
    r = paddle_wall_trial(cfg, push_s=push_s)
    env = cfg.env
    out: dict[str, Any] = {
        "model": "paddle", "scenario": "wall", "controller": "render", "trial": "paddle",
        "element": env.element, "k_e": env.k_e, "b_e": env.b_e, "m_d": env.m_d,
        **r, "push_s": push_s, "diverge_reason": "diverged" if r["diverged"] else "",
        "closed_forms": None, "wall_time_s": time.perf_counter() - t0,
    }  # fmt: skip
    if str(env.element) in ("damping", "none"):  # the closed forms are for B = b_e (none: 0)
        B = float(env.b_e) if str(env.element) == "damping" else 0.0
        out["closed_forms"] = closed_forms_for("damping", B, cfg.plant)
    emit(args, out, _format_paddle)
    return 0


def _format_paddle(r: dict[str, Any]) -> str:
    cf = r["closed_forms"]
    lines = [
        f"paddle wall trial, element {r['element']}, k_e {r['k_e']:g} N/m, delay {r['delay']} "
        f"samples, T {r['T'] * 1e3:g} ms",
        f"  bounce at 0.1 m/s: passive {r['passive']} (min E_c {r['E_c_min']:.4g} J, E_c after"
        f" {r['E_c_end']:.4g} J, eps {r['eps']:.3g} J), {r['contact_entries']} contact entries,"
        f" F_max {r['f_max']:.3g} N",
        f"  1 N push for {r['push_s']:g} s: stable {r['stable']} ({r['stability']})",
    ]
    if cf is not None:
        lines.append(
            f"  closed forms: stability k_e < {cf['k_stability']:.5g} N/m, port passivity k_e <"
            f" {cf['k_passivity']:.5g} N/m"
        )
    if r.get("safety_cut"):
        lines.append(f"  safety cut: {r['safety_cut']}")
    return "\n".join(lines)


def _apply_hand(session: Any, preset: dict[str, Any]) -> None:
    """The preset's hand intent: a pull toward ``offset`` (3,) [m] from the hand's start."""
    hand = preset.get("hand")
    if hand:
        target = session.x_start + np.asarray(hand.get("offset", (0.0, 0.0, 0.0)), dtype=float)
        session.set_hand_target(target, float(hand.get("stiffness", 300.0)))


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
    if "preset" in r:
        kept = (
            "kept" if not r["expect_failures"] else "NOT kept: " + "; ".join(r["expect_failures"])
        )
        lines.append(f"  preset {r['preset']}: expected {r['expect']} -> {kept}")
    return "\n".join(lines)
