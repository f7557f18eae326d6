"""Builds of the Hapkit firmware's C: the native simulated device, its shared library, and AVR.

The sources live in ``firmware/`` (``hapkit/hk_core.c``: framing, watchdog, local wall;
``sim/paddle.c``: the paddle model; ``sim/hapkit_sim.c``: the simulated device's main loop).
Native builds use the C compiler on ``PATH`` (``$CC``, default ``cc``) and are cached under
:func:`hule_viz.resources.cache_dir` by a hash of the sources and flags, so a second call costs
one hash. :func:`build_avr` compiles the firmware for the ATmega328P with ``avr-gcc``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

from hule_viz.errors import HuleVizError
from hule_viz.resources import cache_dir

__all__ = [
    "AvrBuild",
    "BuildError",
    "arduino_core_dir",
    "avr_available",
    "build_arduino",
    "build_avr",
    "firmware_dir",
    "shared_library",
    "sim_binary",
]

CORE = ("hapkit/hk_core.c",)
SIM = ("sim/paddle.c",)
HEADERS = ("hapkit/hk_core.h", "sim/paddle.h")
FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra")


class BuildError(HuleVizError):
    """A firmware build failed (the compiler's message is kept)."""


@cache
def firmware_dir() -> Path:
    """The folder holding ``hapkit/`` and ``sim/`` (a checkout's ``firmware/``, or the wheel's)."""
    checkout = Path(__file__).resolve().parents[2] / "firmware"
    if (checkout / "hapkit" / "hk_core.c").is_file():
        return checkout
    bundled = Path(str(resources.files("hule_viz") / "_data" / "firmware"))
    if (bundled / "hapkit" / "hk_core.c").is_file():
        return bundled
    raise BuildError(f"firmware sources not found in {checkout} or {bundled}")


def _compiler() -> str:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler {cc!r} not found on PATH (set CC, or install gcc)")
    return cc


def _digest(files: tuple[str, ...], extra: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    root = firmware_dir()
    for rel in (*files, *HEADERS):
        h.update(rel.encode())
        h.update((root / rel).read_bytes())
    h.update(" ".join(extra).encode())
    return h.hexdigest()[:16]


def _build(name: str, sources: tuple[str, ...], flags: tuple[str, ...]) -> Path:
    cc = _compiler()
    key = _digest(sources, (cc, *flags))
    out_dir = cache_dir("firmware", key)
    out = out_dir / name
    if out.is_file():
        return out
    out_dir.mkdir(parents=True, exist_ok=True)
    root = firmware_dir()
    fd, tmp = tempfile.mkstemp(prefix=name + ".", dir=out_dir)
    os.close(fd)
    cmd = [cc, *FLAGS, *flags, "-o", tmp, *(str(root / s) for s in sources), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        Path(tmp).unlink(missing_ok=True)
        raise BuildError(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    os.chmod(tmp, 0o755)
    os.replace(tmp, out)  # atomic: concurrent builders agree on one file
    return out


def sim_binary() -> Path:
    """The simulated device's executable (``firmware/sim/hapkit_sim.c`` + core + paddle)."""
    return _build("hapkit_sim", ("sim/hapkit_sim.c", *CORE, *SIM), ())


def shared_library() -> Path:
    """The core and the paddle as a shared library, for the lock-step simulation (ctypes)."""
    return _build("libhapkit.so", (*CORE, *SIM), ("-shared", "-fPIC"))


def avr_available() -> bool:
    """``avr-gcc`` is on PATH (Debian: ``apt-get install gcc-avr avr-libc``)."""
    return shutil.which("avr-gcc") is not None and shutil.which("avr-size") is not None


@dataclass(frozen=True, slots=True)
class AvrBuild:
    """An ATmega328P build of the bare-metal firmware."""

    elf: Path
    text: int
    """Flash used by code and constants [bytes] (the ATmega328P has 32768, 512 of them for the
    boot loader)."""
    data: int
    """Initialised RAM [bytes]."""
    bss: int
    """Zeroed RAM [bytes] (data + bss must leave room for the stack in 2048)."""


def build_avr(out_dir: Path) -> AvrBuild:
    """Compile and link ``hapkit/hk_core.c``, ``hk_hw.c`` and ``baremetal/hk_avr.c`` for the
    ATmega328P, warnings as errors; the sizes are ``avr-size``'s."""
    if not avr_available():
        raise BuildError("avr-gcc not found (Debian: apt-get install gcc-avr avr-libc)")
    root = firmware_dir()
    elf = out_dir / "hapkit.elf"
    cmd = [
        "avr-gcc", "-mmcu=atmega328p", "-DF_CPU=16000000UL", "-std=c99", "-Os", "-Wall",
        "-Wextra", "-Werror", "-ffunction-sections", "-fdata-sections", "-Wl,--gc-sections",
        f"-I{root / 'hapkit'}", "-o", str(elf),
        str(root / "hapkit" / "hk_core.c"), str(root / "hapkit" / "hk_hw.c"),
        str(root / "hapkit" / "baremetal" / "hk_avr.c"), "-lm",
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    return AvrBuild(elf, *_avr_size(elf))


ARDUINO_CORE = Path("/usr/share/arduino/hardware/arduino/avr")
"""Where Debian's ``arduino-core-avr`` puts the Arduino AVR core."""


CORE_SKIP = frozenset({"WString.cpp"})
"""Core sources left out: the sketch uses no ``String``, and Debian's core 1.8.7 ``WString.cpp``
needs ``DECIMAL_DIG``, which gcc-avr 5.4's C++ headers do not define."""


def arduino_core_dir() -> Path | None:
    """The Arduino AVR core (``$ARDUINO_AVR_CORE`` or Debian's ``arduino-core-avr``), if any."""
    root = Path(os.environ.get("ARDUINO_AVR_CORE", ARDUINO_CORE))
    return root if (root / "cores" / "arduino" / "Arduino.h").is_file() else None


def _avr_size(elf: Path) -> tuple[int, int, int]:
    size = subprocess.run(["avr-size", str(elf)], capture_output=True, text=True, check=True)
    text, data, bss = (int(v) for v in size.stdout.splitlines()[1].split()[:3])
    return text, data, bss


def build_arduino(out_dir: Path) -> AvrBuild:
    """Compile and link the sketch ``hapkit/hapkit.ino`` against the Arduino AVR core (board
    Uno: ATmega328P at 16 MHz), as the Arduino IDE does: the ``.ino`` as C++, the sketch's ``.c``
    files as C, the core's sources, then one link with unused sections dropped."""
    core = arduino_core_dir()
    if core is None or not avr_available() or shutil.which("avr-g++") is None:
        raise BuildError(
            "the Arduino AVR core or avr-g++ is missing (Debian: apt-get install gcc-avr "
            "avr-libc arduino-core-avr)"
        )
    sketch = firmware_dir() / "hapkit"
    common = [
        "-mmcu=atmega328p", "-DF_CPU=16000000L", "-DARDUINO=10807", "-DARDUINO_AVR_UNO",
        "-DARDUINO_ARCH_AVR", "-Os", "-ffunction-sections", "-fdata-sections",
        f"-I{core / 'cores' / 'arduino'}", f"-I{core / 'variants' / 'standard'}", f"-I{sketch}",
    ]  # fmt: skip
    units: list[tuple[list[str], Path]] = [
        (["avr-g++", "-x", "c++", "-std=gnu++11", "-fno-exceptions", "-Wall", "-Werror"],
         sketch / "hapkit.ino"),
        *((["avr-gcc", "-std=c99", "-Wall", "-Wextra", "-Werror"], sketch / n)
          for n in ("hk_core.c", "hk_hw.c")),
    ]  # fmt: skip
    for src in sorted((core / "cores" / "arduino").iterdir()):
        if src.name in CORE_SKIP:
            continue
        if src.suffix == ".c":
            units.append((["avr-gcc", "-std=gnu11"], src))
        elif src.suffix == ".cpp":
            units.append((["avr-g++", "-std=gnu++11", "-fno-exceptions"], src))
        elif src.suffix == ".S":
            units.append((["avr-gcc", "-x", "assembler-with-cpp"], src))
    objs: list[str] = []
    for i, (cc, src) in enumerate(units):
        obj = out_dir / f"{i:02d}_{src.name}.o"
        cmd = [*cc, *common, "-c", str(src), "-o", str(obj)]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise BuildError(f"{' '.join(cmd)} failed:\n{proc.stderr}")
        objs.append(str(obj))
    elf = out_dir / "hapkit_ino.elf"
    cmd = ["avr-gcc", "-mmcu=atmega328p", "-Os", "-Wl,--gc-sections", "-o", str(elf), *objs, "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    return AvrBuild(elf, *_avr_size(elf))
