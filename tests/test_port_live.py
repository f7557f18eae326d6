"""DeviceLink: the simulated device as the hand of a paddle Session (lock-step, exact)."""

from __future__ import annotations

import numpy as np
import pytest

from hule_viz.analysis.paddle.experiments import make_paddle_session
from hule_viz.device.live import CouplingConfig, DeviceLink
from hule_viz.device.lockstep import LockstepDevice
from hule_viz.device.remote import FramedDevice
from hule_viz.device.safety import SafetyConfig
from hule_viz.errors import ParamError, Unsupported


def linked(mode: str, **hand: float) -> tuple[LockstepDevice, DeviceLink, object]:
    session = make_paddle_session(500.0, 1.0)  # wall at z_e = 0, normal +z
    sim = LockstepDevice()
    for k, v in hand.items():
        setattr(sim.paddle, k, v)
    dev = FramedDevice(sim, clock=sim.clock, wait=sim.idle_wait)
    dev.open()
    link = DeviceLink(dev, mode=mode, safety=SafetyConfig(), coupling=CouplingConfig(scale=5.0))
    link.attach(session)
    return sim, link, session


def run(sim: LockstepDevice, link: DeviceLink, session, n: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    s, d = np.empty(n), np.empty(n)
    for k in range(n):
        sim.step()
        link.step(session, sim.clock())
        session.step()
        s[k] = float(session.wall.n @ session.plant.ee_position())
        d[k] = sim.paddle.x
    return s, d


def test_hand_mode_moves_the_simulated_hand() -> None:
    # the student's hand holds the paddle and moves it 5 mm either side of 1 cm at 1 Hz
    sim, link, session = linked("hand", k_h=200.0, b_h=2.0, x0=0.01, amp=0.005, freq=1.0)
    s, d = run(sim, link, session, 2500)
    late = slice(500, None)  # after the paddle has reached the hand's path
    target = 5.0 * (d[late] - d[0])
    assert np.corrcoef(s[late], target)[0, 1] > 0.95
    assert np.ptp(s[late]) > 0.7 * np.ptp(target)  # the sim hand follows the scaled motion
    st = link.state()
    assert st["phase"] == "on" and st["fault"] is None and st["lost"] == 0
    assert st["device"]["mode"] == "hand"
    # the device feels the coupling's reaction, scaled and within its limits
    assert abs(st["f_sent"]) <= 2.0
    assert st["f_sent"] == pytest.approx(-link.force_scale * st["F_coupling"], abs=0.05)


def test_local_mode_sends_the_sessions_wall_to_the_device() -> None:
    # the hand pushes the paddle toward -x: into the mapped wall (sim n.x < z_e = 0)
    sim, link, session = linked("local", push=-0.3)
    run(sim, link, session, 1500)
    st = link.state()
    dev = st["device"]
    assert dev["mode"] == "local" and dev["contact"]
    k_dev = min(500.0 * 5.0 * link.force_scale, 1000.0)  # k_e scale force_scale, clamped
    assert dev["force"] == pytest.approx(0.3, rel=0.02)  # the firmware's wall holds the push
    x_e = link.x_dev0 + (0.0 - link._s0) / 5.0  # the wall's place on the device
    assert sim.paddle.x == pytest.approx(x_e - 0.3 / k_dev, abs=3e-5)


def test_bad_mode_and_coupling_are_refused() -> None:
    sim = LockstepDevice()
    dev = FramedDevice(sim, clock=sim.clock, wait=sim.idle_wait)
    dev.open()
    with pytest.raises(ParamError, match="mode"):
        DeviceLink(dev, mode="both")
    with pytest.raises(ParamError, match="scale"):
        DeviceLink(dev, coupling=CouplingConfig(scale=0.0))


def test_device_port_commands_over_a_pty() -> None:
    import time

    from hule_viz.device.port import TRACE_COLUMNS, DevicePort
    from hule_viz.device.simulate import SimulatedDevice

    session = make_paddle_session(500.0, 1.0)
    port = DevicePort()
    assert port.state() == {"connected": False, "error": None}
    assert np.all(np.isnan(port.row()))
    with pytest.raises(ParamError, match="device"):
        port.apply({"action": "connect", "url": "tcp://h:1"}, session)
    with pytest.raises(ParamError, match="action"):
        port.apply({"action": "launch"}, session)
    with pytest.raises(Unsupported, match="no device is connected"):
        port.apply({"action": "rearm"}, session)
    with SimulatedDevice(transport="pty", hand_k=100.0, hand_amp=0.005, hand_freq=2.0) as sim:
        st = port.apply({"action": "connect", "url": sim.url, "mode": "hand"}, session)
        assert st["connected"] and st["mode"] == "hand" and st["url"] == sim.url
        for _ in range(300):
            port.step(session)
            session.step()
            time.sleep(1e-3)
        row = port.row()
        assert row.shape == (len(TRACE_COLUMNS),) and np.all(np.isfinite(row))
        assert port.apply({"action": "mode", "mode": "local"}, session)["mode"] == "local"
        assert port.apply({"action": "rearm"}, session)["fault"] is None
        with pytest.raises(ParamError, match="mode"):
            port.apply({"action": "mode", "mode": "x"}, session)
        st = port.state()
        assert st["device"] is not None and st["received"] > 100
        assert port.apply({"action": "disconnect"}, session)["connected"] is False
