"""The live runtime's device port: connect, disconnect, mode and re-arm by command, one
:class:`~hule_viz.device.live.DeviceLink` stepped per control period, the API's ``device`` block
and the device's row for recordings.

The runtime's loop owns one :class:`DevicePort` and, in the thread that owns the Session:

- calls :meth:`DevicePort.step` before each control step;
- passes a ``device`` command's payload to :meth:`DevicePort.apply`
  (``{"action": "connect", "url": ..., "mode": ...}``, ``{"action": "disconnect"}``,
  ``{"action": "mode", "mode": "hand"|"local"}``, ``{"action": "rearm"}``);
- calls :meth:`DevicePort.reattach` after the Session is reset or rebuilt;
- puts :meth:`DevicePort.state` in its published state as ``device``;
- appends :meth:`DevicePort.row` (columns :data:`TRACE_COLUMNS`) to what it records.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hule_viz.device.inverse3 import Inverse3Device
from hule_viz.device.live import LINK_MODES, CouplingConfig, DeviceLink
from hule_viz.device.remote import FramedDevice, connect
from hule_viz.device.safety import SafetyConfig
from hule_viz.device.transport import parse_url
from hule_viz.errors import HuleVizError, ParamError, Unsupported
from hule_viz.session import Session

__all__ = ["ACTIONS", "TRACE_COLUMNS", "DevicePort", "open_device"]

log = logging.getLogger(__name__)

ACTIONS = ("connect", "disconnect", "mode", "rearm")

TRACE_COLUMNS = (
    "dev_t", "dev_x", "dev_v", "dev_f", "dev_E_c", "dev_f_sent", "dev_F_coupling", "dev_cut",
    "dev_fault", "dev_rtt_ms",
)  # fmt: skip
"""The device's columns in a recording: device time [s], position [m], velocity [m/s], force
held [N], its E_c [J], force the host sent [N], coupling force on the handle [N], cut (0/1),
fault code, newest round trip [ms]; NaN while no device is attached."""


def open_device(url: str) -> FramedDevice | Inverse3Device:
    """Open the device at ``url``: ``serial://...`` and ``udp://...`` speak the port's frames,
    ``haply://HOST:PORT[?axis=y]`` the Haply Inverse Service's websocket."""
    if url.startswith("haply://"):
        dev = Inverse3Device(url)
        dev.open()
        return dev
    parse_url(url)  # a bad URL is a ParamError naming ``device``
    return connect(url)


class DevicePort:
    """At most one device attached to the live Session."""

    def __init__(
        self, safety: SafetyConfig | None = None, coupling: CouplingConfig | None = None
    ) -> None:
        self.safety = safety
        self.coupling = coupling
        self.link: DeviceLink | None = None
        self.error: str | None = None
        """Why the last connect failed or the link was dropped."""

    # ------------------------------------------------------------------ commands
    def connect(self, url: str, session: Session, mode: str = "hand") -> dict[str, Any]:
        """Open ``url`` and attach it to ``session`` (a device already attached is closed)."""
        if mode not in LINK_MODES:
            raise ParamError("mode", f"{mode!r}: one of {', '.join(LINK_MODES)}")
        if not url.startswith("haply://"):
            parse_url(url)  # a bad URL is a ParamError naming ``device``, before disconnecting
        self.disconnect(session)
        try:
            dev = open_device(url)
        except HuleVizError as exc:
            self.error = str(exc)
            raise
        try:
            self.link = DeviceLink(dev, mode=mode, safety=self.safety, coupling=self.coupling)
        except HuleVizError:
            dev.close()
            raise
        self.link.attach(session, float(session.cfg.plant.T))
        self.error = None
        return self.state()

    def disconnect(self, session: Session | None = None) -> dict[str, Any]:
        """Detach and close the device (nothing when none is attached)."""
        if self.link is not None:
            self.link.detach(session)
            self.link = None
        return self.state()

    def apply(self, payload: Mapping[str, Any], session: Session) -> dict[str, Any]:
        """A ``device`` command. Raises :class:`ParamError` naming the bad field."""
        action = payload.get("action")
        if action not in ACTIONS:
            raise ParamError("action", f"{action!r}: one of {', '.join(ACTIONS)}")
        if action == "connect":
            url = payload.get("url")
            if not isinstance(url, str) or not url:
                raise ParamError("url", "a device URL: serial:///dev/ttyACM0 or udp://HOST:PORT")
            return self.connect(url, session, str(payload.get("mode", "hand")))
        if action == "disconnect":
            return self.disconnect(session)
        if self.link is None:
            raise Unsupported("device", "no device is connected")
        if action == "mode":
            self.link.set_mode(str(payload.get("mode")))
        else:
            self.link.rearm()
        return self.state()

    def reattach(self, session: Session) -> None:
        """After a reset or rebuild: couple the device to the new hand pose."""
        if self.link is not None:
            self.link.attach(session, float(session.cfg.plant.T))

    # ------------------------------------------------------------------ the period
    def step(self, session: Session, t: float | None = None) -> None:
        """One control period (nothing when no device is attached); ``t`` [s]: the host time
        on the device's clock (default: now, ``time.monotonic``)."""
        if self.link is not None:
            self.link.step(session, t, float(session.cfg.plant.T))

    # ------------------------------------------------------------------ outputs
    def state(self) -> dict[str, Any]:
        """The API state's ``device`` block."""
        if self.link is None:
            return {"connected": False, "error": self.error}
        return {"connected": True, "error": self.error, **self.link.state()}

    def row(self) -> np.ndarray:
        """This period's values of :data:`TRACE_COLUMNS`."""
        out = np.full(len(TRACE_COLUMNS), math.nan)
        link = self.link
        st = None if link is None else link.device.latest
        if link is None or st is None:
            return out
        rtt = link.device.rtt[-1] * 1e3 if link.device.rtt else math.nan
        out[:] = (st.t_device, st.position, st.velocity, st.force, st.E_c, link.f_sent,
                  link.F_coupling, float(st.cut), float(st.fault), rtt)  # fmt: skip
        return out
