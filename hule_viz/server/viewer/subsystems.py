"""The Subsystems panel: VDC's virtual power flows, live, and its link-mass estimates.

VDC cuts the chain into joint and link subsystems (the paper's Appendix B; docs/vdc.md). At the
cut driving link i the virtual power flow p_Bi = (V_r - V)^T (F_r - F) [W] (trace channel
``vpf_i``) leaves the subsystem of joint i (B.6) and enters that of link i (B.5); summed over
the chain the flows cancel and only the tip flow p_T7 (``vpf_tip``, B.8) remains (B.7). The
panel draws one signed bar per cut and the tip, tints the exoskeleton's link i by p_Bi with a
diverging colour map (blue: negative, grey: zero, red: positive; the full colour at the stated
scale), lists the natural-adaptation estimates ``m_hat_i`` (Lemma 1) beside the true masses, and
says in one sentence what the numbers show now.

It reads the runtime's trace ring in the viewer thread at the page's trace rate (a window of
:data:`AVERAGE_S`), never the session. The live trace's channels are those of the controller
the session started with (a controller switched live writes only the channels it shares with
them, :class:`hule_viz.control.telemetry.ChannelWriter`): for NABIC and MFAI the panel shows
their estimates when the trace has them, otherwise it says that the panel is VDC's.
"""

from __future__ import annotations

import html
import math
from typing import Any

import numpy as np

from hule_viz.control.telemetry import BUILTIN_CHANNELS, channel_doc, channel_names
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.scene import MujocoScene

__all__ = [
    "AVERAGE_S",
    "FLOW_FLOOR_W",
    "SCALE_WINDOW_S",
    "SubsystemsPanel",
    "diverging",
    "flow_sentence",
    "nice_scale",
]

AVERAGE_S = 0.1
"""The bars and tints show each channel's mean over the last 0.1 s [s]."""
SCALE_WINDOW_S = 2.0
"""The bar scale covers the largest 0.1 s mean of |p| over the last 2 s [s] (rounded up to
1, 2, 5 x 10^k)."""
FLOW_FLOOR_W = 0.01
"""Smallest bar scale [W]."""
NEG = np.array([33.0, 102.0, 172.0])
MID = np.array([225.0, 225.0, 225.0])
POS = np.array([178.0, 24.0, 43.0])
EXTRA = {"nabic": ("nn_tau", "N m", "RBF network torque"),
         "mfai": ("H_hat", "N m", "time-delay estimate")}  # fmt: skip


def diverging(x: float) -> tuple[int, int, int]:
    """Colour of ``x`` in [-1, 1] (clipped): blue (-1), grey (0), red (+1), in 11 steps each
    side (so a tint changes only when its step does)."""
    x = round(max(-1.0, min(1.0, float(x))) * 10.0) / 10.0
    end = POS if x >= 0 else NEG
    c = MID + abs(x) * (end - MID)
    return (int(c[0]), int(c[1]), int(c[2]))


def nice_scale(v: float, floor: float = FLOW_FLOOR_W) -> float:
    """The smallest 1, 2 or 5 x 10^k at or above ``v`` (at least ``floor``)."""
    v = max(float(v), floor)
    k = math.floor(math.log10(v))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10.0**k >= v * (1 - 1e-12):
            return m * 10.0**k
    return 10.0 ** (k + 1)


def _bar(label: str, value: float, scale: float, unit: str, title: str = "") -> str:
    frac = max(-1.0, min(1.0, value / scale)) if scale > 0 else 0.0
    width = abs(frac) * 50.0
    left = 50.0 if frac >= 0 else 50.0 - width
    r, g, b = diverging(frac)
    return (
        f"<div title='{html.escape(title)}' style='display:flex;align-items:center;"
        "margin:2px 0'>"
        f"<span style='width:58px'>{label}</span>"
        "<span style='position:relative;flex:1;height:12px;background:#f1f1f1'>"
        "<span style='position:absolute;left:50%;top:0;bottom:0;width:1px;background:#888'></span>"
        f"<span style='position:absolute;left:{left:.1f}%;width:{width:.1f}%;top:1px;bottom:1px;"
        f"background:rgb({r},{g},{b})'></span></span>"
        f"<span style='width:86px;text-align:right;font-family:monospace'>{value:+.4f} {unit}"
        "</span></div>"
    )


def flow_sentence(flows: np.ndarray, tip: float, in_contact: bool) -> str:
    """One sentence on the flows now: where the largest crosses, and the tip flow that remains.

    ``flows`` are p_B1..p_Bn [W] (means), ``tip`` p_T7 [W]."""
    where = "In contact with the wall" if in_contact else "In free motion"
    if not len(flows) or not np.all(np.isfinite(flows)):
        return "No flows yet: press Play."
    k = int(np.argmax(np.abs(flows)))
    return (
        f"{where}, the largest flow crosses the cut driving link {k + 1} "
        f"(p_B{k + 1} = {flows[k]:+.4f} W): each p_Bi leaves joint i's subsystem and enters "
        "link i's, so in the sum over all subsystems they cancel and only the tip flow "
        f"p_T7 = {tip:+.4f} W remains (Appendix B, B.7)."
    )


class SubsystemsPanel:
    """The Subsystems panel, built in the current GUI container.

    Args:
        runtime: the live runtime whose trace ring is read.
        server: the Viser server (or a client handle: its ``gui``).
        scene: the drawn exoskeleton whose links are tinted (None: no tint).
        n: joints of the arm.
    """

    def __init__(
        self, runtime: LiveRuntime, server: Any, scene: MujocoScene | None, n: int = 7
    ) -> None:
        self.rt = runtime
        self.scene = scene
        self.n = n
        cols = runtime.columns
        self._ix = {c: i for i, c in enumerate(cols)}
        self.flows = [f"vpf_{i}" for i in range(1, n + 1)]
        self.has_vdc = all(c in self._ix for c in (*self.flows, "vpf_tip"))
        self.truth = self._true_masses()
        self._tinted = False
        gui = server.gui
        gui.add_markdown(
            "**VDC's subsystems.** Each bar is the virtual power flow p = (V_r - V)^T (F_r - F) "
            "at one cut of the chain (Appendix B), averaged over the last 0.1 s; the links are "
            "tinted by the flow at the cut driving them (blue negative, grey zero, red positive; "
            "full colour at the scale shown)."
        )
        self.cb_tint = gui.add_checkbox("Tint the links by their flow", True)
        self.html_flows = gui.add_html("<div>waiting for the first steps</div>")
        self.md_sentence = gui.add_markdown(" ")
        self.html_mass = gui.add_html("<div></div>")
        self.cb_tint.on_update(lambda _e: self._untint() if not self.cb_tint.value else None)

    def _true_masses(self) -> np.ndarray | None:
        fn = getattr(getattr(self.rt.session, "controller", None), "true_masses", None)
        try:
            return None if fn is None else np.asarray(fn(), dtype=float)
        except Exception:
            return None

    def _peak_mean(self) -> float:
        """The largest |mean over AVERAGE_S| of any flow over the last SCALE_WINDOW_S [W]."""
        _, rows = self.rt.trace_window(SCALE_WINDOW_S)
        block = max(1, round(AVERAGE_S / self.rt.T))
        k = len(rows) // block
        if k == 0:
            return FLOW_FLOOR_W
        sel = rows[len(rows) - k * block :, [self._ix[c] for c in (*self.flows, "vpf_tip")]]
        peak = float(np.abs(sel.reshape(k, block, -1).mean(axis=1)).max())
        return peak if np.isfinite(peak) else FLOW_FLOOR_W

    def _col(self, rows: np.ndarray, name: str) -> np.ndarray:
        return rows[:, self._ix[name]]

    def _untint(self) -> None:
        if self.scene is not None and self._tinted:
            for i in range(1, self.n + 1):
                self.scene.tint_body(f"link{i}", None)
        self._tinted = False

    def update(self) -> None:
        """Redraw from the ring (viewer thread)."""
        st = self.rt.published
        controller = str(st["params"]["controller"])
        cols, recent = self.rt.trace_window(AVERAGE_S)
        if cols != list(self._ix):  # the session was rebuilt on another model: other columns
            self._ix = {c: i for i, c in enumerate(cols)}
            self.has_vdc = all(c in self._ix for c in (*self.flows, "vpf_tip"))
        if controller != "vdc" or not self.has_vdc:
            self._untint()
            self._other(controller, recent)
            return
        if len(recent) == 0:
            self.html_flows.content = "<div>No steps yet: press Play.</div>"
            self._untint()
            return
        flows = np.array([self._col(recent, c).mean() for c in self.flows])
        tip = float(self._col(recent, "vpf_tip").mean())
        scale = nice_scale(self._peak_mean())
        bars = [
            _bar(f"p_B{i + 1}", float(v), scale, "W", f"cut driving link {i + 1}")
            for i, v in enumerate(flows)
        ]
        bars.append(_bar("p_T7", tip, scale, "W", "tip flow (B.8)"))
        self.html_flows.content = (
            "<div style='font-size:12px'>" + "".join(bars)
            + f"<div style='color:#555'>full bar = {scale:g} W (the largest 0.1 s mean of a "
            f"flow over the last {SCALE_WINDOW_S:g} s)</div></div>"
        )  # fmt: skip
        in_contact = bool(self.rt.snapshot.in_contact)
        self.md_sentence.content = flow_sentence(flows, tip, in_contact)
        if self.scene is not None and self.cb_tint.value:
            for i, v in enumerate(flows):
                self.scene.tint_body(f"link{i + 1}", diverging(float(v) / scale))
            self._tinted = True
        self.html_mass.content = self._masses(recent[-1])

    def _masses(self, row: np.ndarray) -> str:
        names = [f"m_hat_{i}" for i in range(1, self.n + 1)]
        if not all(c in self._ix for c in names):
            return ""
        est = np.array([row[self._ix[c]] for c in names])
        lines = ["<tr><th>link</th><th>m_hat [kg]</th><th>true [kg]</th><th>gap</th></tr>"]
        for i, m in enumerate(est):
            true = float(self.truth[i]) if self.truth is not None else float("nan")
            gap = f"{m - true:+.3f}" if math.isfinite(true) else "-"
            lines.append(
                f"<tr><td>{i + 1}</td><td>{m:.3f}</td><td>{true:.3f}</td><td>{gap}</td></tr>"
            )
        note = ""
        if self.truth is not None:
            k = int(np.argmax(np.abs(est - self.truth)))
            note = (
                f"<div>The largest gap between the natural-adaptation estimate (Lemma 1) and the "
                f"truth now is link {k + 1}: {est[k]:.3f} kg estimated, "
                f"{self.truth[k]:.3f} kg true.</div>"
            )
        return (
            "<div style='font-size:12px'><b>Link masses, estimate and truth</b>"
            "<table style='width:100%;text-align:right;font-family:monospace'>"
            + "".join(lines) + "</table>" + note + "</div>"
        )  # fmt: skip

    def _other(self, controller: str, recent: np.ndarray) -> None:
        self.md_sentence.content = " "
        self.html_mass.content = ""
        spec = EXTRA.get(controller)
        names = list(channel_names(controller, self.n))
        if spec is not None and names and all(c in self._ix for c in names) and len(recent):
            prefix, unit, what = spec
            vals = np.array([self._col(recent, c).mean() for c in names])
            scale = nice_scale(float(np.abs(vals).max()), 1e-3)
            bars = [_bar(f"j{i + 1}", float(v), scale, unit) for i, v in enumerate(vals)]
            self.html_flows.content = (
                f"<div style='font-size:12px'><b>{controller.upper()}: {what} per joint "
                f"({prefix}_i)</b>" + "".join(bars)
                + f"<div style='color:#555'>full bar = {scale:g} {unit}</div></div>"
            )  # fmt: skip
            return
        if controller not in BUILTIN_CHANNELS and names and all(c in self._ix for c in names):
            self._plugin(controller, names, recent)  # a registered plug-in's own channels
            return
        self.html_flows.content = (
            "<div style='font-size:12px'>This panel is VDC's: the running controller, "
            f"<b>{html.escape(controller)}</b>, has no subsystems or virtual power flows"
            + (
                f", and this live trace was laid out for {'VDC' if self.has_vdc else 'another'} "
                f"at start, so its own channels ({names[0]}...) are not recorded here "
                f"(<code>hule-viz run --controller {controller} --out FILE</code> records them)"
                if names else ""
            )
            + ". Choose vdc in the controller menu to see the flows.</div>"
        )  # fmt: skip

    def _plugin(self, controller: str, names: list[str], recent: np.ndarray) -> None:
        """A bar per trace channel of a plug-in controller (its own names, units and docs)."""
        doc = channel_doc(controller, self.n)
        units = [d[1 : d.index("]")] if d.startswith("[") and "]" in d else "" for d in
                 (doc.get(c, "") for c in names)]  # fmt: skip
        if not len(recent):
            self.html_flows.content = "<div>No steps yet: press Play.</div>"
            return
        vals = np.array([self._col(recent, c).mean() for c in names])
        scale = nice_scale(float(np.abs(vals).max()), 1e-3)
        bars = [_bar(html.escape(c), float(v), scale, html.escape(u), doc.get(c, ""))
                for c, v, u in zip(names, vals, units, strict=True)]  # fmt: skip
        self.html_flows.content = (
            f"<div style='font-size:12px'><b>{html.escape(controller)}: its trace channels, "
            f"averaged over the last {AVERAGE_S:g} s</b>" + "".join(bars)
            + f"<div style='color:#555'>full bar = {scale:g} (each in its unit)</div></div>"
        )  # fmt: skip
