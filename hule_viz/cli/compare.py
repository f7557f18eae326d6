"""``hule-viz compare``: Table I, every controller on the square path of Fig. 6."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from hule_viz.cli.common import add_plant_args, plant_config

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``compare`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("compare", help="Table I: controllers on the square path")
    p.add_argument("--out", help="write Markdown (.md) or JSON (.json) here")
    p.add_argument(
        "--controllers",
        help="comma-separated controllers to compare (default: the four of Table I; "
        "hule-viz controllers lists every registered one)",
    )
    add_plant_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_compare)


def _cmd_compare(args: argparse.Namespace) -> int:
    """Run the table, print it, optionally save it (Markdown or JSON by the suffix)."""
    from hule_viz.analysis.compare import CONTROLLERS, compare, markdown  # when run only
    from hule_viz.params import validate_param

    names = tuple(args.controllers.split(",")) if args.controllers else CONTROLLERS
    for name in names:
        validate_param("controller", name)  # exit 2 naming the valid controllers
    result = compare(names, plant=plant_config(args))
    text = markdown(result)
    if args.out:
        path = Path(args.out)
        path.write_text(json.dumps(result, indent=1) + "\n" if path.suffix == ".json" else text)
    if args.json:
        print(json.dumps(result))
    else:
        print(text, end="")
    return 0
