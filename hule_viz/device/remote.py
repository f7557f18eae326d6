"""A :class:`~hule_viz.device.protocol.HapticDevice` that speaks the port's frames over a transport.

The host numbers its frames (``seq``) and the device echoes the last one it took in, so each state
report whose echo is new gives one round trip: host send -> device tick -> host receive [s]
(it includes the wait for the device's next tick, at most one period). Lost reports are gaps in
the device's ``seq``.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hule_viz.device import frames as fr
from hule_viz.device.protocol import MODES, DeviceSpec, DeviceState
from hule_viz.device.transport import LinkError, SerialTransport, Transport, UdpTransport, open_url

__all__ = ["FramedDevice", "LinkStats", "connect"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class LinkStats:
    """Counters of one link (round trips over the last ``window`` echoes)."""

    rtt_ms_p50: float | None
    rtt_ms_p99: float | None
    rtt_samples: int
    received: int
    """State reports received."""
    lost: int
    """Device frames missing (gaps in the device's seq)."""
    bad: int
    """Frames the host dropped (CRC, length, magic)."""
    sent: int


class FramedDevice:
    """The device port over serial or UDP (hand mode: :meth:`command`; local mode:
    :meth:`set_wall`)."""

    def __init__(
        self,
        transport: Transport,
        *,
        clock: Callable[[], float] = time.monotonic,
        hello_timeout: float = 1.0,
        rtt_window: int = 20000,
        wait: Callable[[], None] | None = None,
    ) -> None:
        self.transport = transport
        self.url = transport.url
        self.clock = clock
        self.hello_timeout = hello_timeout
        self._wait = wait or (lambda: time.sleep(0.01))
        self._decoder = fr.FrameDecoder()
        self._seq = 0
        self._sent_at = np.full(65536, np.nan)
        self._last_echo = -1
        self._last_dev_seq: int | None = None
        self._spec: DeviceSpec | None = None
        self._state: DeviceState | None = None
        self.rtt: deque[float] = deque(maxlen=rtt_window)
        """Round trips [s], newest last."""
        self.received = 0
        self.lost = 0
        self.sent = 0
        self.on_state: Callable[[DeviceState], None] | None = None
        """Called with every state report, in order (recording, tests)."""

    # ------------------------------------------------------------------ sending
    def _send(self, type_: int, payload: bytes = b"") -> int:
        self._seq = (self._seq + 1) & 0xFFFF
        echo = self._last_dev_seq if self._last_dev_seq is not None else 0
        self._sent_at[self._seq] = self.clock()
        self.transport.write(fr.encode_frame(type_, self._seq, echo, payload))
        self.sent += 1
        return self._seq

    def command(self, force: float) -> None:
        """Hand mode: the force [N] the device holds from its next tick."""
        self._send(fr.T_FORCE, fr.force_payload(force))

    def set_wall(self, wall: fr.WallPayload) -> None:
        """Local mode: the wall the firmware renders at its own rate (send at about 100 Hz)."""
        self._send(fr.T_WALL, wall.pack())

    def idle(self) -> None:
        """No force; keeps the link alive."""
        self._send(fr.T_IDLE)

    def arm(self) -> None:
        """Clear the device's latched fault."""
        self._send(fr.T_ARM)

    # ------------------------------------------------------------------ receiving
    def poll(self) -> list[DeviceState]:
        """Take in what has arrived; returns the new state reports, oldest first."""
        data = self.transport.read()
        if not data:
            return []
        now = self.clock()
        out: list[DeviceState] = []
        for f in self._decoder.feed(data):
            if self._last_dev_seq is not None:  # every device frame takes a seq
                self.lost += (f.seq - self._last_dev_seq - 1) & 0xFFFF
            self._last_dev_seq = f.seq
            if f.type == fr.T_SPEC:
                self._spec = _spec(fr.SpecPayload.unpack(f.payload))
            elif f.type == fr.T_STATE:
                st = self._take_state(f, now)
                out.append(st)
                if self.on_state is not None:
                    self.on_state(st)
        return out

    def _take_state(self, f: fr.Frame, now: float) -> DeviceState:
        p = fr.StatePayload.unpack(f.payload)
        self.received += 1
        if f.echo != self._last_echo:
            t0 = self._sent_at[f.echo]
            if np.isfinite(t0):
                self.rtt.append(now - float(t0))
                self._sent_at[f.echo] = np.nan
            self._last_echo = f.echo
        T = p.T_us * 1e-6 if p.T_us else 1e-3
        st = DeviceState(
            seq=f.seq, echo_seq=f.echo, t_device=p.t_us * 1e-6, position=p.x, velocity=p.v,
            force=p.f, E_c=p.E_c, buttons=p.buttons, cut=bool(p.flags & fr.FLAG_CUT),
            fault=p.fault, armed=bool(p.flags & fr.FLAG_ARMED),
            contact=bool(p.flags & fr.FLAG_CONTACT),
            mode=MODES[p.mode] if p.mode < len(MODES) else f"mode{p.mode}",
            rx_age_s=p.rx_age_ticks * T if p.rx_age_ticks != 0xFFFF else float("inf"), t_host=now,
        )  # fmt: skip
        self._state = st
        return st

    @property
    def latest(self) -> DeviceState | None:
        """The newest state report taken in so far (no polling)."""
        return self._state

    @property
    def seq(self) -> int:
        """The seq of the host's last frame."""
        return self._seq

    @property
    def bad(self) -> int:
        """Frames the host dropped (CRC, length, magic)."""
        return self._decoder.bad

    def read(self) -> DeviceState | None:
        """The newest state report (None before the first); never blocks."""
        self.poll()
        return self._state

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        """Open the transport, ask for the spec until it comes (``hello_timeout`` [s]), arm.

        Between asks it calls ``wait`` (default: sleep 10 ms; a lock-step device steps)."""
        self.transport.open()
        deadline = self.clock() + self.hello_timeout
        while self._spec is None:
            self._send(fr.T_HELLO)
            self._wait()
            self.poll()
            if self.clock() > deadline:
                self.transport.close()
                raise LinkError(f"{self.url}: no spec frame within {self.hello_timeout} s")
        self.arm()
        self.idle()

    def close(self) -> None:
        """Zero force (two idle frames) and close."""
        try:
            self.idle()
            self.idle()
        except LinkError:
            pass
        self.transport.close()

    def spec(self) -> DeviceSpec:
        if self._spec is None:
            raise LinkError(f"{self.url}: not open (no spec yet)")
        return self._spec

    def stats(self) -> LinkStats:
        """Round-trip percentiles [ms] and the frame counters."""
        r = np.asarray(self.rtt) * 1e3
        p50 = float(np.percentile(r, 50)) if r.size else None
        p99 = float(np.percentile(r, 99)) if r.size else None
        return LinkStats(p50, p99, int(r.size), self.received, self.lost, self._decoder.bad,
                         self.sent)  # fmt: skip


def _f32(v: float) -> float:
    """A float32 field shown with the 7 digits it holds."""
    return float(f"{v:.7g}")


def _spec(p: fr.SpecPayload) -> DeviceSpec:
    return DeviceSpec(
        dof=p.dof, max_force=_f32(p.max_force), max_stiffness=_f32(p.max_stiffness),
        max_damping=_f32(p.max_damping), max_mass=_f32(p.max_mass),
        workspace=(_f32(p.ws_min), _f32(p.ws_max)), resolution=_f32(p.resolution),
        watchdog_s=p.watchdog_us * 1e-6, version=p.version,
    )  # fmt: skip


def connect(url: str, **kw: object) -> FramedDevice:
    """Open the device at ``url`` (``serial:///dev/ttyACM0``, ``udp://127.0.0.1:9000``)."""
    t: SerialTransport | UdpTransport = open_url(url)
    dev = FramedDevice(t, **kw)  # type: ignore[arg-type]
    dev.open()
    return dev
