"""The simulated device over a real pty and UDP loopback: spec, echo round trip, injected delay,
garbage on the wire, the watchdog's cut in device time, a stall in contact, the CLI."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import time

import pytest

from hule_viz.device import frames as fr
from hule_viz.device.linktest import link_test
from hule_viz.device.remote import FramedDevice, connect
from hule_viz.device.safety import Safety, SafetyConfig
from hule_viz.device.simulate import SimulatedDevice
from hule_viz.errors import ParamError


def run_for(dev: FramedDevice, seconds: float, force: float | None) -> list:
    """Send ``force`` (None: nothing) about once a millisecond for ``seconds``; the reports."""
    fd = dev.transport.fileno()
    out = []
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        if force is not None:
            dev.command(force)
        select.select([fd], [], [], 1e-3)
        out += dev.poll()
    return out


@pytest.mark.parametrize("transport", ["pty", "udp"])
def test_link_figures(transport: str) -> None:
    with SimulatedDevice(transport=transport) as sim:
        r = link_test(sim.url, duration=0.3)
    assert r["spec"]["max_force"] == 2.0 and r["spec"]["dof"] == 1
    assert r["rtt_samples"] > 30
    assert 0.0 < r["rtt_ms_p50"] < 20.0
    assert r["lost"] == 0 and r["bad"] == 0
    assert r["rate_hz"] > 300.0  # the device reports every period: about 1000


def test_echo_round_trip_sees_the_injected_delay() -> None:
    with SimulatedDevice(transport="udp", delay_ms=6.0) as sim:
        r = link_test(sim.url, duration=0.3)
    assert r["rtt_ms_p50"] >= 6.0
    assert r["rtt_ms_p50"] < 6.0 + 10.0


def test_garbage_on_the_wire_resyncs_both_ways() -> None:
    with SimulatedDevice(transport="pty") as sim:
        dev = connect(sim.url)
        try:
            for k in range(20):
                dev.transport.write(os.urandom(30 + k) + b"\x00" + os.urandom(7))
                run_for(dev, 0.005, 0.0)
            states = run_for(dev, 0.05, 0.0)
        finally:
            dev.close()
    assert states and states[-1].mode == "hand"  # frames after the garbage were taken in
    assert dev.bad == 0  # the device -> host direction stayed clean
    assert states[-1].armed


def test_watchdog_cuts_within_3_ms_in_device_time() -> None:
    with SimulatedDevice(transport="pty") as sim:
        dev = connect(sim.url)
        try:
            states = run_for(dev, 0.15, 0.05)  # below the contact force: a cut, not a fault
            states += run_for(dev, 0.05, None)
        finally:
            dev.close()
    last = states[-1].echo_seq  # the last host frame the device took in
    took = [s for s in states if s.echo_seq == last]
    assert took and dev.seq - last < 5  # one of the very last frames sent
    # each report says how long before it the device took that frame in (in its ticks)
    t_in = took[0].t_device - took[0].rx_age_s
    assert all(s.t_device - s.rx_age_s == pytest.approx(t_in) for s in took)
    cuts = [s for s in took if s.cut]
    assert cuts and cuts[0].force == 0.0
    assert cuts[0].t_device - t_in <= 3e-3 + 1e-9
    held = [s for s in took if s.t_device < cuts[0].t_device]
    assert all(s.force != 0.0 for s in held)  # the force was on until the cut
    assert all(s.force == 0.0 for s in took if s.t_device >= cuts[0].t_device)
    assert cuts[0].fault == 0


def test_stall_in_contact_latches_a_fault_on_both_sides() -> None:
    with SimulatedDevice(transport="pty", stall_at=0.6, stall_ms=400.0) as sim:
        dev = connect(sim.url)
        # this test's own loop is late at times on a loaded machine: wide late-tick and
        # link-timeout layers, so that only the injected stall (400 ms) trips them
        cfg = SafetyConfig(ramp_s=0.0, slew_rate=1e4, late_tick_s=0.05, link_timeout_s=0.15)
        safety = Safety(dev.spec(), cfg)
        fd = dev.transport.fileno()
        t0 = time.monotonic()
        t_end = t0 + 1.5
        last_state = None
        try:
            while time.monotonic() < t_end:
                now = time.monotonic()
                states = dev.poll()
                if states:
                    last_state = states[-1]
                t_last = None if last_state is None else last_state.t_host
                safety.check_link(now, t_last, last_state.fault if last_state else 0)
                press = -0.5 * min(1.0, (now - t0) / 0.2)  # the hand enters a wall
                dev.command(safety.force(press, t=now))
                select.select([fd], [], [], 1e-3)
        finally:
            dev.close()
    assert safety.fault is not None
    assert last_state is not None and last_state.fault == 1  # the firmware latched too
    assert last_state.force == 0.0


def test_cli_simulate_and_test() -> None:
    cmd = [sys.executable, "-m", "hule_viz.cli", "device", "simulate", "--transport", "udp",
           "--duration", "3", "--json"]  # fmt: skip
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout is not None
        info = json.loads(p.stdout.readline())
        assert info["url"].startswith("udp://127.0.0.1:")
        out = subprocess.run(
            [sys.executable, "-m", "hule_viz.cli", "device", "test", info["url"], "--duration",
             "0.2", "--json"], capture_output=True, text=True, timeout=30, check=True,
        )  # fmt: skip
        r = json.loads(out.stdout)
        for key in ("spec", "rtt_ms_p50", "rtt_ms_p99", "rate_hz", "lost"):
            assert key in r
        assert r["spec"]["max_stiffness"] == 1000.0
    finally:
        p.terminate()
        p.wait(timeout=10)


def test_bad_urls_and_options_name_the_parameter() -> None:
    from hule_viz.device.transport import parse_url

    with pytest.raises(ParamError, match="device"):
        parse_url("tcp://x:1")
    with pytest.raises(ParamError, match="baud"):
        parse_url("serial:///dev/ttyACM0?baud=7")
    with pytest.raises(ParamError, match="drop"):
        SimulatedDevice(drop=2.0)
    out = subprocess.run([sys.executable, "-m", "hule_viz.cli", "device", "test", "udp://h",
                          "--json"], capture_output=True, text=True, timeout=30)  # fmt: skip
    assert out.returncode == 2 and "PORT" in json.loads(out.stdout)["error"]


def test_frame_constants_match_the_firmware_header() -> None:
    from hule_viz.device.build import firmware_dir

    h = (firmware_dir() / "hapkit" / "hk_core.h").read_text()
    for name, value in (("HK_PAYLOAD", fr.PAYLOAD), ("HK_RAW", fr.RAW), ("HK_WIRE", fr.WIRE)):
        assert f"#define {name} {value}u" in h
