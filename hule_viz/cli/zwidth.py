"""``hule-viz zwidth``: the Z-width sweep (largest passive and stable k_e per element value).

Takes every session flag of ``hule-viz run`` (K_d, B_d, t_f, controller, gamma, delay, plant
profile and fields, ...): the sweep runs the Z-width trial with them, echoes them under
``settings.session`` and caches per setting. ``--ke``, ``--be``, ``--md`` and ``--duration``
are refused (the sweep sets k_e and the element's value; the trial has its own length), and so
is a scenario other than ``wall``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hule_viz.analysis.zwidth.settings import ENERGIES
from hule_viz.cli.common import add_session_args, flag_values, num, session_config
from hule_viz.errors import ParamError
from hule_viz.jsonable import to_json

__all__ = ["add_sweep_args", "make_executor", "register"]

_SWEPT = {"k_e": "--ke", "b_e": "--be", "m_d": "--md"}
"""Session flags the sweep sets itself."""
_ELEMENTS = ("damping", "mass", "tdpa")
"""Elements with a Z-width sweep."""
_PADDLE_FLAGS = ("element", "model", "scenario", "plant", "plant_set", "delay", "counts_per_rev")
"""Session flags a paddle trial uses (its bounce and push take no controller gains, no
trajectory timing and no hand): the others are refused on the paddle."""


def register(sub: Any) -> None:
    """Add the ``zwidth`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("zwidth", help="Z-width sweep: largest passive k_e per damping value")
    add_session_args(p)
    p.add_argument("--values", default="paper", help="'paper', START:STOP:STEP or a,b,c")
    p.add_argument(
        "--energy",
        choices=ENERGIES,
        default="port",
        help="the energy the passivity verdict judges (eq. 27): port (E_c, the true handle"
        " motion) or measured (E_meas, the measured penetration and the commanded force);"
        " a safety cut fails it either way (default port)",
    )
    p.add_argument(
        "--resolution",
        type=num,
        default=0.02,
        help="the search's resolution: each k_max's bracket hi/lo - 1 <= R (default 0.02)",
    )
    p.add_argument(
        "--coarse",
        type=num,
        default=0.0,
        help="coarse to fine: every value first to this resolution (e.g. 0.1), then each"
        " refined to --resolution (default 0: straight to --resolution)",
    )
    p.add_argument(
        "--eps",
        type=num,
        default=None,
        help="passivity tolerance, fraction of the peak spring energy (default 0.02)",
    )
    p.add_argument(
        "--checks",
        type=int,
        default=None,
        help="number of element values at which the passive set is checked to be an interval",
    )
    p.add_argument(
        "--elements",
        help="several elements in one sweep, comma separated (damping,mass): one pool of"
        " workers, the value 0 searched once, each element cached as its own sweep",
    )
    p.add_argument("--out", help="directory for JSON, CSV and PNG")
    p.add_argument("--json", action="store_true")
    add_sweep_args(p)
    p.set_defaults(func=cli_zwidth)  # fmt: skip


def add_sweep_args(p: argparse.ArgumentParser) -> None:
    """Flags of how a sweep runs (shared with ``hule-viz study``)."""
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    p.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local: this machine's process pool; dask: a dask.distributed cluster"
        " (pip install 'hule-viz[cluster]')",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="dask scheduler address (default with --executor dask: a LocalCluster of"
        " --workers processes started for the run)",
    )
    p.add_argument(
        "--batch",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="run the trials in lockstep batches (hule_viz.batch; the same results as"
        " --no-batch, the serial reference)",
    )
    p.add_argument(
        "--lookahead",
        type=int,
        default=None,
        metavar="N",
        help="also run the k_e each search would ask next after either verdict, N levels deep"
        " (the same results; worth it with idle workers; default 1 with --workers 2 or more and"
        " on dask, 0 with --workers 1)",
    )
    p.add_argument("--no-cache", action="store_true", help="recompute even if cached")
    p.add_argument(
        "--cache-dir", default=None,
        help="cache folder read first and written (default: the user cache; a developer writes"
        " the bundled results with assets/zwidth/cache)",
    )  # fmt: skip


def make_executor(args: argparse.Namespace) -> Any:
    """The executor of ``--executor``, ``--workers`` and ``--batch``."""
    workers = int(args.workers or 1)
    if not 1 <= workers <= 64:
        raise ParamError("workers", f"must be an integer in [1, 64]; got {workers}")
    if args.executor == "local":
        if args.scheduler:
            raise ParamError("scheduler", "needs --executor dask")
        from hule_viz.analysis.zwidth import LocalExecutor

        return LocalExecutor(workers, batch=args.batch)
    from hule_viz.analysis.zwidth.dask_executor import DaskExecutor

    return DaskExecutor(scheduler=args.scheduler, workers=workers, batch=args.batch)


class _Bar:
    """tqdm bar over the fraction done (on a terminal only; the sweep reports fractions)."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.bar = tqdm(
            total=1000, desc=label, disable=None if enabled else True, leave=True,
            bar_format="{desc} {bar} {percentage:5.1f} % {elapsed}",
        )  # fmt: skip

    def __call__(self, frac: float) -> None:
        n = round(1000 * frac)
        if n > self.bar.n:
            self.bar.update(n - self.bar.n)
        if frac >= 1.0:
            self.bar.close()


def sweep_config(args: argparse.Namespace) -> tuple[str, Any]:
    """(element, SessionConfig) of the session flags, refusing the ones the sweep sets.

    Raises:
        ParamError: a swept or meaningless flag, an element without a sweep, a bad value.
    """
    given = flag_values(args)
    for name, flag in _SWEPT.items():
        if name in given:
            raise ParamError(name, f"{flag}: the Z-width sweep sets {name} itself")
    if getattr(args, "duration", None) is not None:
        raise ParamError("duration", "the Z-width trial runs to its own end")
    if given.get("scenario", "wall") != "wall":
        raise ParamError("scenario", "the Z-width trial is the wall scenario")
    element = str(given.get("element") or "mass")
    _check_element("element", element)
    cfg = session_config(args)
    if cfg.model == "paddle":
        for name in given:
            if name not in _PADDLE_FLAGS:
                raise ParamError(
                    name, "has no effect on the paddle's Z-width trial (a bounce and a push on"
                    " the rendered wall: no controller gains, trajectory or hand)",
                )  # fmt: skip
        from hule_viz.analysis.paddle.wall_trial import paddle_plant

        paddle_plant(cfg.plant)  # a plant field with no part on the paddle: refused here
    return element, cfg


def _check_element(name: str, element: str) -> None:
    if element not in _ELEMENTS:
        raise ParamError(name, f"must be one of {', '.join(_ELEMENTS)}; got {element!r}")


def sweep_elements(args: argparse.Namespace, element: str) -> list[str]:
    """The elements of the sweep: ``--elements a,b`` (each once, in order), else ``element``.

    Raises:
        ParamError: an empty list or an element without a sweep (named ``elements``).
    """
    if not getattr(args, "elements", None):
        return [element]
    out: list[str] = []
    for el in (e.strip() for e in str(args.elements).split(",")):
        _check_element("elements", el)
        if el not in out:
            out.append(el)
    if not out:
        raise ParamError("elements", "must list at least one of " + ", ".join(_ELEMENTS))
    return out


def cli_zwidth(args: argparse.Namespace) -> int:
    """``hule-viz zwidth``: sweep, print (or ``--json``), write ``--out DIR``."""
    from hule_viz.analysis.zwidth import (
        ZwidthSettings,
        format_result,
        parse_values,
        run_zwidth_many,
        settings_for_session,
        write_outputs,
    )

    element, cfg = sweep_config(args)
    elements = sweep_elements(args, element)
    jobs = {el: parse_values(args.values, el) for el in elements}
    if not 0.001 <= float(args.resolution) <= 0.5:
        raise ParamError("resolution", f"{args.resolution:g} out of range [0.001, 0.5]")
    base = ZwidthSettings(
        eps_fraction=-1.0 if args.eps is None else float(args.eps), energy=str(args.energy),
        rel_tol=float(args.resolution), coarse=float(args.coarse),
    )  # fmt: skip
    base.validate()
    s = settings_for_session(cfg, base)
    executor = make_executor(args)
    bar = _Bar(f"zwidth {','.join(elements)}", enabled=not args.json)
    try:
        results = run_zwidth_many(
            jobs, model=s.model, t_f=s.t_f, controller=s.controller, settings=s,
            workers=int(args.workers or 1), progress=bar, use_cache=not args.no_cache,
            interval_points=3 if args.checks is None else int(args.checks),
            cache_dir=None if args.cache_dir is None else Path(args.cache_dir), executor=executor,
            lookahead=args.lookahead,
        )  # fmt: skip
    finally:
        bar.bar.close()
        if executor is not None:
            executor.close()
    for result in results.values():
        if args.out:
            result["files"] = write_outputs(result, Path(args.out))
    if args.json:
        one = len(elements) == 1 and not args.elements
        print(json.dumps(to_json(results[element] if one else {"results": results})))
    else:
        print("\n\n".join(format_result(r) for r in results.values()))
    return 0
