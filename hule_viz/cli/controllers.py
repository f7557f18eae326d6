"""``hule-viz controllers``: every registered controller, its source package and entry point.

Each plug-in's entry point (group ``hule_viz.controllers``) is loaded, so a broken one shows
here with the reason, and the command exits with status 2 (a name clash too).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from typing import Any

from hule_viz.cli.common import emit
from hule_viz.control import ControllerLoadError, controllers, load_factory, problems

__all__ = ["register", "table"]


def register(sub: Any) -> None:
    """Add the ``controllers`` command to the sub-parsers ``sub``."""
    p = sub.add_parser(
        "controllers",
        help="list the controllers (--controller NAME): built-in and plug-ins, with their package",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_controllers)


def table() -> dict[str, Any]:
    """``{"controllers": [ControllerInfo.describe(), ...], "problems": [str, ...]}``, each
    plug-in loaded (a failure fills its ``error``)."""
    rows = []
    for info in controllers(include_hidden=True):
        with contextlib.suppress(ControllerLoadError):  # recorded in info.error
            load_factory(info.name)
        rows.append(info.describe())
    return {"controllers": rows, "problems": problems()}


def _cmd_controllers(args: argparse.Namespace) -> int:
    out = table()
    emit(args, out, _format)
    bad = [r["error"] for r in out["controllers"] if r["error"]] + out["problems"]
    for text in bad:
        print(f"hule-viz controllers: error: {text}", file=sys.stderr)
    return 2 if bad else 0


def _format(out: dict[str, Any]) -> str:
    lines = [f"{'name':<12}{'package':<22}{'entry point':<34}doc"]
    for r in out["controllers"]:
        doc = ("(hidden) " if r["hidden"] else "") + (
            f"BROKEN: {r['error']}" if r["error"] else r["doc"]
        )
        lines.append(f"{r['name']:<12}{r['package']:<22}{r['entry_point'] or '-':<34}{doc}")
    return "\n".join(lines)
