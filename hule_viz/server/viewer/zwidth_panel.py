"""The Z-width tab: the map of the largest passive k_e per damping-element value for the live
session's own model, plant and settings, the current setting against it, and a button that
computes that map. The map shown is always the one keyed by what the session runs
(:mod:`.zwidth_maps`); when none matches, the tab says so and offers to compute it, instead of
quoting another settings' map.

The computation is a job of the server's :class:`~hule_viz.server.jobs.JobManager` (the API's
``GET /api/jobs`` sees it too) running :func:`hule_viz.analysis.zwidth.run_zwidth` with the
settings the lookup keys (:func:`.zwidth_maps.map_settings`: the map's criterion alone, a cached
sweep of both answers it too): its trials run in worker processes at a lowered priority, while
the live loop keeps its own process, so the sweep does not make the loop late. The progress bar
shows the sweep's own fraction done (after every trial), the curve fills in as each value's
search ends, a cancel button stops it between trials, and the result lands in the cache. The
workers fork from a template started at launch (:func:`warm_sweep_workers`), are kept between
computations (:mod:`.zwidth_pool`) and stop after :data:`IDLE_S` idle or with the page.
"""

from __future__ import annotations

import json
import logging
import os
import threading
from pathlib import Path
from typing import Any

import viser

from hule_viz.analysis import zwidth
from hule_viz.analysis.zwidth.workers import start_early
from hule_viz.config import SessionConfig, apply_params
from hule_viz.resources import asset_path, cache_dir
from hule_viz.server.jobs import JobManager, JobProgress, PoolFullError
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer.actions import Actions
from hule_viz.server.viewer.status import light_of
from hule_viz.server.viewer.zwidth_maps import (
    MapTarget,
    MapView,
    band_of_result,
    curve_of_result,
    find_map,
    map_settings,
    map_text,
    no_map_text,
    target_of,
)
from hule_viz.server.viewer.zwidth_plot import ELEMENT_AXIS, Curve, MapPlot
from hule_viz.server.viewer.zwidth_pool import SweepPool
from hule_viz.server.viewer.zwidth_sweep import MapSweep

__all__ = ["ZWIDTH_CACHE_DIRS", "ZwidthPanel", "live_config",
           "load_zwidth_curve", "warm_sweep_workers"]  # fmt: skip

log = logging.getLogger(__name__)

ZWIDTH_CACHE_DIRS: list[Path] | None = None
"""Folders of ``hule-viz zwidth --json`` result files read by :func:`load_zwidth_curve` after
the Z-width cache (None: the bundled ``assets/zwidth`` and the user's ``zwidth`` cache)."""

SWEEP_NICE = 10
"""Nice level of the sweep's thread and of the worker processes it starts."""

IDLE_S = 600.0
"""Seconds without a computation after which the tab stops its worker processes."""


def warm_sweep_workers(workers: int = 2) -> None:
    """Start the template the tab's workers are forked from (:func:`start_early`) at
    :data:`SWEEP_NICE`, unless the sweeps run in-process (``workers`` <= 1): it warms up beside
    the live loop at a lowered priority, and every sweep of the server runs at that level or
    lower. From the main thread, before the server's threads (it sets the template's
    environment)."""
    if workers > 1:
        start_early(nice=SWEEP_NICE)


def _cache_dirs() -> list[Path]:
    if ZWIDTH_CACHE_DIRS is not None:
        return ZWIDTH_CACHE_DIRS
    return [asset_path("zwidth"), cache_dir("zwidth")]


def load_zwidth_curve(element: str, model: str = "hule7") -> Curve | None:
    """The Z-width curve of ``element`` of the standard trial (the ideal plant, the paper's
    settings: not keyed by a session; the tab uses :func:`.zwidth_maps.find_map`):
    [(element value, k_max [N/m])] sorted, or None.

    The value is b_e [Ns/m] for "damping" and m_d [kg] for "mass". First the Z-width cache of
    the standard trial (:func:`hule_viz.analysis.zwidth.load_zwidth_curve`, model hule7); then
    ``hule-viz zwidth --json`` result files (``*.json`` with ``element``, ``model`` and
    ``points: [{value, k_max}]``, newest first) in the folders of :data:`ZWIDTH_CACHE_DIRS`.
    """
    if model == "hule7":
        res = zwidth.load_zwidth_curve(element)
        if res:
            return sorted((float(v), float(k)) for v, k in res)
    for folder in _cache_dirs():
        if not folder.is_dir():
            continue
        for f in sorted(folder.glob("*.json"), key=lambda p: p.stat().st_mtime, reverse=True):
            try:
                curve = curve_of_result(json.loads(f.read_text(encoding="utf-8")), element, model)
            except (OSError, ValueError):
                continue
            if curve:
                return curve
    return None


def live_config(runtime: LiveRuntime, st: dict[str, Any] | None = None) -> SessionConfig:
    """The live session's configuration now: the configuration it started with, its published
    model, live parameters and plant (in a process runtime the session object here is the one
    at start; what changed since is in the published state ``st``, default the runtime's)."""
    st = runtime.published if st is None else st
    cfg = runtime.session.cfg
    if st.get("model", cfg.model) != cfg.model:  # switched live
        cfg = apply_params(cfg, {"model": st["model"]})
    cfg = apply_params(cfg, dict(st["params"]))
    return apply_params(cfg, {"plant": st["plant"], "plant_set": dict(st["plant_set"])})


def _lower_priority() -> None:
    """Nice the calling thread (Linux: per thread; a pool it makes gives it to its workers)."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), SWEEP_NICE)
    except (OSError, AttributeError):
        log.debug("could not lower the sweep's priority")


class ZwidthPanel:
    """The Z-width tab, built in the current GUI container (``allowance``: a student's share of
    the class's jobs, :class:`~hule_viz.server.classroom.quotas.Allowance`, or None).

    Args:
        runtime: the live runtime (its parameters select the element and the red stem).
        server: the Viser server.
        actions: user messages.
        jobs: the server's job manager (None: a manager of this page's own).
        model: the model the tab maps (None: the session's own; "paddle" beside a hule7
            session: that model's standard trial, shown without a verdict on the setting).
        values: element values swept per element (default: the paper's grids).
        workers: worker processes of a sweep.
    """

    allowance: Any = None

    def __init__(
        self,
        runtime: LiveRuntime,
        server: viser.ViserServer,
        actions: Actions,
        *,
        jobs: JobManager | None = None,
        model: str | None = None,
        values: dict[str, list[float]] | None = None,
        workers: int = 2,
    ) -> None:
        self.rt = runtime
        self.act = actions
        self.jobs = jobs if jobs is not None else JobManager(workers=1)
        self._own_jobs = jobs is None
        self.model = model
        self.values = {el: list(zwidth.PAPER_VALUES[el]) for el in ELEMENT_AXIS}
        self.values.update(values or {})
        self.workers = workers
        self._maps: dict[tuple[Any, ...], MapView | None] = {}
        """The map found (or None: none) per :attr:`MapTarget.ident`."""
        self._loading: set[tuple[Any, ...]] = set()
        self._key: tuple[Any, ...] | None = None
        self.target: MapTarget | None = None
        """The map the session needs, as last drawn."""
        self.sweep: MapSweep | None = None
        """The running or last computation."""
        self.pool = SweepPool(workers, IDLE_S)
        """The computations' worker pool, kept from the first computation until :meth:`close`
        or its ``idle_s`` without one."""
        self._shown_points = -1  # -2: the last computation's end is drawn
        self._run_key: tuple[Any, ...] | None = None  # what the running map was drawn for
        self._run_at: tuple[float, float, bool] | None = None
        self._note = ""  # how the last computation ended, shown above the verdict
        gui = server.gui
        gui.add_markdown(
            "**Z-width** is the range of impedances a haptic device can render while staying "
            "*passive* (never giving back more energy than it received). A sampled virtual wall "
            "(k_e computed every 1 ms, held in between) returns a little extra energy on every "
            "bounce; damping absorbs it. Each curve is the **largest passive k_e** for each "
            "amount of damping element: below the curve the wall is safe, above it the energy "
            "goes negative. The red stem is your current setting (element value, k_e).\n\n"
            "The map shown is always the one of this session's model, plant and settings, "
            "judged on the energy the light judges. The paper's settings on the ideal and the "
            "able plant are shipped; for other settings the tab says there is no map, and "
            "**Compute** maps them (a faster approach, a softer impedance or a real device's "
            "delay lowers the curve). A second press on the same settings is answered from "
            "the cache."
        )
        self.md = gui.add_markdown("loading the Z-width map for these settings ...")
        self.chart = MapPlot(gui)
        self.plot = self.chart.plot
        self.button = gui.add_button("Compute this Z-width map", icon=viser.Icon.CALCULATOR)
        self.b_cancel = gui.add_button(
            "Cancel the computation", icon=viser.Icon.X, color="red", visible=False
        )
        self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.button.on_click(self.compute)
        self.b_cancel.on_click(self.cancel)

    def close(self) -> None:
        """Cancel a running computation; stop the workers and the page's own job manager."""
        self.cancel()
        self.pool.close()
        if self._own_jobs:
            self.jobs.shutdown()

    @property
    def _executor(self) -> zwidth.LocalExecutor | None:
        """The pool's workers while they run (None: stopped)."""
        return self.pool.executor

    @property
    def idle_s(self) -> float:
        """Seconds without a computation after which the worker pool is stopped [s]."""
        return self.pool.idle_s

    @idle_s.setter
    def idle_s(self, seconds: float) -> None:
        self.pool.idle_s = float(seconds)

    # ------------------------------------------------------------------ computing
    @property
    def running(self) -> bool:
        """True while a computation is queued or running."""
        sw = self.sweep
        return sw is not None and sw.job is not None and sw.job.active

    def _state(self, params: dict[str, Any] | None = None) -> dict[str, Any]:
        """The runtime's published state (with ``params`` when given: the page's newest)."""
        st = dict(self.rt.published)
        if params is not None:
            st["params"] = dict(params)
        return st

    def _target(self, st: dict[str, Any]) -> MapTarget:
        """The map ``st`` needs: judged on the energy the light judges."""
        element = str(st["params"]["element"])
        values = self.values.get(element, [])
        return target_of(st, light_of(st)["energy"], values, self.model)

    def compute(self, event: Any = None) -> None:
        """Start a computation of the map the session needs (the button; ``event`` the click,
        whose browser is told why when nothing starts)."""
        st = self._state()
        element = str(st["params"]["element"])
        if element not in ELEMENT_AXIS:
            self.act.notify(event, "Z-width", "choose the 'damping' or 'mass' element first")
            return
        if self.running:
            self.act.notify(event, "Z-width", "a computation is already running")
            return
        refusal = self.allowance.job_refusal(self.jobs) if self.allowance is not None else None
        if refusal is not None:  # a student's page: their API jobs count too
            self.act.notify(event, "Z-width", refusal)
            return
        target = self._target(st)
        cfg = live_config(self.rt, st)
        # the settings the tab's lookup keys (zwidth_maps.find_map): the result lands there
        settings = map_settings(target, cfg)
        sweep = MapSweep(target, list(self.values[element]), settings.rel_tol, settings.coarse)
        job_params = {"element": element, "values": sweep.values, "model": target.model,
                      "controller": settings.controller or cfg.controller,
                      "plant": cfg.plant.profile if target.model == cfg.model else "ideal",
                      "energy": target.energy, "source": "page"}  # fmt: skip

        def run(progress: JobProgress) -> dict[str, Any]:
            out: dict[str, Any] = {}
            sweep._progress = progress

            def body() -> None:
                _lower_priority()
                ex = self.pool.take()
                kw: dict[str, Any] = {"executor": ex, "progress": progress,
                                      "on_point": sweep.on_point, "on_band": sweep.on_band,
                                      "cancel": progress.cancelled,
                                      "settings": settings}  # the map's criterion, its energy
                try:
                    out["result"] = zwidth.run_zwidth(
                        element, sweep.values, model=settings.model, t_f=settings.t_f,
                        controller=settings.controller, **kw,
                    )  # fmt: skip
                except BaseException as exc:  # handed to the job below
                    out["error"] = exc
                finally:
                    error = out.get("error")
                    self.pool.give_back(
                        error is not None and not isinstance(error, zwidth.SweepCancelled)
                    )

            # a fresh thread: its lowered priority is not left on the job manager's worker
            th = threading.Thread(target=body, name="hule-zwidth-sweep", daemon=True)
            th.start()
            th.join()
            if "error" in out:
                raise out["error"]
            return dict(out["result"])

        try:
            sweep.job = self.jobs.submit("zwidth", job_params, run)
        except PoolFullError as exc:
            self.act.notify(event, "Z-width", str(exc))
            return
        if self.allowance is not None:
            self.allowance.job_started(sweep.job.id)
        self.sweep = sweep
        self._shown_points = -1
        self._run_key = None
        self._note = ""
        self._key = None
        log.info("Z-width job %s: %s on %s, %d values", sweep.job.id, element, target.model,
                 len(sweep.values))  # fmt: skip

    def cancel(self, event: Any = None) -> None:
        """Stop the running computation after the trials under way (the cancel button)."""
        sw = self.sweep
        if sw is not None and sw.job is not None and sw.job.active:
            self.jobs.cancel(sw.job.id)
            self.md.content = "cancelling after the trials under way ..."

    # ------------------------------------------------------------------ updating
    def update(self, params: dict[str, Any]) -> None:
        """Redraw for the session's ``params`` (with the rest of its published state: plant,
        light) and the computation's progress (viewer thread)."""
        st = self._state(params)
        sw = self.sweep
        if sw is not None and sw.job is not None:
            if self.running:
                self._show_running(sw, st)
                return
            if self._shown_points != -2:  # finished since the last update
                self._finish(sw)
        self._draw_map(st)

    def _show_running(self, sw: MapSweep, st: dict[str, Any]) -> None:
        assert sw.job is not None
        self.button.disabled = True
        self.b_cancel.visible = True
        self.progress.visible = True
        value = round(100.0 * float(sw.job.progress), 1)
        if self.progress.value != value:  # only changes go to the browsers
            self.progress.value = value  # type: ignore[misc]
        pts = sorted(sw.points)
        params = st["params"]
        view = sw.view("computing")
        run_key = (sw.version, sw.element, params["k_e"], params[ELEMENT_AXIS[sw.element][0]])
        if run_key != self._run_key:
            self._run_key = run_key
            self._key = None
            band = view.bands() if view is not None else sw.known()  # a cache hit's too
            self._run_at = self.chart.draw(sw.element, band or None, params)
        at = self._run_at
        if not sw.job.cancel_event.is_set():
            n, coarse = len(sw.values), sw.coarse
            banded = f"{len(sw.bands)} of {n} values within {coarse:g} %, " if coarse else ""
            text = (
                f"computing the Z-width map for '{sw.element}' on {sw.model}: {banded}"
                f"{len(pts)} of {len(sw.values)} values done, {value:.0f} % of the trials"
            )
            if view is not None and view.coarse and at is not None:
                text += "\n\n" + map_text(sw.target, view, params, at, light_of(st)["state"])
            if self.md.content != text:
                self.md.content = text

    def _finish(self, sw: MapSweep) -> None:
        assert sw.job is not None
        self._shown_points = -2
        self.button.disabled = False
        self.b_cancel.visible = False
        self.progress.visible = False
        self._key = None
        job = sw.job
        ident = sw.target.ident
        if job.status == "done" and job.result is not None:
            curve = curve_of_result(job.result, sw.element, sw.model)
            band = band_of_result(job.result) or None
            self._maps[ident] = MapView(curve, "computed", band) if curve else None
            log.info("Z-width job %s done (%s)", job.id, job.result.get("cache", "computed"))
        elif job.status == "cancelled":
            partial = sw.view("computed (cancelled)")  # the partial map, these settings only
            if partial is None and sw.points:
                partial = MapView(sorted(sw.points), "computed (cancelled)")
            if partial is not None:
                self._maps[ident] = partial
            self._note = f"Computation cancelled after {len(sw.points)} values. "
        else:
            log.warning("Z-width job %s failed: %s", job.id, job.error)
            self._note = f"Z-width computation failed: {job.error}. "

    def _load(self, target: MapTarget, st: dict[str, Any]) -> None:
        view: MapView | None = None
        try:
            cfg = live_config(self.rt, st)
            view = find_map(target, list(self.values[target.element]), cfg)
        except Exception:
            log.exception("Z-width map lookup failed")
        finally:
            self._maps[target.ident] = view
            self._loading.discard(target.ident)

    def _draw_map(self, st: dict[str, Any]) -> None:
        params = st["params"]
        element = str(params["element"])
        light = light_of(st)
        key = (
            element, params["k_e"], params["b_e"], params["m_d"], light["state"],
            self._target(st).ident if element in ELEMENT_AXIS else None,
        )  # fmt: skip
        if key == self._key:
            return
        self._key = key
        if element not in ELEMENT_AXIS:
            self.target = None
            self.md.content = (
                f"element '{element}': no damping element to sweep. Choose 'damping' or "
                "'mass' to see its Z-width curve."
            )
            return
        target = self._target(st)
        self.target = target
        if target.ident not in self._maps:
            # reading the cache can take a second (it checks the code version): not here
            if target.ident not in self._loading:
                self._loading.add(target.ident)
                threading.Thread(
                    target=self._load, args=(target, st), name="hule-zwidth-load", daemon=True
                ).start()
            self.md.content = "loading the Z-width map for these settings ..."
            self._key = None  # look again at the next update
            return
        view = self._maps[target.ident]
        if view is None:
            self.chart.draw(element, None, params)
            self.md.content = self._note + no_map_text(target)
            return
        at = self.chart.draw(element, view.bands(), params)
        assert at is not None
        self.md.content = self._note + map_text(target, view, params, at, light["state"])
