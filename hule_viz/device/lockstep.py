"""The simulated device in this process, one period at a time: the firmware core and the paddle
(``libhapkit.so`` through ctypes) behind a link whose delays are counted in periods.

:class:`LockstepDevice` is also a transport (``write``/``read``), so the host's own
:class:`~hule_viz.device.remote.FramedDevice` and safety layers run against it unchanged, on a
simulated clock: results are exact and repeatable, whatever the machine's load.

Per period k: frames due on the host -> device line are taken in, the encoder is read (x_k), the
firmware ticks and its force f_k is held over [kT, (k+1)T) (zero-order hold) while the paddle
integrates, and the state frame enters the device -> host line due at k + delay_up. A host that
answers each report at once therefore closes its loop with d = 1 + delay_up + delay_down periods
of delay (one period is the firmware's: it applies a command at its next tick); local mode's
firmware wall closes it with d = 0.
"""

from __future__ import annotations

import ctypes
import random
from collections import deque
from functools import cache

from hule_viz.device.build import shared_library
from hule_viz.device.transport import LinkError

__all__ = ["HkConfig", "LockstepDevice", "Paddle", "library"]


class HkConfig(ctypes.Structure):
    """``hk_config_t`` (firmware/hapkit/hk_core.h)."""

    _fields_ = [
        ("max_force", ctypes.c_float), ("max_stiffness", ctypes.c_float),
        ("max_damping", ctypes.c_float), ("max_mass", ctypes.c_float),
        ("ws_min", ctypes.c_float), ("ws_max", ctypes.c_float),
        ("resolution", ctypes.c_float), ("contact_force", ctypes.c_float),
        ("T_us", ctypes.c_uint16), ("watchdog_us", ctypes.c_uint16),
        ("local_watchdog_ms", ctypes.c_uint16), ("fault_ms", ctypes.c_uint16),
        ("ramp_ticks", ctypes.c_uint8), ("dof", ctypes.c_uint8),
    ]  # fmt: skip


class Paddle(ctypes.Structure):
    """``paddle_t`` (firmware/sim/paddle.h)."""

    _fields_ = [
        *((n, ctypes.c_double) for n in (
            "m", "b", "res", "x", "v", "t", "push", "k_h", "b_h", "x0", "amp", "freq", "f_hand")),
        ("substeps", ctypes.c_int),
    ]  # fmt: skip


@cache
def library() -> ctypes.CDLL:
    """The core and the paddle, built once (:func:`hule_viz.device.build.shared_library`)."""
    lib = ctypes.CDLL(str(shared_library()))
    p, f, u8, sz = ctypes.c_void_p, ctypes.c_float, ctypes.c_uint8, ctypes.c_size_t
    lib.hk_default_config.argtypes = [ctypes.POINTER(HkConfig)]
    lib.hk_init.argtypes = [p, ctypes.POINTER(HkConfig)]
    lib.hk_rx.argtypes = [p, ctypes.c_char_p, sz]
    lib.hk_tick.argtypes = [p, f, u8]
    lib.hk_tick.restype = f
    lib.hk_tx.argtypes = [p, ctypes.c_char_p, sz]
    lib.hk_tx.restype = sz
    lib.hk_sizeof.restype = sz
    lib.hk_config_sizeof.restype = sz
    lib.hk_crc16.argtypes = [ctypes.c_char_p, sz]
    lib.hk_crc16.restype = ctypes.c_uint16
    lib.paddle_default.argtypes = [ctypes.POINTER(Paddle)]
    lib.paddle_read.argtypes = [ctypes.POINTER(Paddle)]
    lib.paddle_read.restype = ctypes.c_double
    lib.paddle_step.argtypes = [ctypes.POINTER(Paddle), ctypes.c_double, ctypes.c_double]
    lib.paddle_sizeof.restype = ctypes.c_int
    if lib.paddle_sizeof() != ctypes.sizeof(Paddle):
        raise RuntimeError("paddle_t layout differs from hule_viz.device.lockstep.Paddle")
    if lib.hk_config_sizeof() != ctypes.sizeof(HkConfig):
        raise RuntimeError("hk_config_t layout differs from hule_viz.device.lockstep.HkConfig")
    return lib


class LockstepDevice:
    """Firmware + paddle + link, advanced by :meth:`step`; a transport for the host.

    delay_up / delay_down: link delays [periods]; drop: probability a frame is lost (each way).
    Paddle and firmware options are set on :attr:`paddle` and :attr:`config` before the first
    step (``mass`` [kg], ``damping`` [N s/m], ``res`` [m], ``push`` [N] are shortcuts).
    """

    url = "lockstep://"

    def __init__(
        self,
        *,
        delay_up: int = 0,
        delay_down: int = 0,
        drop: float = 0.0,
        seed: int = 1,
        mass: float = 0.1,
        damping: float = 1.0,
        res: float = 1e-5,
        push: float = 0.0,
        x0: float = 0.0,
        **config: float,
    ) -> None:
        self.lib = library()
        self.config = HkConfig()
        self.lib.hk_default_config(ctypes.byref(self.config))
        for k, v in config.items():
            setattr(self.config, k, v)
        self.paddle = Paddle()
        self.lib.paddle_default(ctypes.byref(self.paddle))
        self.paddle.m, self.paddle.b, self.paddle.res = mass, damping, res
        self.paddle.push, self.paddle.x = push, x0
        self._hk = ctypes.create_string_buffer(int(self.lib.hk_sizeof()))
        self._started = False
        self.delay_up, self.delay_down, self.drop = int(delay_up), int(delay_down), float(drop)
        self._rng = random.Random(seed)
        self._up: deque[tuple[int, bytes]] = deque()
        self._down: deque[tuple[int, bytes]] = deque()
        self._txbuf = ctypes.create_string_buffer(64)
        self.k = 0
        """Periods done."""
        self.f = 0.0
        """Force the firmware holds over the current period [N]."""
        self.link_up = True
        """False: the link carries nothing (a pulled cable)."""

    @property
    def T(self) -> float:
        """Control period [s]."""
        return self.config.T_us * 1e-6

    def clock(self) -> float:
        """Simulated time [s] (the host's clock in lock-step)."""
        return self.k * self.T

    # ------------------------------------------------------------------ transport
    def open(self) -> None:
        if not self._started:
            self.lib.hk_init(self._hk, ctypes.byref(self.config))
            self._started = True

    def close(self) -> None:
        pass

    def fileno(self) -> int:
        """A lock-step device has no file descriptor: the host steps it instead of waiting."""
        raise LinkError("a lock-step device has no file descriptor (step it)")

    def write(self, data: bytes) -> None:
        if self.link_up and not (self.drop and self._rng.random() < self.drop):
            self._down.append((self.k + self.delay_down, bytes(data)))

    def read(self) -> bytes:
        out = bytearray()
        while self._up and self._up[0][0] <= self.k:
            out += self._up.popleft()[1]
        return bytes(out)

    # ------------------------------------------------------------------ time
    def step(self, n: int = 1) -> None:
        """Advance ``n`` periods."""
        self.open()
        lib, hk = self.lib, self._hk
        for _ in range(n):
            self.k += 1
            while self._down and self._down[0][0] <= self.k:
                data = self._down.popleft()[1]
                lib.hk_rx(hk, data, len(data))
            x = lib.paddle_read(ctypes.byref(self.paddle))
            self.f = float(lib.hk_tick(hk, x, 0))
            lib.paddle_step(ctypes.byref(self.paddle), self.f, self.T)
            m = lib.hk_tx(hk, self._txbuf, 64)
            if m and self.link_up and not (self.drop and self._rng.random() < self.drop):
                self._up.append((self.k + self.delay_up, self._txbuf.raw[:m]))

    def idle_wait(self) -> None:
        """What the host does while it waits (ten periods)."""
        self.step(10)
