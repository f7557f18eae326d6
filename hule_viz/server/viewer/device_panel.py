"""The "Device port" folder: connect a haptic device, choose its mode, watch the link, re-arm.

Controls send ``device`` commands (payloads of :meth:`hule_viz.device.port.DevicePort.apply`):
**Connect** with the URL box and the mode, **Disconnect**, the mode dropdown, and **Re-arm**
after a latched fault. The status line shows what the runtime's state's ``device`` block says:
the link's round trip p50 / p99 [ms], reports lost, faults latched (cuts), the soft start's
phase, the device's position [mm], force [N] and E_c [mJ], and why it is not connected. A small
sphere in the scene marks where the device puts the coupling's target.
"""

from __future__ import annotations

from typing import Any

import viser

from hule_viz.server.viewer.actions import Actions

__all__ = ["DevicePanel", "device_text"]

MARKER = "/device_port/marker"


def _ms(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2f}"


def device_text(block: dict[str, Any] | None) -> str:
    """The status markdown for a state's ``device`` block."""
    if not block or not block.get("connected"):
        err = (block or {}).get("error")
        return "No device connected." + (f" Last error: {err}" if err else "")
    lines = [
        f"**{block['url']}**, {block['mode']} mode; round trip p50 {_ms(block['rtt_ms_p50'])} ms, "
        f"p99 {_ms(block['rtt_ms_p99'])} ms; {block['lost']} lost, {block['bad']} bad frames; "
        f"faults {block['cuts']}, late ticks {block['late_ticks']}; soft start: {block['phase']}.",
    ]
    d = block.get("device")
    if d:
        lines.append(
            f"Device: x = {1e3 * d['position']:.2f} mm, force {d['force']:.3f} N, "
            f"E_c {1e3 * d['E_c']:.2f} mJ"
            + (", **cut**" if d["cut"] else "")
            + (", in the wall" if d["contact"] else "")
        )
    if block.get("fault"):
        lines.append(f"**Fault:** {block['fault']}. Press Re-arm when the handle is free.")
    if block.get("wall_clamped"):
        lines.append("Clamped to the device: " + ", ".join(block["wall_clamped"]) + ".")
    return "\n\n".join(lines)


class DevicePanel:
    """The folder, built in the current GUI container.

    Args:
        server: the Viser server.
        actions: command submission.
        state: the runtime's state at build time (its ``device`` block, if any).
        url: the URL box's first value (``hule-viz serve --device URL``).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        actions: Actions,
        state: dict[str, Any],
        url: str = "udp://127.0.0.1:9000",
    ) -> None:
        self.act = actions
        gui = server.gui
        block = state.get("device")
        with gui.add_folder("Device port", expand_by_default=False):
            self.md = gui.add_markdown(device_text(block))
            self.url = gui.add_text(
                "device URL", initial_value=(block or {}).get("url") or url,
                hint="serial:///dev/ttyACM0 (a Hapkit on USB) or udp://HOST:PORT; "
                "hule-viz device simulate prints one",
            )  # fmt: skip
            self.mode = gui.add_dropdown(
                "mode", ["hand", "local"], initial_value=(block or {}).get("mode") or "hand",
                hint="hand: the device moves the hand and feels the coupling; local: the "
                "device's firmware renders the wall itself (slow links)",
            )  # fmt: skip
            b_connect = gui.add_button("Connect", icon=viser.Icon.PLUG)
            b_disconnect = gui.add_button("Disconnect", icon=viser.Icon.PLUG_OFF)
            self.b_rearm = gui.add_button("Re-arm", icon=viser.Icon.REFRESH, color="red")
        b_connect.on_click(self._connect)
        b_disconnect.on_click(self._disconnect)
        self.b_rearm.on_click(self._rearm)
        self.mode.on_update(self._on_mode)
        self.marker = server.scene.add_icosphere(
            MARKER, radius=0.012, color=(40, 160, 220), visible=False
        )
        self._shown = ""

    def _connect(self, event: Any) -> None:
        self.act.submit(
            event, "device", controls=("device",), action="connect",
            url=str(self.url.value).strip(), mode=str(self.mode.value),
        )  # fmt: skip

    def _disconnect(self, event: Any) -> None:
        self.act.submit(event, "device", action="disconnect")

    def _rearm(self, event: Any) -> None:
        self.act.submit(event, "device", action="rearm")

    def _on_mode(self, event: Any) -> None:
        if event.client_id is None:
            return
        self.act.submit(event, "device", controls=("device",), action="mode",
                        mode=str(self.mode.value))  # fmt: skip

    def sync(self, st: dict[str, Any]) -> None:
        """Show the state's ``device`` block (status text, marker)."""
        block = st.get("device")
        text = device_text(block)
        if text != self._shown:
            self.md.content = text
            self._shown = text
        marker = (block or {}).get("marker")
        self.marker.visible = bool(marker)
        if marker:
            self.marker.position = (float(marker[0]), float(marker[1]), float(marker[2]))
