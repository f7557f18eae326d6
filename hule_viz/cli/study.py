"""``hule-viz study FILE``: a parameter study of Z-width sweeps from a TOML or JSON grid.

The file format: :mod:`hule_viz.analysis.zwidth.study`. Every point is a cached sweep; the
study writes one tidy CSV and a figure into ``--out`` (default ``study_<name>/``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hule_viz.cli.zwidth import add_sweep_args, make_executor
from hule_viz.jsonable import to_json

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``study`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("study", help="parameter study: Z-width sweeps over a grid of settings")
    p.add_argument("file", help="study file (.toml or .json)")
    p.add_argument("--out", default=None, help="output folder (default: study_<name>/)")
    p.add_argument("--dry-run", action="store_true", help="validate and list the points only")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_sweep_args(p)
    p.set_defaults(func=_cmd_study)


def _cmd_study(args: argparse.Namespace) -> int:
    from hule_viz.analysis.zwidth.study import load_study, run_study, write_study

    study = load_study(args.file)
    summary: dict[str, Any] = {
        "name": study.name, "elements": study.elements, "values": study.values,
        "factors": study.factors, "points": study.points,
    }  # fmt: skip
    if args.dry_run:
        _emit(args, summary, f"{study.name}: {len(study.points)} points x "
              f"{len(study.elements)} elements: {study.points}")  # fmt: skip
        return 0
    executor = make_executor(args)
    total = len(study.points) * len(study.elements)
    bar = tqdm(total=total, desc=f"study {study.name}", unit="sweep",
               disable=True if args.json else None)  # fmt: skip
    try:
        rows = run_study(
            study, progress=lambda done, _n: bar.update(done - bar.n),
            workers=int(args.workers or 1), use_cache=not args.no_cache,
            cache_dir=None if args.cache_dir is None else Path(args.cache_dir), executor=executor,
            lookahead=args.lookahead,
        )  # fmt: skip
    finally:
        bar.close()
        if executor is not None:
            executor.close()
    out = Path(args.out) if args.out else Path(f"study_{study.name}")
    summary["files"] = write_study(study, rows, out)
    summary["rows"] = len(rows)
    hits = sum(1 for r in rows if r["cache"] == "hit")
    files = summary["files"]
    _emit(args, summary, f"{study.name}: {len(study.points)} points, {len(rows)} rows "
          f"({hits} from the cache) -> {files['csv']}, {files['png']}")  # fmt: skip
    return 0


def _emit(args: argparse.Namespace, obj: dict[str, Any], text: str) -> None:
    print(json.dumps(to_json(obj)) if args.json else text)
