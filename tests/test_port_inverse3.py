"""The Haply Inverse3 adapter against a fake Inverse Service on loopback (JSON over websocket,
one state per command, as the service's 3.1 format)."""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.server import serve

from hule_viz.analysis.paddle.experiments import make_paddle_session
from hule_viz.device.inverse3 import Inverse3Device, parse_haply_url
from hule_viz.device.live import DeviceLink
from hule_viz.device.port import DevicePort
from hule_viz.errors import ParamError

T = 1e-3
MASS = 0.2  # kg per axis of the fake cursor


class FakeService:
    """Integrates m a = f on each axis of a cursor, one step of T per command received."""

    def __init__(self) -> None:
        self.pos = {"x": 0.0, "y": 0.0, "z": 0.0}
        self.vel = {"x": 0.0, "y": 0.0, "z": 0.0}
        self.forces: list[dict[str, float]] = []

    def message(self, first: bool) -> str:
        dev: dict[str, Any] = {"device_id": "INV3-TEST",
                               "state": {"cursor_position": dict(self.pos),
                                         "cursor_velocity": dict(self.vel)}}  # fmt: skip
        if first:
            dev["config"] = {"handedness": "right"}
        return json.dumps({"inverse3": [dev], "wireless_verse_grip": []})

    def handler(self, ws: Any) -> None:
        with contextlib.suppress(ConnectionClosed):
            self._serve(ws)

    def _serve(self, ws: Any) -> None:
        ws.send(self.message(True))
        for raw in ws:
            cmd = json.loads(raw)["inverse3"][0]
            assert cmd["device_id"] == "INV3-TEST"
            f = cmd["commands"]["set_cursor_force"]["values"]
            self.forces.append(f)
            for a in "xyz":
                self.vel[a] += f[a] / MASS * T
                self.pos[a] += self.vel[a] * T
            ws.send(self.message(False))


@pytest.fixture()
def service() -> Iterator[tuple[FakeService, str]]:
    fake = FakeService()
    server = serve(fake.handler, "127.0.0.1", 0)
    port = server.socket.getsockname()[1]
    th = threading.Thread(target=server.serve_forever, daemon=True)
    th.start()
    yield fake, f"haply://127.0.0.1:{port}?axis=z&sign=-1"
    server.shutdown()
    th.join(5)


def pump(dev: Inverse3Device, force: float, n: int) -> None:
    for _ in range(n):
        dev.command(force)
        for _ in range(200):  # the answer to this command
            if dev.poll():
                break
            threading.Event().wait(1e-4)


def test_force_and_position_along_the_chosen_axis(service: tuple[FakeService, str]) -> None:
    fake, url = service
    dev = Inverse3Device(url)
    dev.open()
    assert dev.device_id == "INV3-TEST" and dev.config["handedness"] == "right"
    pump(dev, 0.5, 100)  # +0.5 N on the port's axis = -0.5 N on z (sign -1)
    assert all(f["x"] == 0.0 and f["y"] == 0.0 for f in fake.forces)
    assert fake.forces[-1]["z"] == pytest.approx(-0.5)
    st = dev.latest
    assert st is not None
    assert st.position == pytest.approx(-fake.pos["z"]) and st.position > 0.0
    assert st.velocity == pytest.approx(0.5 / MASS * 0.1, rel=0.05)
    assert dev.stats().rtt_samples >= 90 and dev.stats().rtt_ms_p50 is not None
    dev.close()
    # closing sends zero force; the fake service's thread records it when it has read it
    deadline = time.monotonic() + 5.0
    while fake.forces[-1]["z"] != 0.0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert fake.forces[-1]["z"] == 0.0


def test_hand_mode_through_the_adapter(service: tuple[FakeService, str]) -> None:
    _fake, url = service
    session = make_paddle_session(500.0, 1.0)
    port = DevicePort()
    st = port.connect(url, session)
    assert st["connected"] and st["url"] == url
    link = port.link
    assert isinstance(link, DeviceLink)
    for _ in range(300):
        port.step(session)  # the device's clock
        session.step()
        threading.Event().wait(2e-4)
    st = port.state()
    assert st["received"] > 100
    assert st["device"]["force"] is None and st["device"]["E_c"] is None  # not reported
    json.dumps(st, allow_nan=False)  # the API's device block is plain JSON
    with pytest.raises(ParamError, match="hand mode only"):
        port.apply({"action": "mode", "mode": "local"}, session)
    with pytest.raises(ParamError, match="hand mode only"):
        port.connect(url, session, mode="local")
    port.disconnect(session)


def test_bad_haply_urls_name_the_parameter() -> None:
    assert parse_haply_url("haply://127.0.0.1") == ("ws://127.0.0.1:10001", "y", 1.0)
    with pytest.raises(ParamError, match="axis"):
        parse_haply_url("haply://h:1?axis=w")
    with pytest.raises(ParamError, match="sign"):
        parse_haply_url("haply://h:1?sign=2")
