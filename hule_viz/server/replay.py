"""Instant replay: a copy of the last seconds of the live session, drawn again at any moment.

:meth:`ReplayWindow.capture` copies, from the runtime's rings
(:meth:`hule_viz.server.runtime.LiveRuntime.replay_window`), every control step of the last
seconds: the trace rows and the joint positions. The live session runs on; the copy stays.
At any time ``t`` in it, :meth:`ReplayWindow.snapshot` gives what the scene draws (the body
poses by forward kinematics on the layout's visual model, :func:`hule_viz.server.scene.body_poses`)
and :meth:`ReplayWindow.status` the state the light and the wall colour judge at that moment
(both energies and their minima since the last reset, eq. 27; a safety cut once its row came;
the divergence at the last row of a diverged session). :meth:`ReplayWindow.export` writes the
window as a recording (``.mcap``, :mod:`hule_viz.recording`): its header says it is an excerpt
(``excerpt``: the window's start and end [s], why it was taken), which starts mid-session, so
it is read and plotted but not re-simulated.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from hule_viz.recording.format import SUFFIX, utc_now
from hule_viz.recording.header import make_header
from hule_viz.recording.mcapfmt import McapWriter
from hule_viz.recording.writers import resolve_path
from hule_viz.server.runtime.layout import Layout
from hule_viz.server.scene import body_poses
from hule_viz.session import Snapshot
from hule_viz.sim.environment import passivity_tolerance, spring_energy
from hule_viz.trace import Trace

if TYPE_CHECKING:
    from hule_viz.server.runtime import LiveRuntime

__all__ = ["ReplayWindow"]


def _col(cols: list[str], rows: np.ndarray, name: str, default: float = 0.0) -> np.ndarray:
    if name in cols:
        return np.asarray(rows[:, cols.index(name)], dtype=float)
    return np.full(len(rows), default)


@dataclass
class ReplayWindow:
    """Every control step of a stretch of the live session, with what is needed to draw it.

    ``layout`` what the rows are; ``rows`` the trace rows (k, columns); ``qpos`` the joint
    positions (k, nq); ``E_min`` and ``E_meas_min`` [J] the running minima of the port and
    measured energies since the last reset, ``eps`` and ``eps_meas`` [J] their tolerances at
    each row (max(eps_min, eps_fraction x the peak spring energy 0.5 k_e delta^2 so far), on
    the true and on the measured penetration, as the session computes them); ``state`` the
    published state at the capture (the safety cut's reason, a divergence); ``reason`` why it
    was taken; ``config`` the session's configuration (:meth:`LiveRuntime.config`).
    """

    layout: Layout
    rows: np.ndarray
    qpos: np.ndarray
    E_min: np.ndarray
    E_meas_min: np.ndarray
    eps: np.ndarray
    eps_meas: np.ndarray
    state: dict[str, Any]
    reason: str
    config: Any
    _data: Any = field(default=None, repr=False)
    _last: tuple[int, Snapshot] | None = field(default=None, repr=False)

    @classmethod
    def capture(
        cls, rt: LiveRuntime, seconds: float, *, end: float | None = None, reason: str = ""
    ) -> ReplayWindow | None:
        """The last ``seconds`` [s] of ``rt`` since its last reset, ending at simulated time
        ``end`` [s] (None: the newest row); None when the rings hold none of it."""
        keep = seconds if end is None else seconds + max(0.0, float(rt.snapshot.t) - end)
        got = rt.replay_window(keep + 2.0 * rt.T)
        if got is None:
            return None
        layout, rows, qpos = got
        cols = list(layout.columns)
        t = rows[:, 0]
        stop = len(t) if end is None else int(np.searchsorted(t, end, side="right"))
        start = int(np.searchsorted(t, t[max(stop - 1, 0)] - seconds, side="left"))
        if stop - start < 2:
            return None
        # the energies' minima and tolerances since the reset: the episode's columns
        names = [n for n in ("t", "E_c", "E_meas", "delta_true", "delta") if n in cols]
        episode = rt.episode_columns(names)
        if episode is None or episode[0] is not layout or not len(episode[1]):
            return None
        full = episode[1]
        lo = int(np.searchsorted(full[:, 0], t[start] - 0.25 * rt.T))
        cfg = rt.config()
        env = cfg.env
        running = []
        for energy, depth in (("E_c", "delta_true"), ("E_meas", "delta")):
            e = _col(names, full, energy if energy in names else "E_c")
            d = np.maximum(_col(names, full, depth), 0.0)
            peak = np.maximum.accumulate(spring_energy(env.k_e, d))
            eps = passivity_tolerance(env.eps_min, env.eps_fraction, peak)
            running += [np.minimum.accumulate(np.minimum(e, 0.0))[lo : lo + stop - start],
                        eps[lo : lo + stop - start]]  # fmt: skip
        if len(running[0]) != stop - start:
            return None
        return cls(
            layout, rows[start:stop].copy(), qpos[start:stop].copy(), running[0], running[2],
            running[1], running[3], dict(rt.published), reason, cfg,
        )  # fmt: skip

    # ------------------------------------------------------------------ reading
    @property
    def columns(self) -> list[str]:
        """Names of the trace columns."""
        return list(self.layout.columns)

    @property
    def t(self) -> np.ndarray:
        """Simulated time of every row [s]."""
        return self.rows[:, 0]

    @property
    def t_start(self) -> float:
        """First simulated time [s]."""
        return float(self.rows[0, 0])

    @property
    def t_end(self) -> float:
        """Last simulated time [s]."""
        return float(self.rows[-1, 0])

    def index(self, t: float) -> int:
        """The row shown at simulated time ``t`` [s] (the last one at or before it)."""
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        return min(max(i, 0), len(self.rows) - 1)

    def column(self, name: str) -> np.ndarray:
        """Column ``name`` of every row (zeros when the trace has no such column)."""
        return _col(self.columns, self.rows, name)

    def snapshot(self, t: float) -> Snapshot:
        """What the scene draws at simulated time ``t`` [s]: the row at or before it."""
        i = self.index(t)
        if self._last is not None and self._last[0] == i:
            return self._last[1]
        m = self.layout.visual
        if self._data is None:
            self._data = mujoco.MjData(m)
        xpos, xquat = body_poses(m, self.qpos[i], self._data)
        cols, row = self.columns, self.rows[i]

        def vec(name: str) -> np.ndarray:
            return np.array([row[cols.index(f"{name}{k}")] for k in range(3)], dtype=float)

        def val(name: str) -> float:
            return float(row[cols.index(name)]) if name in cols else 0.0

        contact = val("delta") > 0.0 if "delta" in cols else val("f_c") > 0.0
        diverged, why = self._diverged_at(i)
        snap = Snapshot(
            float(row[0]), xpos, xquat, vec("x"), vec("x_d"), val("f_c"), val("E_c"),
            bool(contact), diverged, why, float(self.state.get("params", {}).get("z_e", 0.0)),
        )  # fmt: skip
        self._last = (i, snap)
        return snap

    def _diverged_at(self, i: int) -> tuple[bool, str]:
        if bool(self.state.get("diverged")) and i == len(self.rows) - 1:
            return True, str(self.state.get("reason", ""))
        return False, ""

    def cut_at(self, i: int) -> dict[str, Any] | None:
        """The safety cut as of row ``i`` ({"t", "reason"}), None before it (column "cut")."""
        if "cut" not in self.columns:
            return None
        on = np.flatnonzero(self.column("cut")[: i + 1] > 0.5)
        if not len(on):
            return None
        t_cut = float(self.t[on[0]])
        cut = self.state.get("safety_cut")
        if isinstance(cut, dict) and abs(float(cut.get("t", -1.0)) - t_cut) < 0.01:
            return {"t": t_cut, "reason": str(cut["reason"])}
        return {"t": t_cut, "reason": "safety cut"}

    def status(self, t: float) -> dict[str, Any]:
        """The state at simulated time ``t`` [s] as the light and the wall colour read it
        (:func:`hule_viz.session.session_status`'s energy, cut and divergence keys)."""
        i = self.index(t)
        eps, eps_meas = float(self.eps[i]), float(self.eps_meas[i])
        e_c = float(self.column("E_c")[i])
        e_meas = float(self.column("E_meas")[i]) if "E_meas" in self.columns else e_c
        diverged, why = self._diverged_at(i)
        passive = bool(self.E_min[i] >= -eps) and not diverged
        passive_meas = bool(self.E_meas_min[i] >= -eps_meas) and not diverged
        return {
            "t": float(self.t[i]), "E_c": e_c, "E_min": float(self.E_min[i]), "eps": eps,
            "E_meas": e_meas, "E_meas_min": float(self.E_meas_min[i]), "eps_meas": eps_meas,
            "passive": passive, "passive_measured": passive_meas, "diverged": diverged,
            "reason": why, "safety_cut": self.cut_at(i), "in_contact": self.snapshot(t).in_contact,
        }  # fmt: skip

    # ------------------------------------------------------------------ export
    def export(self, directory: str | Path, path: str | Path | None = None) -> Path:
        """Write the window as a recording (``.mcap``) in ``directory`` (``path``: a name; None:
        ``replay-<start>-<end>s-<UTC stamp>.mcap``, the decimal points written "p");
        returns its path.

        Raises:
            RecordingError: the file could not be written.
        """
        if path is None:
            stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
            span = f"{self.t_start:.3f}-{self.t_end:.3f}s".replace(".", "p")
            path = f"replay-{span}-{stamp}{SUFFIX}"
        final = resolve_path(Path(directory), path)
        trace = Trace(self.layout.channels, capacity=1)
        header = make_header(self.config, trace, self.t_start, source="page", decimate=1,
                             intent=None, runtime=True)  # fmt: skip
        header["excerpt"] = {
            "t_start": self.t_start, "t_end": self.t_end, "reason": self.reason,
            "note": "an excerpt of a live session (instant replay): it starts mid-session, "
            "so it is read and plotted, not re-simulated",
        }  # fmt: skip
        writer = McapWriter(final)
        try:
            writer.begin(header)
            writer.rows(np.ascontiguousarray(self.rows, dtype=np.float64))
            end = {"t": self.t_end, "diverged": self._diverged_at(len(self.rows) - 1)[0],
                   "reason": self._diverged_at(len(self.rows) - 1)[1]}  # fmt: skip
            header.update(complete=True, rows=len(self.rows), events=0, stopped_utc=utc_now(),
                          wall_time_s=0.0, end=end)  # fmt: skip
            return writer.finish(header, [])
        except BaseException:
            writer.abort()
            raise
