"""The device port wired into the live server: the ``device`` command, the runtime loop's
device step, the state's ``device`` block, re-arm through the command, and
``hule-viz serve --device URL`` against ``hule-viz device simulate --transport udp`` on
loopback."""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from hule_viz.analysis.paddle.experiments import make_paddle_session
from hule_viz.commands import DeviceCommand, command_from_dict, command_to_dict, parse_command
from hule_viz.config import SessionConfig
from hule_viz.device.simulate import SimulatedDevice
from hule_viz.errors import ParamError, Unsupported
from hule_viz.server.runtime.live import LiveRuntime
from hule_viz.session import Session


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _until(pred: Callable[[], Any], timeout: float, step: float = 0.05) -> Any:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        got = pred()
        if got:
            return got
        time.sleep(step)
    return pred()


# ---------------------------------------------------------------------- the command
@pytest.mark.parametrize(
    "payload",
    [
        {"action": "connect", "url": "udp://127.0.0.1:9000", "mode": "local"},
        {"action": "connect", "url": "serial:///dev/ttyACM0"},
        {"action": "disconnect"},
        {"action": "mode", "mode": "hand"},
        {"action": "rearm"},
    ],
)
def test_device_command_round_trips(payload: dict[str, Any]) -> None:
    cmd = parse_command("device", payload)
    assert isinstance(cmd, DeviceCommand) and cmd.action == payload["action"]
    wire = json.loads(json.dumps(command_to_dict(cmd)))
    assert wire == {"kind": "device", "payload": payload}
    assert command_from_dict(wire) == cmd


@pytest.mark.parametrize(
    ("payload", "name", "needle"),
    [
        ({"action": "launch"}, "action", "connect, disconnect, mode, rearm"),
        ({}, "action", "one of"),
        ({"action": "connect"}, "url", "udp://HOST:PORT"),
        ({"action": "connect", "url": "  "}, "url", "serial:///dev/ttyACM0"),
        ({"action": "connect", "url": "udp://h:1", "mode": "both"}, "mode", "hand, local"),
        ({"action": "mode"}, "mode", "needs a mode"),
        ({"action": "rearm", "mode": "hand"}, "mode", "only 'connect' and 'mode'"),
        ({"action": "rearm", "url": "udp://h:1"}, "url", "only 'connect'"),
        ({"action": "rearm", "force": 1.0}, "force", "valid: action, mode, url"),
    ],
)
def test_device_command_names_the_bad_parameter(
    payload: dict[str, Any], name: str, needle: str
) -> None:
    with pytest.raises(ParamError) as info:
        parse_command("device", payload)
    assert info.value.name == name
    assert needle in str(info.value)


def test_a_headless_session_refuses_the_device_command() -> None:
    s = Session(SessionConfig(controller="impedance", t_f=1.0))
    with pytest.raises(Unsupported, match="live runtime only") as info:
        s.apply(DeviceCommand("rearm"))
    assert info.value.name == "device"


# ---------------------------------------------------------------------- the live loop
@pytest.fixture
def stalled_device() -> Iterator[SimulatedDevice]:
    """A simulated paddle whose hand draws it 1 cm toward the wall slowly (the sim's hand
    presses the wall through the coupling) and whose link stalls for 200 ms at 2.5 s."""
    with SimulatedDevice(transport="udp", hand_k=50.0, hand_b=50.0, hand_x0=-0.01,
                         stall_at=2.5, stall_ms=200.0) as sim:  # fmt: skip
        yield sim


def test_the_live_loop_runs_the_device_and_rearm_clears_its_fault(
    stalled_device: SimulatedDevice,
) -> None:
    session = make_paddle_session(500.0, 1.0)  # wall 3 cm below the start, normal +z
    rt = LiveRuntime(session, realtime=True, process=False, publish_hz=50.0)
    port = rt._loop.device_port
    with rt:
        assert rt.state()["device"] == {"connected": False, "error": None}
        url = stalled_device.url
        st = rt.submit("device", action="connect", url=url, mode="hand").result(10.0)
        assert st["connected"] and st["url"] == url and st["mode"] == "hand"
        # the loop steps the device: reports arrive, round trips are measured
        # (the state first published after the connect may still be the one from before it)
        _until(lambda: rt.state()["device"].get("received", 0) > 200, 5.0)
        dev = rt.state()["device"]
        assert dev["received"] > 200 and dev["device"]["mode"] == "hand"
        assert dev["rtt_ms_p50"] is not None and 0.0 < dev["rtt_ms_p50"] < 50.0
        # the hand pressing the wall through the device: the force reaches the device
        pressed = _until(lambda: (rt.state()["device"]["device"] or {}).get("force", 0.0)
                         > 0.1, 3.0)  # fmt: skip
        assert pressed, rt.state()["device"]
        # the stall in contact latches the fault (host and device)
        faulted = _until(lambda: rt.state()["device"]["fault"], 5.0)
        assert faulted and rt.state()["device"]["cuts"] >= 1
        _until(lambda: not stalled_device.running or rt.state()["device"]["device"]["fault"], 2.0)
        time.sleep(0.4)  # the stall is over; the latch holds
        assert rt.state()["device"]["fault"] == faulted
        # re-arm through the command: the host and the device clear the fault and stay clear
        assert rt.submit("device", action="rearm").result(5.0)["fault"] is None
        time.sleep(0.5)
        after = rt.state()["device"]
        assert after["fault"] is None, after
        assert after["device"]["armed"] and after["device"]["fault"] == 0
        # a reset couples the device to the new hand pose; the device stays attached
        link = port.link
        assert link is not None
        rt.submit("reset").result(5.0)
        assert port.link is link and link.attached
        assert rt.submit("device", action="mode", mode="local").result(5.0)["mode"] == "local"
    # the loop's end disconnected the device
    assert port.link is None


# ---------------------------------------------------------------------- the CLI, end to end
def _spawn(argv: list[str]) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "hule_viz.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip


def _first_line(p: subprocess.Popen[str], timeout: float) -> dict[str, Any]:
    assert p.stdout is not None
    ready, _, _ = select.select([p.stdout], [], [], timeout)
    line = p.stdout.readline() if ready else ""
    assert line, (p.poll(), p.stderr.read() if p.poll() is not None and p.stderr else "")
    return dict(json.loads(line))


def _get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


def _post(url: str, body: dict[str, Any]) -> Any:
    req = urllib.request.Request(url, json.dumps(body).encode(), method="POST",
                                 headers={"Content-Type": "application/json"})  # fmt: skip
    with urllib.request.urlopen(req, timeout=10) as r:
        return json.loads(r.read())


def _end(p: subprocess.Popen[str]) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


@pytest.mark.slow
def test_serve_device_over_udp_shows_the_device_block_and_rearms() -> None:
    sim = _spawn(["device", "simulate", "--transport", "udp", "--json"])
    serve = None
    try:
        url = _first_line(sim, 20.0)["url"]
        assert url.startswith("udp://127.0.0.1:")
        api_port = _free_port()
        serve = _spawn(["serve", "--device", url, "--port", str(_free_port()), "--api-port",
                        str(api_port), "--json"])  # fmt: skip
        info = _first_line(serve, 90.0)
        assert info["device"] == url
        base = f"http://127.0.0.1:{api_port}"
        live = next(s for s in _get(f"{base}/api/sessions") if s["kind"] == "live")
        _until(lambda: (_get(f"{base}/api/sessions/{live['id']}")["device"] or {})
               .get("received", 0) > 200, 10.0)  # fmt: skip
        dev = _get(f"{base}/api/sessions/{live['id']}")["device"]
        assert dev["connected"] and dev["url"] == url and dev["received"] > 200
        assert dev["rtt_ms_p50"] is not None and 0.0 < dev["rtt_ms_p50"] < 50.0
        assert dev["device"]["mode"] == "hand"
        res = _post(f"{base}/api/sessions/{live['id']}/commands",
                    {"kind": "device", "payload": {"action": "rearm"}})  # fmt: skip
        assert res["kind"] == "device" and res["result"]["fault"] is None
        assert res["state"]["device"]["connected"]
    finally:
        if serve is not None:
            _end(serve)
        _end(sim)


def test_serve_refuses_a_bad_device_url() -> None:
    p = subprocess.run(
        [sys.executable, "-m", "hule_viz.cli", "serve", "--device", "tcp://127.0.0.1:9000",
         "--api-port", "0"], capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2
    assert "--device" in p.stderr and "serial:///dev/ttyACM0" in p.stderr
    assert "udp://HOST:PORT" in p.stderr
