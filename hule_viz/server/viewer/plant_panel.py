"""The device: the plant profile (ideal, able) and the device-realism fields a student can change.

The fields, their units, ranges and docs come from :func:`hule_viz.plant_config.plant_fields`;
the page shows the ones that change what the wall feels like (delay, actuator lag, transmission
compliance, friction, strap compliance, sensor noise, the acceleration estimator of the varying
mass) over a range narrower than the field's own. A plant change needs a new session, so the
controls do not apply one by one: **Apply the plant** sends one ``set_options`` command with the
profile and the fields that differ from it, and the session restarts on the new plant.

A value out of a field's own range (typed into a slider's box) is refused at once, naming the
field and its range, and the field shows the session's value again; a plant the session refuses
puts every field back to the session's plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import viser

from hule_viz.errors import ParamError
from hule_viz.plant_config import PLANT_PROFILES, make_plant_config, plant_fields
from hule_viz.server.viewer.actions import Actions
from hule_viz.server.viewer.controls import set_quiet

__all__ = ["DEVICE_FIELDS", "DeviceField", "PlantPanel"]


@dataclass(frozen=True)
class DeviceField:
    """A plant field on the page: its slider range and step (inside the field's own range)."""

    name: str
    lo: float = 0.0
    hi: float = 1.0
    step: float = 0.01


DEVICE_FIELDS = (
    DeviceField("delay", 0, 5, 1),
    DeviceField("tau_a", 0.0, 0.002, 5e-5),
    DeviceField("k_j", 0.0, 30000.0, 500.0),
    DeviceField("c_j", 0.0, 5.0, 0.1),
    DeviceField("f_coulomb", 0.0, 0.05, 0.001),
    DeviceField("f_stiction", 0.0, 0.05, 0.001),
    DeviceField("friction_comp", 0.0, 1.0, 0.05),
    DeviceField("k_cuff", 0.0, 10000.0, 100.0),
    DeviceField("fs_noise", 0.0, 1.0, 0.01),
    DeviceField("accel_estimator"),
)
"""The plant fields the page shows (a choice field gets a dropdown)."""


def _short(doc: str) -> str:
    """The first sentence of a field's doc (the tooltip keeps all of it)."""
    return doc.split(". ")[0].split(" (")[0].rstrip(".")


class PlantPanel:
    """The "Device (plant)" folder, built in the current GUI container.

    Args:
        server: the Viser server.
        actions: command submission.
        state: the runtime's state at build time (``plant``, ``plant_set``).
    """

    def __init__(self, server: viser.ViserServer, actions: Actions, state: dict[str, Any]) -> None:
        self.act = actions
        self.meta = plant_fields()
        self.fields = [f for f in DEVICE_FIELDS if f.name in self.meta]
        gui = server.gui
        self._seen: tuple[str, dict[str, Any]] | None = None
        profile = str(state.get("plant", "ideal"))
        values = self._values(profile, state.get("plant_set") or {})
        self.handles: dict[str, Any] = {}
        with gui.add_folder("Device (plant)", expand_by_default=False):
            self.md = gui.add_markdown(self._text(profile, state.get("plant_set") or {}))
            self.dd_profile = gui.add_dropdown(
                "plant profile", list(PLANT_PROFILES), initial_value=profile,
                hint="ideal: the rigid frictionless plant the controllers assume; able: an "
                "ABLE-like device (delay, actuator lag, compliance, friction; docs/device.md)",
            )  # fmt: skip
            for f in self.fields:
                self.handles[f.name] = self._add(gui, f, values[f.name])
            b_apply = gui.add_button(
                "Apply the plant (restarts the session)", icon=viser.Icon.CHECK, color="blue"
            )
        self.dd_profile.on_update(self._on_profile)
        for name, handle in self.handles.items():
            if not self.meta[name].get("choices"):  # a slider: a value can be typed
                handle.on_update(self._field_cb(name))
        b_apply.on_click(self.apply)
        self._seen = (profile, dict(state.get("plant_set") or {}))
        self._shown = self._seen
        """The session's plant as the panel last showed it (profile, overrides)."""

    def _add(self, gui: Any, f: DeviceField, value: Any) -> Any:
        m = self.meta[f.name]
        unit = f" [{m['unit']}]" if m["unit"] else ""
        label = f"{f.name}{unit}"
        hint = f"{m['doc']} Valid: {m['range'] if m['range'] else ', '.join(m['choices'])}."
        if m.get("choices"):
            return gui.add_dropdown(label, list(m["choices"]), initial_value=str(value), hint=hint)
        lo, hi = max(f.lo, m["range"][0]), min(f.hi, m["range"][1])
        return gui.add_slider(label, lo, hi, f.step, min(max(float(value), lo), hi), hint=hint)

    def _values(self, profile: str, overrides: dict[str, Any]) -> dict[str, Any]:
        cfg = make_plant_config(profile, overrides)
        return {f.name: getattr(cfg, f.name) for f in self.fields}

    def _text(self, profile: str, overrides: dict[str, Any]) -> str:
        extra = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                          for k, v in sorted(overrides.items()))  # fmt: skip
        return (
            f"The session runs the **{profile}** plant"
            + (f" with {extra}" if extra else "")
            + ". Change the fields, then apply: the session restarts on the new device."
        )

    def _field_cb(self, name: str) -> Any:
        def cb(event: Any) -> None:
            if event.client_id is None:
                return
            handle = self.handles[name]
            value = handle.value
            if self.act.is_clamp_echo(f"plant.{name}", value):  # the browser's clamp
                self._put_back(name)
                return
            self.act.expect_clamp(f"plant.{name}", handle, float(value))
            try:
                make_plant_config(str(self.dd_profile.value), {name: value})
            except ParamError as exc:
                self._put_back(name)
                self.act.notify(event, "Not applied", str(exc))
                return
            set_quiet(handle, value)  # beyond the slider, inside the field's range: widen it

        return cb

    def _put_back(self, name: str) -> None:
        """Show field ``name``'s value of the session (or of the page's profile) again."""
        value = self._field_value(name)
        set_quiet(self.handles[name], value if isinstance(value, str) else float(value))

    def _field_value(self, name: str) -> Any:
        """What field ``name`` shows when it is put back: the session's value when the page's
        profile is the session's, else the page's profile's own."""
        profile, overrides = self._shown
        if str(self.dd_profile.value) != profile:
            profile, overrides = str(self.dd_profile.value), {}
        return self._values(profile, overrides)[name]

    def _on_profile(self, event: Any) -> None:
        if event.client_id is None:
            return
        for name, value in self._values(str(self.dd_profile.value), {}).items():
            set_quiet(self.handles[name], value if isinstance(value, str) else float(value))

    def _page_values(self) -> dict[str, Any]:
        """The page's field values, typed as the chosen profile's."""
        base = self._values(str(self.dd_profile.value), {})
        out: dict[str, Any] = {}
        for f in self.fields:
            value = self.handles[f.name].value
            if isinstance(base[f.name], int):
                value = round(value)
            elif not isinstance(base[f.name], str):
                value = float(value)
            out[f.name] = value
        return out

    def overrides(self) -> dict[str, Any]:
        """The page's field values that differ from the chosen profile's."""
        base = self._values(str(self.dd_profile.value), {})
        return {k: v for k, v in self._page_values().items() if v != base[k]}

    def apply(self, event: Any) -> None:
        """Send the plant: ``set_options`` with the profile and its overrides. On the
        session's own profile the session keeps its overrides unless sent, so a shown field
        the session overrides is sent too (back at the profile's value it drops the
        override)."""
        profile = str(self.dd_profile.value)
        plant_set = self.overrides()
        if profile == self._shown[0]:
            values = self._page_values()
            plant_set.update({k: values[k] for k in self._shown[1] if k in values})
        self.act.submit(
            event, "set_options", controls=("plant",), plant=profile, plant_set=plant_set
        )

    def sync(self, st: dict[str, Any]) -> None:
        """Show the session's plant when it changed (from this page, another, or the API) or
        the session refused the page's; put back a field whose typed value was refused."""
        now = (str(st.get("plant", "ideal")), dict(st.get("plant_set") or {}))
        if now == self._seen and not self.act.take_refused("plant"):
            self._shown = now
            return
        self._seen = now
        profile, overrides = now
        self.md.content = self._text(profile, overrides)
        set_quiet(self.dd_profile, profile)
        for name, value in self._values(profile, overrides).items():
            set_quiet(self.handles[name], value if isinstance(value, str) else float(value))
        self._shown = now  # once the page shows it: a field typed after this is the user's
