"""The Hapkit firmware builds: native (the simulated device) always; the ATmega328P when
avr-gcc is installed (Debian: gcc-avr avr-libc), the Arduino sketch when the Arduino AVR core is
(Debian: arduino-core-avr)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from hule_viz.device import build

FLASH = 32768 - 512  # the Uno's boot loader keeps 512 bytes
RAM = 2048


def test_native_builds_compile_warning_free(tmp_path: Path) -> None:
    root = build.firmware_dir()
    srcs = [root / "hapkit" / "hk_core.c", root / "hapkit" / "hk_hw.c", root / "sim" / "paddle.c"]
    cmd = ["cc", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c", *map(str, srcs)]
    subprocess.run(cmd, cwd=tmp_path, check=True, capture_output=True)
    assert build.sim_binary().is_file() and build.shared_library().is_file()


@pytest.mark.skipif(not build.avr_available(), reason="avr-gcc not installed (gcc-avr avr-libc)")
def test_bare_metal_firmware_builds_for_the_atmega328p(tmp_path: Path) -> None:
    b = build.build_avr(tmp_path)
    assert b.elf.is_file()
    assert 0 < b.text < FLASH
    assert b.data + b.bss < RAM - 512  # room left for the stack


@pytest.mark.skipif(
    build.arduino_core_dir() is None or not build.avr_available(),
    reason="the Arduino AVR core is not installed (arduino-core-avr)",
)
def test_arduino_sketch_builds_for_the_uno(tmp_path: Path) -> None:
    b = build.build_arduino(tmp_path)
    assert 0 < b.text < FLASH
    assert b.data + b.bss < RAM - 512
