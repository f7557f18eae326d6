"""The Device port panel: its commands are DevicePort's payloads, its text and marker follow the
state's ``device`` block (a lock-step device on a paddle Session; a Viser server, no browser)."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from typing import Any

import pytest
import viser
from _net import free_port

from hule_viz.analysis.paddle.experiments import make_paddle_session
from hule_viz.device.live import DeviceLink
from hule_viz.device.lockstep import LockstepDevice
from hule_viz.device.port import DevicePort
from hule_viz.device.remote import FramedDevice
from hule_viz.server.viewer.device_panel import DevicePanel, device_text


class _Actions:
    def __init__(self) -> None:
        self.sent: list[tuple[str, dict[str, Any]]] = []

    def submit(self, event: Any, kind: str, *, controls: tuple[str, ...] = (), **payload: Any):  # type: ignore[no-untyped-def]
        self.sent.append((kind, payload))


class _Event:
    client_id = 1
    client = None


@pytest.fixture()
def server() -> Iterator[viser.ViserServer]:
    with contextlib.redirect_stdout(io.StringIO()):
        srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield srv
    with contextlib.redirect_stdout(io.StringIO()):
        srv.stop()


def attached_port() -> tuple[DevicePort, LockstepDevice, Any]:
    session = make_paddle_session(500.0, 1.0)
    sim = LockstepDevice()
    sim.paddle.push = -0.2
    dev = FramedDevice(sim, clock=sim.clock, wait=sim.idle_wait)
    dev.open()
    port = DevicePort()
    port.link = DeviceLink(dev)
    port.link.attach(session)
    for _ in range(300):
        sim.step()
        port.step(session, sim.clock())
        session.step()
    return port, sim, session


def test_panel_sends_device_port_commands(server: viser.ViserServer) -> None:
    act = _Actions()
    panel = DevicePanel(server, act, {"device": None}, url="udp://127.0.0.1:9100")  # type: ignore[arg-type]
    panel.mode.value = "local"
    panel._connect(_Event())
    panel._on_mode(_Event())
    assert act.sent[0] == ("device", {"action": "connect", "url": "udp://127.0.0.1:9100",
                                      "mode": "local"})  # fmt: skip
    assert act.sent[1] == ("device", {"action": "mode", "mode": "local"})
    panel._rearm(_Event())
    panel._disconnect(_Event())
    assert [p["action"] for _, p in act.sent[2:]] == ["rearm", "disconnect"]
    # the same payloads are what the runtime's DevicePort takes
    port, _, session = attached_port()
    assert port.apply(act.sent[1][1], session)["mode"] == "local"


def test_panel_shows_the_device_block(server: viser.ViserServer) -> None:
    port, _, _ = attached_port()
    st = {"device": port.state()}
    panel = DevicePanel(server, _Actions(), st)  # type: ignore[arg-type]
    panel.sync(st)
    text = panel.md.content
    assert "lockstep://" in text and "round trip p50 1.00 ms" in text
    assert f"x = {1e3 * st['device']['device']['position']:.2f} mm" in text
    assert panel.marker.visible
    assert panel.marker.position[2] == pytest.approx(st["device"]["marker"][2])
    panel.sync({"device": {"connected": False, "error": "no spec frame within 1.0 s"}})
    assert "No device connected" in panel.md.content and "no spec frame" in panel.md.content
    assert not panel.marker.visible


def test_fault_text_asks_for_rearm() -> None:
    port, _, session = attached_port()
    assert port.link is not None
    port.link.safety._latch("link lost for 30.0 ms in contact")
    text = device_text(port.state())
    assert "Fault" in text and "Re-arm" in text
    port.apply({"action": "rearm"}, session)
    assert "Fault" not in device_text(port.state())
