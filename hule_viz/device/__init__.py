"""The device port: real haptic devices as the simulation's hand (docs/device_port.md).

- :mod:`~hule_viz.device.protocol`: the :class:`HapticDevice` protocol, :class:`DeviceSpec`,
  :class:`DeviceState`;
- :mod:`~hule_viz.device.frames`: fixed-size binary frames (magic, seq, echo, payload, CRC-16,
  COBS framing);
- :mod:`~hule_viz.device.transport`: USB serial (pyserial) and UDP, by URL;
- :mod:`~hule_viz.device.remote`: :class:`FramedDevice`, the protocol over a transport;
- :mod:`~hule_viz.device.safety`: the host's safety layers;
- :mod:`~hule_viz.device.build`, :mod:`~hule_viz.device.simulate`,
  :mod:`~hule_viz.device.lockstep`: the firmware's builds and the simulated device (a child
  process on a pty or UDP, or in-process one period at a time);
- :mod:`~hule_viz.device.stability`: stable stiffness against the link's delay;
- :mod:`~hule_viz.device.linktest`: the ``device test`` figures;
- :mod:`~hule_viz.device.live`: :class:`DeviceLink`, what a live session owns to use a device.

This package sits in the ``analysis`` layer (it drives a Session, it is driven by the server).
"""

from hule_viz.device.protocol import DeviceSpec, DeviceState, HapticDevice
from hule_viz.device.remote import FramedDevice, connect

__all__ = ["DeviceSpec", "DeviceState", "FramedDevice", "HapticDevice", "connect"]
