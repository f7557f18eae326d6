"""``hule-viz device test URL``: the device's spec and its link's figures, with no force.

The host sends an idle frame (zero force) once per period and waits on the link's file
descriptor (select) for the answers; each report that echoes a new host frame gives one round
trip (:mod:`hule_viz.device.remote`). Figures: round trip p50 and p99 [ms], state reports per
second, reports lost (gaps in the device's seq), frames the host dropped as bad.
"""

from __future__ import annotations

import select
import time
from typing import Any

from hule_viz.device.remote import FramedDevice
from hule_viz.device.transport import open_url
from hule_viz.errors import ParamError

__all__ = ["link_test"]


def link_test(url: str, *, duration: float = 1.0, rate_hz: float = 1000.0) -> dict[str, Any]:
    """Open ``url``, probe the link for ``duration`` [s] at ``rate_hz`` [Hz], close; JSON-ready."""
    if not 0.05 <= duration <= 60.0:
        raise ParamError("duration", f"{duration} outside [0.05, 60] s")
    if not 1.0 <= rate_hz <= 5000.0:
        raise ParamError("rate", f"{rate_hz} outside [1, 5000] Hz")
    dev = FramedDevice(open_url(url))
    dev.open()
    try:
        fd = dev.transport.fileno()
        dev.rtt.clear()
        r0, l0, t0 = dev.received, dev.lost, time.monotonic()
        period = 1.0 / rate_hz
        next_send = t0
        while True:
            now = time.monotonic()
            if now - t0 >= duration:
                break
            if now >= next_send:
                dev.idle()
                next_send += period
                if next_send < now:  # fell behind: do not burst
                    next_send = now + period
            select.select([fd], [], [], max(0.0, min(next_send, t0 + duration) - now))
            dev.poll()
        elapsed = time.monotonic() - t0
        st = dev.stats()
        return {
            "url": url, "spec": dev.spec().to_json(), "rtt_ms_p50": st.rtt_ms_p50,
            "rtt_ms_p99": st.rtt_ms_p99, "rtt_samples": st.rtt_samples,
            "rate_hz": (dev.received - r0) / elapsed, "lost": dev.lost - l0, "bad": st.bad,
            "sent": st.sent, "duration_s": elapsed,
        }  # fmt: skip
    finally:
        dev.close()
