"""Byte transports for the device frames: USB serial (pyserial) and UDP, chosen by URL.

``serial:///dev/ttyACM0`` (optionally ``?baud=115200``; default 1,000,000 baud, exact on a 16 MHz
ATmega328P) and ``udp://HOST:PORT`` (one frame per datagram, the same bytes). Both are
non-blocking: :meth:`Transport.read` returns what has arrived.
"""

from __future__ import annotations

import socket
import urllib.parse
from dataclasses import dataclass
from typing import Any, Protocol

from hule_viz.errors import HuleVizError, ParamError

__all__ = [
    "DEFAULT_BAUD",
    "LinkError",
    "SerialTransport",
    "Transport",
    "UdpTransport",
    "open_url",
    "parse_url",
]

DEFAULT_BAUD = 1_000_000


class LinkError(HuleVizError):
    """The link to a device failed (cannot open, or lost)."""


class Transport(Protocol):
    """A byte pipe to one device."""

    url: str

    def open(self) -> None: ...
    def close(self) -> None: ...
    def write(self, data: bytes) -> None: ...
    def read(self) -> bytes: ...
    def fileno(self) -> int: ...


@dataclass(frozen=True, slots=True)
class Url:
    """A parsed device URL."""

    scheme: str
    """``serial`` or ``udp``"""
    path: str
    """Serial device path, or UDP host."""
    port: int
    baud: int


def parse_url(url: str) -> Url:
    """``serial:///dev/ttyACM0[?baud=N]`` or ``udp://HOST:PORT``. Raises :class:`ParamError`."""
    u = urllib.parse.urlsplit(url)
    if u.scheme == "serial":
        path = u.path or u.netloc
        if not path:
            raise ParamError("device", f"{url!r}: a serial URL names a port, serial:///dev/ttyACM0")
        q = urllib.parse.parse_qs(u.query)
        try:
            baud = int(q.get("baud", [DEFAULT_BAUD])[0])
        except ValueError:
            raise ParamError("baud", f"{url!r}: baud must be an integer") from None
        if not 1200 <= baud <= 12_000_000:
            raise ParamError("baud", f"{baud} outside [1200, 12000000]")
        return Url("serial", path, 0, baud)
    if u.scheme == "udp":
        try:
            port = u.port
        except ValueError:
            port = None
        if not u.hostname or port is None or not 1 <= port <= 65535:
            raise ParamError("device", f"{url!r}: a UDP URL is udp://HOST:PORT, PORT in [1, 65535]")
        return Url("udp", u.hostname, port, 0)
    raise ParamError(
        "device", f"{url!r}: the scheme must be serial:// or udp:// (serial:///dev/ttyACM0, "
        "udp://127.0.0.1:9000)",
    )  # fmt: skip


class SerialTransport:
    """USB serial through pyserial (raw 8N1, no flow control, non-blocking reads)."""

    def __init__(self, path: str, baud: int = DEFAULT_BAUD) -> None:
        self.url = f"serial://{path}"
        self.path = path
        self.baud = baud
        self._port: Any = None
        self.dropped = 0
        """Frames not written because the port's buffer was full."""

    def open(self) -> None:
        try:
            import serial  # pyserial
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise LinkError("the serial transport needs pyserial (pip install pyserial)") from exc
        try:
            self._port = serial.Serial(self.path, self.baud, timeout=0, write_timeout=0.01)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"cannot open {self.path}: {exc}") from exc
        self._port.reset_input_buffer()

    def close(self) -> None:
        if self._port is not None:
            self._port.close()
            self._port = None

    def fileno(self) -> int:
        """The port's file descriptor (for select)."""
        if self._port is None:
            raise LinkError(f"{self.url} is not open")
        return int(self._port.fileno())

    def write(self, data: bytes) -> None:
        if self._port is None:
            raise LinkError(f"{self.url} is not open")
        import serial

        try:
            self._port.write(data)
        except serial.SerialTimeoutException:
            self.dropped += 1  # the port's buffer is full: the frame is lost, as on a busy link
        except Exception as exc:  # OSError on unplug
            raise LinkError(f"{self.url}: write failed: {exc}") from exc

    def read(self) -> bytes:
        if self._port is None:
            raise LinkError(f"{self.url} is not open")
        try:
            n = self._port.in_waiting
            return bytes(self._port.read(n)) if n else b""
        except Exception as exc:  # OSError when the device is unplugged
            raise LinkError(f"{self.url}: read failed: {exc}") from exc


class UdpTransport:
    """One UDP socket connected to the device's address (loopback or a lab network)."""

    def __init__(self, host: str, port: int) -> None:
        self.url = f"udp://{host}:{port}"
        self.addr = (host, port)
        self._sock: socket.socket | None = None

    def open(self) -> None:
        try:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.connect(self.addr)
            s.setblocking(False)
        except OSError as exc:
            raise LinkError(f"cannot open {self.url}: {exc}") from exc
        self._sock = s

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def fileno(self) -> int:
        """The socket's file descriptor (for select)."""
        if self._sock is None:
            raise LinkError(f"{self.url} is not open")
        return self._sock.fileno()

    def write(self, data: bytes) -> None:
        if self._sock is None:
            raise LinkError(f"{self.url} is not open")
        try:
            self._sock.send(data)
        except (BlockingIOError, ConnectionRefusedError):
            pass  # a full buffer or nobody listening yet: the frame is lost, as on a real network
        except OSError as exc:
            raise LinkError(f"{self.url}: send failed: {exc}") from exc

    def read(self) -> bytes:
        if self._sock is None:
            raise LinkError(f"{self.url} is not open")
        out = bytearray()
        while True:
            try:
                out += self._sock.recv(2048)
            except (BlockingIOError, ConnectionRefusedError):
                return bytes(out)
            except OSError as exc:
                raise LinkError(f"{self.url}: receive failed: {exc}") from exc


def open_url(url: str) -> SerialTransport | UdpTransport:
    """A (not yet opened) transport for ``url``."""
    u = parse_url(url)
    if u.scheme == "serial":
        return SerialTransport(u.path, u.baud)
    return UdpTransport(u.path, u.port)
