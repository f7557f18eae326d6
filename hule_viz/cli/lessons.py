"""``hule-viz lessons``: the lesson course (``assets/lessons.json``, :mod:`hule_viz.lessons`).

hule-viz lessons [--json]            {"lessons": [{id, title, preset, question, watch,
                                      answer, expect, ...}]}
hule-viz lessons --check ID [--json] run one headless: what it shows against its expect
                                      (exit status 1 when it does not hold)
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from hule_viz.cli.common import emit

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``lessons`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("lessons", help="list the lesson course, or run one lesson and check it")
    p.add_argument("--check", metavar="ID", help="run lesson ID headless and check its expect")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_lessons)


def _cmd_lessons(args: argparse.Namespace) -> int:
    from hule_viz.lessons import load_lessons, run_lesson  # the sessions: when run only

    if args.check:
        result = run_lesson(args.check)
        emit(args, result, _format_check)
        bad = result["differs"] or result.get("then", {}).get("differs")
        return 1 if bad else 0
    emit(args, {"lessons": load_lessons()}, _format_list)
    return 0


def _format_list(result: dict[str, Any]) -> str:
    lines = []
    for k, ls in enumerate(result["lessons"], 1):
        lines.append(f"{k:>2}. {ls['id']:<24}{ls['title']}  (preset {ls['preset']})")
    return "\n".join(lines)


def _format_check(result: dict[str, Any]) -> str:
    lines = [f"lesson {result['id']}"]
    steps = [("run", result)] + ([("then", result["then"])] if "then" in result else [])
    for label, step in steps:
        lines.append(f"  {label}: shows {json.dumps(step['shows'])}")
        lines.append(f"  {label}: expect {json.dumps(step['expect'])}")
        verdict = "holds" if not step["differs"] else "DIFFERS: " + "; ".join(step["differs"])
        lines.append(f"  {label}: {verdict}")
    return "\n".join(lines)
