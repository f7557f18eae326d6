"""The Haply Inverse3 as a 1-DoF device port, through the Inverse Service's local websocket.

The service (``ws://127.0.0.1:10001``, its JSON format of version 3.1) streams messages
``{"inverse3": [{"device_id", "config": {...} (first message), "state": {"cursor_position":
{"x", "y", "z"}, "cursor_velocity": {...}}}]}`` and answers each command message
``{"inverse3": [{"device_id", "commands": {"set_cursor_force": {"values": {"x", "y", "z"}}}}]}``
with the next state: forces must keep being sent for states to keep coming. One axis of the
cursor (``axis``, with ``sign``) is the port's axis. URL: ``haply://HOST:PORT?axis=y&sign=1``.

The adapter has hand mode only (the service renders no wall of ours) and no firmware watchdog of
ours: the host's safety layers apply, and the service's own safety applies to the device.
Units: m, m/s, N.
"""

from __future__ import annotations

import contextlib
import json
import time
import urllib.parse
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from hule_viz.device.protocol import DeviceSpec, DeviceState
from hule_viz.device.remote import LinkStats
from hule_viz.device.transport import LinkError
from hule_viz.errors import ParamError

__all__ = ["INVERSE3_SPEC", "Inverse3Device", "parse_haply_url"]

INVERSE3_SPEC = DeviceSpec(
    dof=1, max_force=3.0, max_stiffness=2000.0, max_damping=5.0, max_mass=0.5,
    workspace=(-0.1, 0.1), resolution=1e-5, watchdog_s=0.0,
)  # fmt: skip
"""What the adapter assumes of the device (the service reports no limits in this format): a
conservative cap for a student's hand, not the Inverse3's rating. ``watchdog_s`` 0: none of
ours."""


def parse_haply_url(url: str) -> tuple[str, str, float]:
    """``haply://HOST:PORT?axis=x|y|z&sign=1|-1`` -> (``ws://HOST:PORT``, axis, sign)."""
    u = urllib.parse.urlsplit(url)
    if u.scheme != "haply" or not u.hostname:
        raise ParamError("device", f"{url!r}: a Haply URL is haply://HOST:PORT[?axis=y]")
    try:
        port = u.port or 10001
    except ValueError:
        raise ParamError("device", f"{url!r}: the port must be in [1, 65535]") from None
    q = urllib.parse.parse_qs(u.query)
    axis = q.get("axis", ["y"])[0]
    if axis not in ("x", "y", "z"):
        raise ParamError("axis", f"{axis!r}: one of x, y, z")
    try:
        sign = float(q.get("sign", ["1"])[0])
    except ValueError:
        sign = 0.0
    if sign not in (1.0, -1.0):
        raise ParamError("sign", "1 or -1")
    return f"ws://{u.hostname}:{port}", axis, sign


class Inverse3Device:
    """A :class:`~hule_viz.device.protocol.HapticDevice` over the Inverse Service's websocket."""

    local_mode = False
    """The service renders no wall of ours: hand mode only."""

    def __init__(
        self,
        url: str,
        *,
        spec: DeviceSpec = INVERSE3_SPEC,
        open_timeout: float = 2.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.url = url
        self.ws_url, self.axis, self.sign = parse_haply_url(url)
        self._spec = spec
        self.open_timeout = open_timeout
        self.clock = clock
        self._ws: Any = None
        self.device_id: str | None = None
        self.config: dict[str, Any] = {}
        self._state: DeviceState | None = None
        self._seq = 0
        self._t_sent: float | None = None
        self.rtt: deque[float] = deque(maxlen=20000)
        self.received = 0
        self.sent = 0
        self.on_state: Callable[[DeviceState], None] | None = None

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        """Connect, read the first message (the device's id and config), send zero force."""
        from websockets.sync.client import connect as ws_connect

        try:
            self._ws = ws_connect(self.ws_url, open_timeout=self.open_timeout)
            first = json.loads(self._ws.recv(timeout=self.open_timeout))
        except (OSError, TimeoutError, ValueError) as exc:
            self._close_ws()
            raise LinkError(f"{self.url}: no Inverse Service answered: {exc}") from exc
        devices = first.get("inverse3") or []
        if not devices:
            self._close_ws()
            raise LinkError(f"{self.url}: the service lists no Inverse3")
        self.device_id = devices[0].get("device_id")
        self.config = dict(devices[0].get("config") or {})
        self._take(first, self.clock())
        self.command(0.0)

    def _close_ws(self) -> None:
        if self._ws is not None:
            self._ws.close()
            self._ws = None

    def close(self) -> None:
        """Send zero force and disconnect."""
        if self._ws is None:
            return
        with contextlib.suppress(LinkError):
            self.command(0.0)
        self._close_ws()

    def spec(self) -> DeviceSpec:
        return self._spec

    # ------------------------------------------------------------------ io
    def command(self, force: float) -> None:
        """The force [N] along the port's axis (the other two axes get zero)."""
        if self._ws is None:
            raise LinkError(f"{self.url} is not open")
        values = {"x": 0.0, "y": 0.0, "z": 0.0}
        values[self.axis] = self.sign * float(force)
        msg = {"inverse3": [{"device_id": self.device_id,
                             "commands": {"set_cursor_force": {"values": values}}}]}  # fmt: skip
        try:
            self._ws.send(json.dumps(msg))
        except Exception as exc:  # websockets.ConnectionClosed and OSError
            raise LinkError(f"{self.url}: send failed: {exc}") from exc
        if self._t_sent is None:
            self._t_sent = self.clock()
        self.sent += 1

    def idle(self) -> None:
        self.command(0.0)

    def arm(self) -> None:
        """Nothing to clear on the service's side (the caller clears the host's latch)."""

    def set_wall(self, wall: object) -> None:
        raise ParamError("mode", "the Inverse3 adapter has hand mode only (no local wall)")

    def poll(self) -> list[DeviceState]:
        """Take in what has arrived; returns the new state reports, oldest first."""
        if self._ws is None:
            raise LinkError(f"{self.url} is not open")
        out: list[DeviceState] = []
        while True:
            try:
                raw = self._ws.recv(timeout=0)
            except TimeoutError:
                return out
            except Exception as exc:  # ConnectionClosed
                raise LinkError(f"{self.url}: receive failed: {exc}") from exc
            st = self._take(json.loads(raw), self.clock())
            if st is not None:
                out.append(st)

    def _take(self, data: dict[str, Any], now: float) -> DeviceState | None:
        devices = data.get("inverse3") or []
        if not devices:
            return None
        state = devices[0].get("state") or {}
        pos = (state.get("cursor_position") or {}).get(self.axis, 0.0)
        vel = (state.get("cursor_velocity") or {}).get(self.axis, 0.0)
        if self._t_sent is not None:  # the answer to the oldest unanswered command
            self.rtt.append(now - self._t_sent)
            self._t_sent = None
        self._seq += 1
        self.received += 1
        st = DeviceState(
            seq=self._seq, echo_seq=self.sent, t_device=now, position=self.sign * float(pos),
            velocity=self.sign * float(vel), force=float("nan"), E_c=float("nan"), buttons=0,
            cut=False, fault=0, armed=True, contact=False, mode="hand", rx_age_s=0.0,
            t_host=now,
        )  # fmt: skip
        self._state = st
        if self.on_state is not None:
            self.on_state(st)
        return st

    def read(self) -> DeviceState | None:
        self.poll()
        return self._state

    @property
    def latest(self) -> DeviceState | None:
        return self._state

    @property
    def bad(self) -> int:
        return 0

    def stats(self) -> LinkStats:
        r = np.asarray(self.rtt) * 1e3
        p50 = float(np.percentile(r, 50)) if r.size else None
        p99 = float(np.percentile(r, 99)) if r.size else None
        return LinkStats(p50, p99, int(r.size), self.received, 0, 0, self.sent)
