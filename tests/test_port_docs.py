"""docs/device_port.md against the code: the safety defaults, the firmware's defaults, the frame
sizes and the AVR sizes it quotes (the stable-stiffness table: tests/test_port_lockstep.py)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hule_viz.device import build
from hule_viz.device import frames as fr
from hule_viz.device.lockstep import LockstepDevice
from hule_viz.device.safety import SafetyConfig

DOC = Path(__file__).resolve().parent.parent / "docs" / "device_port.md"


def _text() -> str:
    return " ".join(DOC.read_text(encoding="utf-8").split())


def test_host_safety_defaults_are_the_ones_it_quotes() -> None:
    c, t = SafetyConfig(), _text()
    assert f"below {c.soft_start_force:g} N, then a linear ramp over {c.ramp_s:g} s" in t
    assert f"**Slew limit**: {c.slew_rate:g} N/s" in t
    assert f"more than {1e3 * c.late_tick_s:g} ms after the previous one" in t
    assert f"No state report for {1e3 * c.link_timeout_s:g} ms while the force is above " \
           f"{c.contact_force:g} N" in t  # fmt: skip
    assert f"the user's cap, {c.force_cap:g} N by default" in t


def test_firmware_defaults_are_the_ones_it_quotes() -> None:
    c, t = LockstepDevice().config, _text()
    assert f"no valid frame for {c.watchdog_us / 1000:g} ms (`watchdog_us`" in t
    assert f"after {c.local_watchdog_ms} ms without a frame" in t
    assert f"silent for {c.fault_ms} ms (`fault_ms`)" in t
    assert f"above {c.contact_force:.1f} N (`contact_force`)" in t
    assert f"over {c.ramp_ticks} ticks (`ramp_ticks`)" in t


def test_frame_sizes_are_the_ones_it_quotes() -> None:
    t = _text()
    assert f"{fr.RAW} bytes, little-endian" in t
    assert f"COBS-encoded ({fr.BODY} bytes) and ends with one 0x00 ({fr.WIRE} bytes)" in t


@pytest.mark.skipif(build.arduino_core_dir() is None or not build.avr_available(),
                    reason="avr-gcc or the Arduino AVR core is not installed")  # fmt: skip
def test_avr_sizes_are_the_ones_it_quotes(tmp_path: Path) -> None:
    m = re.search(r"(\d+) bytes of flash and (\d+) bytes of RAM bare-metal, (\d+) bytes and "
                  r"(\d+) bytes as a sketch", _text())  # fmt: skip
    assert m, "the sizes sentence changed"
    bare, ino = build.build_avr(tmp_path), build.build_arduino(tmp_path)
    assert [int(g) for g in m.groups()] == [bare.text, bare.data + bare.bss, ino.text,
                                            ino.data + ino.bss]  # fmt: skip


def test_inverse3_cap_is_the_one_it_quotes() -> None:
    from hule_viz.device.inverse3 import INVERSE3_SPEC

    assert f"assumes a {INVERSE3_SPEC.max_force:g} N force cap" in _text()
