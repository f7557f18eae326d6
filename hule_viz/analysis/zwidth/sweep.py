"""``run_zwidth``: one element's sweep, from the cache when possible (the library entry point).

The paper's Fig. 4a (Sec. V-VI): for each element value, the largest wall stiffness k_e [N/m]
the HULE renders passively (and stably) in the Z-width trial (:mod:`.trial`), found by the
search of :mod:`.search` run by :mod:`.scheduler`. Protocol and commands: ``docs/zwidth.md``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from hule_viz.config import SessionConfig
from hule_viz.errors import ParamError

from .cache import cache_load, cache_store, params_key
from .executor import Executor
from .scheduler import CancelFlag, run_sweeps
from .settings import CRITERIA, ELEMENT_PARAM, PAPER_VALUES, ZwidthSettings
from .trial import TrialResult

__all__ = [
    "PointCallback",
    "run_zwidth",
    "run_zwidth_many",
    "run_zwidth_session",
    "settings_for_session",
]

PointCallback = Callable[[float, float | None, float | None], None]
"""on_point(element value, k_max [N/m] (passive), k_max_stable [N/m]); None: not searched."""


def run_zwidth(
    element: str,
    values: list[float] | None = None,
    model: str = "hule7",
    t_f: float = 5.0,
    workers: int = 1,
    progress: Callable[[float], None] | None = None,
    *,
    controller: str = "",
    use_cache: bool = True,
    interval_points: int = 3,
    settings: ZwidthSettings | None = None,
    on_trial: Callable[[TrialResult], None] | None = None,
    on_point: PointCallback | None = None,
    on_band: Callable[[dict[str, Any]], None] | None = None,
    cancel: CancelFlag | None = None,
    executor: Executor | None = None,
    cache_dir: Path | None = None,
    batch: bool = True,
    lookahead: int | None = None,
) -> dict[str, Any]:
    """The ``hule-viz zwidth --json`` object of one element, from the cache when possible.

    element: damping, mass or tdpa; values: element values (b_e [Ns/m], m_d [kg], alpha_max
    [Ns/m]; None = the paper's grid); t_f: approach duration [s]; workers: processes;
    progress: called with the fraction done in [0, 1] after every finished trial; on_trial:
    each finished trial; on_point: (value, k_max, k_max_stable) as each value's search ends
    (all points at once on a cache hit); on_band: each value's point (its brackets, the band
    lo..hi of each criterion, and ``resolution``) as it reaches each pass's resolution (coarse to
    fine, ``settings.coarse``; a cache hit's points at their final resolution); cancel: a flag
    (``threading.Event``) checked between trials (raises :class:`.scheduler.SweepCancelled`);
    executor: where trials run (default: a local pool of ``workers``, in lockstep batches
    unless ``batch`` is False: the same results); cache_dir: the cache folder read first and
    written (default: the writable cache, :mod:`.cache`); lookahead: look-ahead depth
    (:func:`.scheduler.run_sweeps`).

    Raises:
        ParamError: a bad element, model, value list or t_f.
    """

    def point(_element: str, value: float, k: float | None, ks: float | None) -> None:
        assert on_point is not None
        on_point(value, k, ks)

    def band(_element: str, p: dict[str, Any]) -> None:
        assert on_band is not None
        on_band(p)

    return run_zwidth_many(
        {element: values}, model, t_f, workers, progress, controller=controller,
        use_cache=use_cache, interval_points=interval_points, settings=settings,
        on_trial=on_trial, on_point=None if on_point is None else point,
        on_band=None if on_band is None else band, cancel=cancel,
        executor=executor, cache_dir=cache_dir, batch=batch, lookahead=lookahead,
    )[element]  # fmt: skip


def run_zwidth_many(
    elements: Mapping[str, list[float] | None],
    model: str = "hule7",
    t_f: float = 5.0,
    workers: int = 1,
    progress: Callable[[float], None] | None = None,
    *,
    controller: str = "",
    use_cache: bool = True,
    interval_points: int = 3,
    settings: ZwidthSettings | None = None,
    on_trial: Callable[[TrialResult], None] | None = None,
    on_point: Callable[[str, float, float | None, float | None], None] | None = None,
    on_band: Callable[[str, dict[str, Any]], None] | None = None,
    cancel: CancelFlag | None = None,
    executor: Executor | None = None,
    cache_dir: Path | None = None,
    batch: bool = True,
    lookahead: int | None = None,
) -> dict[str, dict[str, Any]]:
    """:func:`run_zwidth` of several elements (element -> values, None = the paper's grid) in
    one sweep: one pool of workers, and the value 0 searched once (it is the same experiment
    for every element). Each element is cached under its own key, the key (and the points) of
    :func:`run_zwidth` of that element alone; the ones found there are not recomputed.
    on_point: (element, value, k_max, k_max_stable); on_band: (element, point) at each pass's
    resolution. Returns element -> result.
    """
    if not elements:
        raise ParamError("element", "no element to sweep")
    jobs: dict[str, list[float]] = {}
    for element, values in elements.items():
        if element not in ELEMENT_PARAM:
            raise ParamError(
                "element", f"must be one of {', '.join(ELEMENT_PARAM)}; got {element!r}"
            )
        if model == "paddle" and element == "tdpa":
            raise ParamError("element", "tdpa is not available on the paddle model")
        jobs[element] = (
            list(PAPER_VALUES[element]) if values is None else [float(v) for v in values]
        )
    if not isinstance(workers, int) or not (1 <= workers <= 64):
        raise ParamError("workers", f"must be an integer in [1, 64]; got {workers!r}")
    base = settings or ZwidthSettings()
    s = dataclasses.replace(
        base, model=model, t_f=float(t_f), controller=controller or base.controller
    )
    s = s.resolved().validate()
    keys = {el: params_key(s, el, vals) for el, vals in jobs.items()}
    out: dict[str, dict[str, Any]] = {}
    t0 = time.perf_counter()
    both = dataclasses.replace(s, criteria=CRITERIA)
    for el in jobs:
        hit = cache_load(keys[el], write_dir=cache_dir) if use_cache else None
        if hit is None and use_cache and s.criteria != CRITERIA:
            # a sweep of both criteria holds this one's points: brackets of the same
            # resolution around the same boundaries (``tests/test_zwidth_map.py``)
            hit = cache_load(params_key(both, el, jobs[el]), write_dir=cache_dir)
        if hit is None:
            continue
        hit = dict(hit)
        hit["cache"] = "hit"
        hit["compute_wall_time_s"] = hit.get("wall_time_s")
        hit["wall_time_s"] = time.perf_counter() - t0
        hit["workers"] = workers
        if on_point is not None:
            for p in hit["points"]:
                on_point(el, float(p["value"]), p.get("k_max"), p.get("k_max_stable"))
        if on_band is not None:
            for p in hit["points"]:
                on_band(el, {**p, "resolution": p.get("resolution", hit.get("resolution"))})
        out[el] = hit
    todo = {el: vals for el, vals in jobs.items() if el not in out}
    if todo:

        def point(element: str, p: dict[str, Any]) -> None:
            assert on_point is not None
            on_point(element, float(p["value"]), p.get("k_max"), p.get("k_max_stable"))

        computed = run_sweeps(
            s, todo, workers=workers, progress=progress, interval_points=interval_points,
            on_trial=on_trial, on_point=None if on_point is None else point, on_band=on_band,
            cancel=cancel, executor=executor, batch=batch, lookahead=lookahead,
        )  # fmt: skip
        for el, result in computed.items():
            result["cache"] = "miss"
            result["workers"] = workers
            result["cache_file"] = str(cache_store(keys[el], result, cache_dir))
            out[el] = result
    elif progress is not None:
        progress(1.0)
    return {el: out[el] for el in jobs}


def settings_for_session(cfg: SessionConfig, base: ZwidthSettings | None = None) -> ZwidthSettings:
    """Sweep settings that run the trial with ``cfg``'s settings (K_d, B_d, t_f, controller,
    gamma, delay, plant profile and fields, passivity tolerance; ``base``: the search settings,
    whose ``eps_fraction`` wins when >= 0).

    On the paddle only t_f and the tolerance apply (its trials are the bounce and the push).
    """
    base = base or ZwidthSettings()
    controller = "" if cfg.model == "paddle" else str(cfg.controller)
    eps = base.eps_fraction  # < 0: the configuration's (on the paddle: its own default)
    if eps < 0 and cfg.model != "paddle":
        eps = float(cfg.env.eps_fraction)
    return dataclasses.replace(
        base, model=cfg.model, controller=controller, t_f=float(cfg.t_f), eps_fraction=eps,
        eps_min=float(cfg.env.eps_min), session=cfg.to_dict(),
    )  # fmt: skip


def run_zwidth_session(
    cfg: SessionConfig,
    element: str,
    values: list[float] | None = None,
    *,
    settings: ZwidthSettings | None = None,
    **kwargs: Any,
) -> dict[str, Any]:
    """:func:`run_zwidth` of the trial with ``cfg``'s settings (a live page's current ones).

    ``cfg``'s scenario, k_e, element and element values and wall position do not matter (the
    sweep sets them); ``kwargs``: those of :func:`run_zwidth` (workers, progress, on_trial,
    on_point, cancel, use_cache, interval_points, executor, cache_dir).
    """
    s = settings_for_session(cfg, settings)
    return run_zwidth(
        element, values, model=s.model, t_f=s.t_f, controller=s.controller, settings=s, **kwargs
    )
