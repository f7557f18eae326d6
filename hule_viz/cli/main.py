"""The ``hule-viz`` command line: one sub-command per module of this package.

Every command takes ``--json`` to print one JSON object. Bad input exits with status 2 and a
message naming the parameter and its valid range; a diverged simulation is a result
(``diverged: true``), not a crash.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence

from hule_viz.cli import compare, lessons, plant, record, run, serve, study, zwidth
from hule_viz.cli import controllers as controllers_cmd
from hule_viz.cli import device as device_cmd
from hule_viz.control import UnknownController
from hule_viz.errors import HuleVizError

__all__ = ["build_parser", "main"]

COMMANDS = (run, serve, zwidth, study, compare, record, plant, lessons, controllers_cmd,
            device_cmd)
"""The modules that register sub-commands, in the order ``--help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    """The whole ``hule-viz`` parser."""
    parser = argparse.ArgumentParser(
        prog="hule-viz",
        description="Subsystem-based adaptive impedance control (VDC + natural adaptation) of a "
        "7-DoF haptic upper-limb exoskeleton: run, sweep Z-width, compare, serve.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (2 for bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args))
    except (HuleVizError, UnknownController) as exc:
        if getattr(args, "json", False):
            print(json.dumps({"error": str(exc)}))
        print(f"hule-viz {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
