"""The simulated device: the firmware core on a paddle model in its own process (a pty or UDP).

:class:`SimulatedDevice` builds ``firmware/sim/hapkit_sim.c``
(:func:`hule_viz.device.build.sim_binary`) and runs it; the child ticks at 1 kHz against the
wall clock and prints where it listens. The link impairments (delay, jitter, drops, a stall)
and the paddle (mass, damping, encoder step, a scripted hand) are its options. Units: ms for
the link, SI for the paddle.
"""

from __future__ import annotations

import json
import math
import select
import subprocess
import time
from dataclasses import dataclass, fields
from typing import Any

from hule_viz.device.build import sim_binary
from hule_viz.device.transport import LinkError
from hule_viz.errors import ParamError

__all__ = ["SimOptions", "SimulatedDevice"]


@dataclass(frozen=True, slots=True)
class SimOptions:
    """Options of the simulated device (``hapkit_sim --name value``)."""

    transport: str = "pty"
    """``pty`` (a serial port) or ``udp`` (127.0.0.1)."""
    port: int = 0
    """UDP port (0: any free one)."""
    delay_ms: float = 0.0
    """Delay of every device -> host frame [ms] (a USB bridge's latency timer acts here)."""
    delay_down_ms: float = 0.0
    """Delay of every host -> device frame [ms]."""
    jitter_ms: float = 0.0
    """Uniform extra delay in [0, jitter] per frame [ms] (order kept)."""
    drop: float = 0.0
    """Probability that a frame (or a piece of the byte stream) is lost, each direction."""
    stall_at: float = 0.0
    """Start of a stall [s after start]: nothing passes either way."""
    stall_ms: float = 0.0
    """Length of the stall [ms] (0: none)."""
    duration: float = 0.0
    """Run time [s] (0: until stopped)."""
    seed: int = 1
    mass: float = 0.1
    """Paddle moving mass at the handle [kg]."""
    damping: float = 1.0
    """Paddle viscous damping [N s/m]."""
    res: float = 1e-5
    """Encoder step at the handle [m] (0: exact)."""
    push: float = 0.0
    """Hand: constant force [N]."""
    hand_k: float = 0.0
    """Hand: spring toward the target [N/m]."""
    hand_b: float = 0.0
    """Hand: damper [N s/m]."""
    hand_x0: float = 0.0
    hand_amp: float = 0.0
    """Hand target x0 + amp sin(2 pi freq t) [m]."""
    hand_freq: float = 0.0
    x0: float = 0.0
    """Paddle start position [m]."""
    max_force: float = 2.0
    max_stiffness: float = 1000.0
    watchdog_us: int = 2000

    def validate(self) -> None:
        """Raises :class:`ParamError` naming the first option out of range."""
        if self.transport not in ("pty", "udp"):
            raise ParamError("transport", f"{self.transport!r}: one of pty, udp")
        for name, lo, hi in (
            ("delay_ms", 0.0, 1000.0), ("delay_down_ms", 0.0, 1000.0), ("jitter_ms", 0.0, 1000.0),
            ("drop", 0.0, 1.0), ("stall_ms", 0.0, 60000.0), ("mass", 1e-3, 100.0),
            ("damping", 0.0, 1000.0), ("res", 0.0, 1e-2), ("max_force", 0.0, 100.0),
            ("stall_at", 0.0, 1e6), ("push", -100.0, 100.0), ("hand_k", 0.0, 1e5),
            ("hand_b", 0.0, 1e3), ("hand_amp", 0.0, 1.0), ("hand_freq", 0.0, 100.0),
            ("port", 0, 65535), ("watchdog_us", 1000, 60000),
        ):  # fmt: skip
            v = float(getattr(self, name))
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ParamError(name, f"{v} outside [{lo}, {hi}]")

    def argv(self) -> list[str]:
        out: list[str] = []
        for f in fields(self):
            out += [f"--{f.name.replace('_', '-')}", str(getattr(self, f.name))]
        return out


class SimulatedDevice:
    """A running ``hapkit_sim`` child; :attr:`url` is where it listens. Use as a context manager."""

    def __init__(self, options: SimOptions | None = None, **kw: Any) -> None:
        self.options = options or SimOptions(**kw)
        self.options.validate()
        self.url = ""
        self.pid = 0
        self.counters: dict[str, Any] = {}
        self._proc: subprocess.Popen[str] | None = None

    def start(self, timeout: float = 5.0) -> SimulatedDevice:
        self._proc = subprocess.Popen(
            [str(sim_binary()), *self.options.argv()],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert self._proc.stdout is not None
        ready, _, _ = select.select([self._proc.stdout], [], [], timeout)
        line = self._proc.stdout.readline() if ready else ""
        if not line:
            self.stop()
            raise LinkError(f"hapkit_sim did not start within {timeout} s")
        info = json.loads(line)
        self.url, self.pid = info["url"], int(info["pid"])
        return self

    @property
    def running(self) -> bool:
        """The child is alive."""
        return self._proc is not None and self._proc.poll() is None

    def stop(self) -> dict[str, Any]:
        """Stop the child; returns its counters (ticks, overruns, frames, drops, fault)."""
        p = self._proc
        if p is None:
            return self.counters
        if p.poll() is None:
            p.terminate()
        try:
            _, err = p.communicate(timeout=5.0)
        except subprocess.TimeoutExpired:
            p.kill()
            _, err = p.communicate()
        self._proc = None
        for line in reversed((err or "").splitlines()):
            if line.startswith("{"):
                self.counters = json.loads(line)
                break
        return self.counters

    def wait(self, timeout: float) -> dict[str, Any]:
        """Wait for a child started with ``duration`` to end; returns its counters."""
        p = self._proc
        if p is not None:
            deadline = time.monotonic() + timeout
            while p.poll() is None and time.monotonic() < deadline:
                time.sleep(0.01)
        return self.stop()

    def __enter__(self) -> SimulatedDevice:
        return self.start() if self._proc is None else self

    def __exit__(self, *exc: object) -> None:
        self.stop()
