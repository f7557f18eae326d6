"""The page's controls for the session: Run (play, pause, reset, step, repeat), the virtual wall
(scenario, damping element, k_e, b_e, m_d) and the controller with its impedance (K_d, B_d, t_f).

Every control sends a command (:class:`~hule_viz.server.viewer.actions.Actions`). Values come
back from the session: :meth:`SessionControls.sync` sets a control when the parameter changed
by another route (the HTTP API, a preset, another browser), and puts a control back to the
session's value when the session refused what it sent (a value out of range typed into a
slider's box: the notification names the range, the field shows the session's value again).
Setting a value from Python fires the control's callback with ``client_id = None``; those events
are ignored, so there is no feedback loop.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import viser

from hule_viz.params import TABLE, ParamSpec, live_params
from hule_viz.server.viewer.actions import Actions

__all__ = [
    "IMPEDANCE_SLIDERS",
    "PAGE_SKIPS",
    "SCENARIO_LABELS",
    "WALL_SLIDERS",
    "RunControls",
    "SessionControls",
    "SliderSpec",
    "extra_sliders",
    "set_quiet",
]

SCENARIO_LABELS = {"wall": "wall contact", "square": "square path", "free": "free motion"}

_EFFECT = {
    "next_reset": "applies at the next reset",
    "resets": "changing it restarts the scenario",
    "switches": "switches in place",
}


@dataclass(frozen=True)
class SliderSpec:
    """One slider of parameter ``param`` of the table (:data:`hule_viz.params.TABLE`).

    ``lo``, ``hi``, ``step``: the page's range, inside the table's; ``index``: the element of
    a vector parameter shown (-1: a scalar); ``label``: the text before the unit (default: the
    parameter's name); ``note``: after it. The unit, the doc (the tooltip) and the valid range
    come from the table.
    """

    key: str
    param: str
    lo: float
    hi: float
    step: float
    index: int = -1
    label: str = ""
    note: str = ""

    @property
    def spec(self) -> ParamSpec:
        return TABLE[self.param]

    def unit(self) -> str:
        """The unit; a vector's "translation, rotation" units split by ``index``."""
        units = [u.strip() for u in self.spec.unit.split(",")]
        if self.index < 0 or len(units) == 1:
            return units[0]
        return units[0] if self.index < 3 else units[1]

    def text(self) -> str:
        """The slider's label: name [unit] note."""
        return " ".join(x for x in (f"{self.label or self.param} [{self.unit()}]", self.note) if x)

    def hint(self) -> str:
        """The tooltip: the table's doc and valid range, and when a change takes effect."""
        effect = _EFFECT.get(self.spec.effect, "")
        return self.spec.describe() + (f"; {effect}" if effect else "")

    def value(self, params: dict[str, Any]) -> float:
        """The value the slider shows for the session's ``params``."""
        v = params[self.param]
        return float(v if self.index < 0 else v[self.index])


WALL_SLIDERS = (
    SliderSpec("k_e", "k_e", 0.0, 10000.0, 50.0),
    SliderSpec("b_e", "b_e", 0.0, 100.0, 0.5, note="(element 'damping')"),
    SliderSpec("m_d", "m_d", 0.0, 3.0, 0.01, note="(element 'mass')"),
    SliderSpec("tdpa_alpha_max", "tdpa_alpha_max", 0.0, 200.0, 1.0, note="(element 'tdpa')"),
)
IMPEDANCE_SLIDERS = (
    SliderSpec("K_t", "K_d", 0.0, 1000.0, 5.0, index=2, label="K_d trans. z",
               note="(x, y: 2x)"),
    SliderSpec("K_r", "K_d", 0.0, 500.0, 5.0, index=3, label="K_d rot."),
    SliderSpec("B_t", "B_d", 1.0, 200.0, 1.0, index=2, label="B_d trans."),
    SliderSpec("B_r", "B_d", 1.0, 200.0, 1.0, index=3, label="B_d rot."),
    SliderSpec("f_d", "f_d", -20.0, 20.0, 0.5),
    SliderSpec("t_f", "t_f", 0.5, 120.0, 0.5, note="(on reset)"),
)  # fmt: skip
"""The page's sliders; the K_d and B_d sliders set the diagonal as the paper does: the
translational stiffness x, y twice z, one rotational value, one damping per kind."""

PAGE_SKIPS = {
    "gamma": "its range spans twelve decades and inf (adaptation frozen): not a slider",
    "z_e": "the wall position follows the scenario",
}
"""Live parameters without a control on the page, and why."""


def extra_sliders() -> tuple[SliderSpec, ...]:
    """Sliders for live numeric parameters the page does not place itself (a parameter newly
    added to the table): its whole range in 200 steps."""
    placed = {s.param for s in WALL_SLIDERS + IMPEDANCE_SLIDERS} | set(PAGE_SKIPS)
    out = []
    for name in live_params():
        spec = TABLE[name]
        if name in placed or spec.kind not in ("float", "int") or spec.allow_inf:
            continue
        if not (math.isfinite(spec.lo) and math.isfinite(spec.hi)):
            continue
        step = 1.0 if spec.kind == "int" else (spec.hi - spec.lo) / 200.0
        out.append(SliderSpec(name, name, spec.lo, spec.hi, step))
    return tuple(out)


def set_quiet(handle: Any, value: Any) -> None:
    """Set a control from Python (its callback sees ``client_id None`` and ignores it). A
    slider's range widens to a value beyond it (one the session took by another route, inside
    the parameter's own range), so the slider shows the session's value, not its end."""
    if isinstance(handle, viser.GuiSliderHandle):
        if value > handle.max:
            handle.max = value
        if value < handle.min:
            handle.min = value
    if handle.value != value:
        handle.value = value


class RunControls:
    """The Run folder: play, pause, reset, a single step, repeat the scenario.

    Args:
        server: the Viser server.
        actions: command submission.
        state: the runtime's state at build time (initial values).
    """

    def __init__(self, server: viser.ViserServer, actions: Actions, state: dict[str, Any]) -> None:
        self.act = actions
        gui = server.gui
        with gui.add_folder("Run", expand_by_default=True):
            b_play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, color="green")
            b_pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            b_reset = gui.add_button("Reset", icon=viser.Icon.REFRESH, color="orange")
            b_step = gui.add_button("Single step (1 ms)", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.cb_loop = gui.add_checkbox(
                "Repeat scenario", state["loop_scenario"], hint="restart at the end of the scenario"
            )
        b_play.on_click(self._send("play"))
        b_pause.on_click(self._send("pause"))
        b_reset.on_click(self._send("reset"))
        b_step.on_click(self._single_step)
        self.cb_loop.on_update(self._on_loop)

    def _send(self, kind: str) -> Callable[[Any], None]:
        def cb(event: Any) -> None:
            self.act.submit(event, kind)

        return cb

    def _single_step(self, event: Any) -> None:
        self.act.submit(event, "pause")
        self.act.submit(event, "step", n=1)

    def _on_loop(self, event: Any) -> None:
        if event.client_id is not None:
            self.act.submit(
                event, "set_options", controls=("loop_scenario",),
                loop_scenario=bool(self.cb_loop.value),
            )  # fmt: skip

    def sync(self, st: dict[str, Any]) -> None:
        """Show the runtime's repeat option (also after a refusal)."""
        self.act.take_refused("loop_scenario")
        if st["loop_scenario"] != self.cb_loop.value:
            set_quiet(self.cb_loop, st["loop_scenario"])


class SessionControls:
    """The Virtual wall and Controller folders (and a folder for live parameters added to the
    table since), built in the current GUI container.

    Args:
        server: the Viser server.
        actions: command submission.
        state: the runtime's state at build time (initial values).
        controllers: the controllers that can be chosen.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        actions: Actions,
        state: dict[str, Any],
        controllers: list[str],
    ) -> None:
        self.act = actions
        self._cb_lock = threading.Lock()
        gui = server.gui
        params = state["params"]
        self.specs: dict[str, SliderSpec] = {}
        self.sliders: dict[str, viser.GuiSliderHandle] = {}
        self.dropdowns: dict[str, viser.GuiDropdownHandle[str]] = {}
        with gui.add_folder("Virtual wall", expand_by_default=True):
            labels = [SCENARIO_LABELS[c] for c in TABLE["scenario"].choices]
            self._add_dropdown(gui, "scenario", labels, SCENARIO_LABELS[params["scenario"]])
            self._add_dropdown(
                gui, "element", list(TABLE["element"].choices), params["element"],
                label="damping element",
            )  # fmt: skip
            for spec in WALL_SLIDERS:
                self._add_slider(gui, spec, params)
        with gui.add_folder("Controller and impedance", expand_by_default=True):
            self._add_dropdown(gui, "controller", controllers, params["controller"])
            for spec in IMPEDANCE_SLIDERS:
                self._add_slider(gui, spec, params)
        extra = [s for s in extra_sliders() if s.param in params]
        if extra:
            with gui.add_folder("More live parameters", expand_by_default=False):
                for spec in extra:
                    self._add_slider(gui, spec, params)
        self.dd_scenario = self.dropdowns["scenario"]
        self.dd_element = self.dropdowns["element"]
        self.dd_controller = self.dropdowns["controller"]
        self._keys: dict[str, tuple[str, ...]] = {}
        """The slider keys of each parameter (K_d and B_d: two sliders each)."""
        for key, spec in self.specs.items():
            self._keys[spec.param] = (*self._keys.get(spec.param, ()), key)

    def _add_dropdown(
        self, gui: Any, name: str, options: list[str], value: str, label: str = ""
    ) -> None:
        dd = gui.add_dropdown(
            label or name, options, initial_value=value, hint=TABLE[name].describe()
        )
        dd.on_update(self._dropdown_cb(dd, name))
        self.dropdowns[name] = dd

    def _add_slider(self, gui: Any, spec: SliderSpec, params: dict[str, Any]) -> None:
        sl = gui.add_slider(
            spec.text(), spec.lo, spec.hi, spec.step, spec.value(params), hint=spec.hint()
        )
        sl.on_update(self._slider_cb(spec.key))
        self.specs[spec.key] = spec
        self.sliders[spec.key] = sl

    # ------------------------------------------------------------------ callbacks
    def _slider_cb(self, key: str) -> Callable[[Any], None]:
        def cb(event: Any) -> None:
            if event.client_id is None:  # set from Python: no feedback loop
                return
            param, handle = self.specs[key].param, self.sliders[key]
            with self._cb_lock:  # one control change at a time, in the order they came
                value = float(handle.value)
                if self.act.is_clamp_echo(key, value):  # the browser's clamp of a typed value
                    self._revert(param)
                    return
                self.act.expect_clamp(key, handle, value)
                self.act.touch(key)
                fut = self.act.submit(
                    event, "set_params", controls=self._keys[param],
                    **{param: self._value_of(key)},
                )  # fmt: skip
                if fut is None:  # refused at once: show the session's value again now
                    self._revert(param)
                else:  # taken (beyond the slider, inside the parameter's range): widen it
                    set_quiet(handle, value)

        return cb

    def _revert(self, param: str) -> None:
        """Show the session's value of ``param`` in its sliders."""
        p = self.act.rt.published["params"]
        for key in self._keys[param]:
            set_quiet(self.sliders[key], self.specs[key].value(p))

    def _value_of(self, key: str) -> Any:
        """The parameter value the page's sliders make for slider ``key``."""
        s, spec = self.sliders, self.specs[key]
        if spec.param == "K_d":
            kt, kr = float(s["K_t"].value), float(s["K_r"].value)
            return [2 * kt, 2 * kt, kt, kr, kr, kr]
        if spec.param == "B_d":
            bt, br = float(s["B_t"].value), float(s["B_r"].value)
            return [bt, bt, bt, br, br, br]
        return float(s[key].value)

    def _dropdown_cb(self, dd: viser.GuiDropdownHandle[str], name: str) -> Callable[[Any], None]:
        def cb(event: Any) -> None:
            if event.client_id is None:
                return
            self.act.touch(name)
            value = str(dd.value)
            if name == "scenario":
                value = {v: k for k, v in SCENARIO_LABELS.items()}.get(value, value)
            self.act.submit(event, "set_params", controls=(name,), **{name: value})

        return cb

    # ------------------------------------------------------------------ sync
    def sync(self, st: dict[str, Any]) -> None:
        """Show the session's parameters in the controls: changes made elsewhere (API,
        presets, other pages) and values the session refused.

        A slider a page moved in the last half second is left alone (its newer values are
        still on their way to the session), and synced afterwards; the sliders of one vector
        parameter are synced together. Each sync compares what a control shows with the
        session's value (not with the last value seen), so a change that came and went between
        two syncs still ends with the session's value on the page.
        """
        p = st["params"]
        for keys in self._keys.values():
            refused = self.act.take_refused(*keys)
            if refused or not self.act.busy(*keys):
                for key in keys:
                    set_quiet(self.sliders[key], self.specs[key].value(p))
        for name, dd in self.dropdowns.items():
            # also puts back a choice the session refused (an unavailable controller)
            self.act.take_refused(name)
            value = SCENARIO_LABELS[p[name]] if name == "scenario" else p[name]
            if dd.value != value and value in dd.options and not self.act.busy(name):
                set_quiet(dd, value)
