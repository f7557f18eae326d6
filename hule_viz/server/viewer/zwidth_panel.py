"""The Z-width tab: the map of the largest passive k_e per damping-element value, the current
setting against it, and a button that computes the map for this page's settings.

The computation is a job of the server's :class:`~hule_viz.server.jobs.JobManager` (the API's
``GET /api/jobs`` sees it too) running :func:`hule_viz.analysis.zwidth.run_zwidth_session` on
the page's current configuration (controller, K_d, B_d, gamma, t_f, plant; :func:`live_config`),
searching only the criterion the map draws (the E_c test,
:data:`hule_viz.analysis.zwidth.MAP_CRITERIA`; a cached sweep of both criteria answers it too):
its trials run in worker processes at a lowered priority, while the live loop keeps its own
process, so the sweep does not make the loop late. The progress bar shows the sweep's own
fraction done (after every trial), the curve fills in as each value's search ends, a cancel
button stops the sweep between trials, and the result lands in the Z-width cache (a second press
on the same settings is answered from it at once). The worker processes are forked from a
template process that the server starts at launch (:func:`warm_sweep_workers`; its modules and
compiled kernels loaded, the default configuration's approach to the wall done), so even the
first computation's workers start without imports; they are kept between computations (the
last settings' approach to the wall done too: ``python benchmarks/zwidth.py --map EL --warm``),
and stopped after :data:`IDLE_S` without a computation, and when the page closes.
"""

from __future__ import annotations

import json
import logging
import math
import os
import threading
from pathlib import Path
from typing import Any

import numpy as np
import viser

from hule_viz.analysis import zwidth
from hule_viz.analysis.zwidth.workers import start_early
from hule_viz.config import SessionConfig, apply_params
from hule_viz.resources import asset_path, cache_dir
from hule_viz.server.jobs import Job, JobManager, JobProgress, PoolFullError
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer.actions import Actions

__all__ = [
    "ELEMENT_AXIS",
    "ZWIDTH_CACHE_DIRS",
    "ZwidthPanel",
    "live_config",
    "load_zwidth_curve",
    "warm_sweep_workers",
]

log = logging.getLogger(__name__)

ELEMENT_AXIS = {"damping": ("b_e", "b_e [Ns/m]"), "mass": ("m_d", "m_d [kg]")}
"""Elements the map is drawn for: the live parameter on its x axis and the axis label."""

ZWIDTH_CACHE_DIRS: list[Path] | None = None
"""Folders of ``hule-viz zwidth --json`` result files read by :func:`load_zwidth_curve` after
the Z-width cache (None: the bundled ``assets/zwidth`` and the user's ``zwidth`` cache)."""

SWEEP_NICE = 10
"""Nice level of the sweep's thread and of the worker processes it starts."""

IDLE_S = 600.0
"""Seconds without a computation after which the tab stops its worker processes."""

Curve = list[tuple[float, float]]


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


def _curve_from_result(data: Any, element: str, model: str) -> Curve | None:
    if not isinstance(data, dict) or data.get("element") != element:
        return None
    if data.get("model", model) != model:
        return None
    pts = []
    for p in data.get("points", []):
        try:
            value, k_max = float(p["value"]), float(p["k_max"])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(value) and math.isfinite(k_max):
            pts.append((value, k_max))
    return sorted(pts) or None


def load_zwidth_curve(element: str, model: str = "hule7") -> Curve | None:
    """The Z-width curve of ``element``: [(element value, k_max [N/m])] sorted, or None.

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
                curve = _curve_from_result(
                    json.loads(f.read_text(encoding="utf-8")), element, model
                )
            except (OSError, ValueError):
                continue
            if curve:
                return curve
    return None


def live_config(runtime: LiveRuntime) -> SessionConfig:
    """The live session's configuration now: the configuration it started with, its published
    live parameters and its plant (in a process runtime the session object here is the one at
    start; what changed since is in the published state)."""
    st = runtime.published
    cfg = apply_params(runtime.session.cfg, dict(st["params"]))
    return apply_params(cfg, {"plant": st["plant"], "plant_set": dict(st["plant_set"])})


def _lower_priority() -> None:
    """Nice the calling thread (Linux: per thread; a pool it makes gives it to its workers)."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), SWEEP_NICE)
    except (OSError, AttributeError):
        log.debug("could not lower the sweep's priority")


class _Sweep:
    """One computation: its job and the points found so far."""

    def __init__(self, element: str, values: list[float], model: str) -> None:
        self.element = element
        self.values = values
        self.model = model
        self.points: list[tuple[float, float]] = []  # (value, k_max) as each search ends
        self.job: Job | None = None
        self._progress: JobProgress | None = None

    def on_point(self, value: float, k_max: float | None, _k_stable: float | None) -> None:
        """A value's search ended: keep its point and show it as the job's partial result."""
        if k_max is not None and math.isfinite(k_max):
            self.points.append((float(value), float(k_max)))  # list.append: thread-safe
        if self._progress is not None:
            pts = [{"value": v, "k_max": k} for v, k in sorted(self.points)]
            self._progress.publish({"element": self.element, "model": self.model, "points": pts})


class ZwidthPanel:
    """The Z-width tab, built in the current GUI container.

    Args:
        runtime: the live runtime (its parameters select the element and the red stem).
        server: the Viser server.
        actions: user messages.
        jobs: the server's job manager (None: a manager of this page's own).
        model: the model swept ("hule7", the page's; "paddle" for a quick map).
        values: element values swept per element (default: the paper's grids).
        workers: worker processes of a sweep.
    """

    def __init__(
        self,
        runtime: LiveRuntime,
        server: viser.ViserServer,
        actions: Actions,
        *,
        jobs: JobManager | None = None,
        model: str = "hule7",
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
        self._curves: dict[str, Curve | None] = {}
        self._loading: set[str] = set()
        self._key: tuple[Any, ...] | None = None
        self._element = ""
        self.sweep: _Sweep | None = None
        """The running or last computation."""
        self._executor: zwidth.LocalExecutor | None = None
        """The computations' worker pool, kept from the first computation until :meth:`close`
        or :attr:`idle_s` without one."""
        self.idle_s = IDLE_S
        """Seconds without a computation after which the worker pool is stopped [s]."""
        self._pool_lock = threading.Lock()
        self._pool_users = 0
        self._idle_timer: threading.Timer | None = None
        self._shown_points = -1
        self._note = ""  # how the last computation ended, shown above the verdict
        gui = server.gui
        gui.add_markdown(
            "**Z-width** is the range of impedances a haptic device can render while staying "
            "*passive* (never giving back more energy than it received). A sampled virtual wall "
            "(k_e computed every 1 ms, held in between) returns a little extra energy on every "
            "bounce; damping absorbs it. Each curve is the **largest passive k_e** for each "
            "amount of damping element: below the curve the wall is safe, above it E_c goes "
            "negative. The red stem is your current setting (element value, k_e).\n\n"
            "The map shown first is the standard trial's (the wall approach with t_f = 5 s, "
            "the paper's K_d, B_d, the ideal plant). **Compute** maps this page's own "
            "settings (controller, impedance, t_f, plant): a faster approach, a softer "
            "impedance or a real device's delay lowers the curve. A second press on the "
            "same settings is answered from the cache."
        )
        self.md = gui.add_markdown("no Z-width map yet")
        z = np.zeros(2)
        self.plot = gui.add_uplot(
            (np.array([0.0, 1.0]), z, z),
            (
                {"label": "value"},
                {"label": "k_max [N/m]", "stroke": "#1f77b4", "width": 2,
                 "fill": "rgba(31,119,180,0.12)"},
                {"label": "your (value, k_e)", "stroke": "#d62728", "width": 3,
                 "points": {"show": False}},
            ),
            title="Z-width: largest passive k_e [N/m]",
            scales={"x": {"time": False}},
            axes=({"label": "element value"}, {"label": "k_e [N/m]", "size": 60}),
            aspect=1.4,
        )  # fmt: skip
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
        with self._pool_lock:
            self._cancel_idle_stop()
            self._drop_pool()
        if self._own_jobs:
            self.jobs.shutdown()

    # ------------------------------------------------------------------ worker pool
    def _take_pool(self) -> zwidth.LocalExecutor:
        """The worker pool for a computation (made on first use, in the calling thread: its
        workers inherit that thread's priority)."""
        with self._pool_lock:
            self._cancel_idle_stop()
            if self._executor is None:
                self._executor = zwidth.LocalExecutor(self.workers, batch=True)
            self._pool_users += 1
            return self._executor

    def _give_back_pool(self, failed: bool) -> None:
        """A computation is done with the pool: a failed pool is stopped (the next
        computation makes a new one), else it is stopped after :attr:`idle_s` unused."""
        with self._pool_lock:
            self._pool_users -= 1
            if failed:
                self._drop_pool()
            if self._pool_users == 0 and self._executor is not None:
                timer = threading.Timer(self.idle_s, self._stop_idle_pool)
                timer.daemon = True
                timer.start()
                self._idle_timer = timer

    def _stop_idle_pool(self) -> None:
        with self._pool_lock:
            if self._pool_users == 0:
                self._drop_pool()
                self._idle_timer = None

    def _cancel_idle_stop(self) -> None:
        """Cancel a pending idle stop (pool lock held)."""
        if self._idle_timer is not None:
            self._idle_timer.cancel()
            self._idle_timer = None

    def _drop_pool(self) -> None:
        """Stop the workers (pool lock held)."""
        if self._executor is not None:
            self._executor.close()
            self._executor = None
            log.info("Z-width workers stopped")

    # ------------------------------------------------------------------ computing
    @property
    def running(self) -> bool:
        """True while a computation is queued or running."""
        sw = self.sweep
        return sw is not None and sw.job is not None and sw.job.active

    def compute(self, event: Any = None) -> None:
        """Start a computation of the map for the session's element (the button; ``event``
        the click, whose browser is told why when nothing starts)."""
        params = self.rt.published["params"]
        element = str(params["element"])
        if element not in ELEMENT_AXIS:
            self.act.notify(event, "Z-width", "choose the 'damping' or 'mass' element first")
            return
        if self.running:
            self.act.notify(event, "Z-width", "a computation is already running")
            return
        sweep = _Sweep(element, list(self.values[element]), self.model)
        cfg = live_config(self.rt)
        job_params = {"element": element, "values": sweep.values, "model": self.model,
                      "controller": cfg.controller, "plant": cfg.plant.profile,
                      "source": "page"}  # fmt: skip

        def run(progress: JobProgress) -> dict[str, Any]:
            out: dict[str, Any] = {}
            sweep._progress = progress

            def body() -> None:
                _lower_priority()
                ex = self._take_pool()
                kw: dict[str, Any] = {
                    "executor": ex,
                    "progress": progress,
                    "on_point": sweep.on_point,
                    "cancel": progress.cancelled,
                    # the map draws k_max alone: search that criterion only
                    "settings": zwidth.ZwidthSettings(criteria=zwidth.MAP_CRITERIA),
                }
                try:
                    if self.model == cfg.model:  # this page's settings
                        out["result"] = zwidth.run_zwidth_session(cfg, element, sweep.values, **kw)
                    else:  # another model (the paddle): its own standard trial
                        out["result"] = zwidth.run_zwidth(element, sweep.values,
                                                          model=self.model, **kw)  # fmt: skip
                except BaseException as exc:  # handed to the job below
                    out["error"] = exc
                finally:
                    error = out.get("error")
                    self._give_back_pool(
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
        self.sweep = sweep
        self._shown_points = -1
        self._note = ""
        self._key = None
        log.info("Z-width job %s: %s on %s, %d values", sweep.job.id, element, self.model,
                 len(sweep.values))  # fmt: skip

    def cancel(self, event: Any = None) -> None:
        """Stop the running computation after the trials under way (the cancel button)."""
        sw = self.sweep
        if sw is not None and sw.job is not None and sw.job.active:
            self.jobs.cancel(sw.job.id)
            self.md.content = "cancelling after the trials under way ..."

    # ------------------------------------------------------------------ updating
    def update(self, params: dict[str, Any]) -> None:
        """Redraw for the session's ``params`` and the computation's progress (viewer thread)."""
        sw = self.sweep
        if sw is not None and sw.job is not None:
            if self.running:
                self._show_running(sw, params)
                return
            if self._shown_points != -2:  # finished since the last update
                self._finish(sw)
        self._draw_map(params)

    def _show_running(self, sw: _Sweep, params: dict[str, Any]) -> None:
        assert sw.job is not None
        self.button.disabled = True
        self.b_cancel.visible = True
        self.progress.visible = True
        value = round(100.0 * float(sw.job.progress), 1)
        if self.progress.value != value:  # only changes go to the browsers
            self.progress.value = value  # type: ignore[misc]
        pts = sorted(sw.points)
        if not sw.job.cancel_event.is_set():
            text = (
                f"computing the Z-width map for '{sw.element}' on {self.model}: "
                f"{len(pts)} of {len(sw.values)} values done, {value:.0f} % of the trials"
            )
            if self.md.content != text:
                self.md.content = text
        if len(pts) != self._shown_points or sw.element != self._element:
            self._shown_points = len(pts)
            self._key = None
            self._plot(sw.element, pts or None, params)

    def _finish(self, sw: _Sweep) -> None:
        assert sw.job is not None
        self._shown_points = -2
        self.button.disabled = False
        self.b_cancel.visible = False
        self.progress.visible = False
        self._key = None
        job = sw.job
        if job.status == "done" and job.result is not None:
            curve = _curve_from_result(job.result, sw.element, self.model)
            self._curves[sw.element] = curve
            log.info("Z-width job %s done (%s)", job.id, job.result.get("cache", "computed"))
        elif job.status == "cancelled":
            self._curves[sw.element] = sorted(sw.points) or self._curves.get(sw.element)
            self._note = f"Computation cancelled after {len(sw.points)} values. "
        else:
            log.warning("Z-width job %s failed: %s", job.id, job.error)
            self._note = f"Z-width computation failed: {job.error}. "

    def _load(self, element: str) -> None:
        try:
            self._curves[element] = load_zwidth_curve(element, self.model)
        finally:
            self._loading.discard(element)

    def _draw_map(self, params: dict[str, Any]) -> None:
        element = params["element"]
        key = (element, params["k_e"], params["b_e"], params["m_d"])
        if key == self._key:
            return
        self._key = key
        if element not in ELEMENT_AXIS:
            self.md.content = (
                f"element '{element}': no damping element to sweep. Choose 'damping' or "
                "'mass' to see its Z-width curve."
            )
            return
        if element not in self._curves:
            # reading the cache can take a second (it checks the code version): not here
            if element not in self._loading:
                self._loading.add(element)
                threading.Thread(
                    target=self._load, args=(element,), name="hule-zwidth-load", daemon=True
                ).start()
            self.md.content = f"loading the Z-width map for '{element}' ..."
            self._key = None  # look again at the next update
            return
        curve = self._curves[element]
        self.md.content = self._note + self._plot(element, curve, params)

    def _plot(self, element: str, curve: Curve | None, params: dict[str, Any]) -> str:
        """Draw ``curve`` and the red stem of the current setting; returns the verdict text."""
        name, label = ELEMENT_AXIS[element]
        value, k_e = float(params[name]), float(params["k_e"])
        # uPlot cannot take gaps (NaN) in this data: the current setting is drawn as a red stem
        # from 0 up to k_e at the element's value (three samples at the same x)
        if not curve:
            text = f"no Z-width map yet for '{element}' (press Compute)"
            hi = max(2.0 * value, 1.0)
            xs = np.array([0.0, value, value, value, hi])
            self.plot.data = (xs, np.zeros(5), np.array([0.0, 0.0, k_e, 0.0, 0.0]))
        else:
            cx = np.array([c[0] for c in curve])
            cy = np.array([c[1] for c in curve])
            k_at = float(np.interp(value, cx, cy))
            verdict = "inside (passive)" if k_e <= k_at else "outside (expect E_c < 0)"
            beyond = "" if cx[0] <= value <= cx[-1] else " (beyond the computed range)"
            text = (
                f"'{element}': at {label.split(' ')[0]} = {value:g}{beyond}, k_max is about "
                f"{k_at:.0f} N/m; your k_e = {k_e:.0f} N/m is **{verdict}**."
            )
            i = int(np.searchsorted(cx, value))
            xs = np.concatenate([cx[:i], [value] * 3, cx[i:]])
            ys = np.interp(xs, cx, cy)
            stem = np.zeros(len(xs))
            stem[i + 1] = k_e
            self.plot.data = (xs, ys, stem)
        if element != self._element:
            self._element = element
            self.plot.axes = ({"label": label}, {"label": "k_e [N/m]", "size": 60})
        return text
