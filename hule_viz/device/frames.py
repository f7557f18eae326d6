"""The device port's fixed-size binary frames: CRC-16, COBS framing, pack and parse.

One frame is 40 bytes before framing, little-endian (the same layout as
``firmware/hapkit/hk_core.h``)::

    magic u8 (0xA5) | type u8 | seq u16 | echo u16 | payload 32 bytes | crc16 u16

``crc16`` is CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF) over the 38 bytes before
it. On the wire a frame is COBS-encoded (41 bytes) and ends with one 0x00 delimiter (42 bytes), so
a receiver that meets garbage resynchronises at the next 0x00. ``seq`` counts the sender's frames;
``echo`` is the last ``seq`` the sender received from the other side, which gives the round trip.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

__all__ = [
    "FLAG_ARMED",
    "FLAG_CLAMP",
    "FLAG_CONTACT",
    "FLAG_CUT",
    "FLAG_FAULT",
    "MAGIC",
    "PAYLOAD",
    "RAW",
    "T_ARM",
    "T_FORCE",
    "T_HELLO",
    "T_IDLE",
    "T_SPEC",
    "T_STATE",
    "T_WALL",
    "WIRE",
    "Frame",
    "FrameDecoder",
    "FrameError",
    "SpecPayload",
    "StatePayload",
    "WallPayload",
    "cobs_decode",
    "cobs_encode",
    "crc16",
    "encode_frame",
    "force_payload",
    "parse_frame",
]

MAGIC = 0xA5
PAYLOAD = 32
RAW = 40
WIRE = 42
BODY = WIRE - 1
"""COBS body of a frame [bytes]: fixed, since the frame is shorter than 254 bytes."""

T_FORCE, T_WALL, T_ARM, T_HELLO, T_IDLE = 0x01, 0x02, 0x03, 0x04, 0x05
T_STATE, T_SPEC = 0x81, 0x82

FLAG_CUT, FLAG_FAULT, FLAG_CONTACT, FLAG_CLAMP, FLAG_ARMED = 0x01, 0x02, 0x04, 0x08, 0x10

_HEADER = struct.Struct("<BBHH")
_STATE = struct.Struct("<IffffHBBHBHHB")
_SPEC = struct.Struct("<fffffffHBB")
_WALL = struct.Struct("<fffffbB10x")
_FORCE = struct.Struct("<f28x")


class FrameError(ValueError):
    """A byte string that is not a valid frame (length, magic or CRC)."""


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (0x29B1 for b"123456789")."""
    crc = 0xFFFF
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _TABLE[(crc >> 8) ^ b]
    return crc


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: ``data`` with no 0x00 left (delimiter not added)."""
    out = bytearray()
    for block in data.split(b"\x00"):
        while len(block) >= 254:
            out.append(0xFF)
            out += block[:254]
            block = block[254:]
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of :func:`cobs_encode`. Raises :class:`FrameError` on a malformed block."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        end = i + code
        if code == 0 or end > n:
            raise FrameError(f"COBS block at byte {i} runs past the end")
        block = data[i + 1 : end]
        if 0 in block:
            raise FrameError(f"COBS block at byte {i} holds a 0x00")
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


@dataclass(frozen=True, slots=True)
class Frame:
    """One decoded frame."""

    type: int
    seq: int
    echo: int
    payload: bytes


def encode_frame(type_: int, seq: int, echo: int, payload: bytes = b"") -> bytes:
    """The wire bytes of one frame (COBS + 0x00); ``payload`` is zero-padded to 32 bytes."""
    if len(payload) > PAYLOAD:
        raise FrameError(f"payload of {len(payload)} bytes; at most {PAYLOAD}")
    raw = _HEADER.pack(MAGIC, type_, seq & 0xFFFF, echo & 0xFFFF) + payload.ljust(PAYLOAD, b"\0")
    raw += struct.pack("<H", crc16(raw))
    return cobs_encode(raw) + b"\x00"


def parse_frame(body: bytes) -> Frame:
    """A frame from its COBS body (delimiter removed). Raises :class:`FrameError`."""
    raw = cobs_decode(body)
    if len(raw) != RAW:
        raise FrameError(f"frame of {len(raw)} bytes; expected {RAW}")
    magic, type_, seq, echo = _HEADER.unpack_from(raw)
    if magic != MAGIC:
        raise FrameError(f"magic 0x{magic:02X}; expected 0x{MAGIC:02X}")
    (crc,) = struct.unpack_from("<H", raw, RAW - 2)
    if crc != crc16(raw[: RAW - 2]):
        raise FrameError("CRC mismatch")
    return Frame(type_, seq, echo, raw[6 : 6 + PAYLOAD])


class FrameDecoder:
    """Byte stream -> frames. Bad frames are counted and skipped; garbage resyncs at 0x00.

    Frames have a fixed size, so when garbage runs into a frame with no delimiter between them
    the last 41 bytes before the delimiter are still tried: no good frame is lost to garbage.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.bad = 0
        """Frames dropped (bad length, magic, CRC, or longer than a frame)."""
        self.good = 0

    def feed(self, data: bytes) -> list[Frame]:
        """Frames completed by ``data``, in order."""
        out: list[Frame] = []
        self._buf += data
        while True:
            i = self._buf.find(0)
            if i < 0:
                if len(self._buf) > 4 * WIRE:  # no delimiter for too long: keep the tail
                    del self._buf[: len(self._buf) - BODY]
                    self.bad += 1
                return out
            body = bytes(self._buf[:i])
            del self._buf[: i + 1]
            if not body:
                continue
            if len(body) > BODY:  # garbage before a frame with no delimiter: keep the tail
                self.bad += 1
                body = body[-BODY:]
            try:
                out.append(parse_frame(body))
                self.good += 1
            except FrameError:
                self.bad += 1


@dataclass(frozen=True, slots=True)
class StatePayload:
    """The device's state frame payload (units SI, device time [us])."""

    t_us: int
    x: float
    v: float
    f: float
    E_c: float
    flags: int
    mode: int
    fault: int
    rx_age_ticks: int
    buttons: int
    n_bad: int
    T_us: int
    local_watchdog_ms: int

    @classmethod
    def unpack(cls, payload: bytes) -> StatePayload:
        return cls(*_STATE.unpack(payload))

    def pack(self) -> bytes:
        return _STATE.pack(
            self.t_us, self.x, self.v, self.f, self.E_c, self.flags, self.mode, self.fault,
            self.rx_age_ticks, self.buttons, self.n_bad, self.T_us, self.local_watchdog_ms,
        )  # fmt: skip


@dataclass(frozen=True, slots=True)
class SpecPayload:
    """The device's spec frame payload."""

    max_force: float
    max_stiffness: float
    max_damping: float
    max_mass: float
    ws_min: float
    ws_max: float
    resolution: float
    watchdog_us: int
    dof: int
    version: int

    @classmethod
    def unpack(cls, payload: bytes) -> SpecPayload:
        return cls(*_SPEC.unpack(payload))

    def pack(self) -> bytes:
        return _SPEC.pack(
            self.max_force, self.max_stiffness, self.max_damping, self.max_mass, self.ws_min,
            self.ws_max, self.resolution, self.watchdog_us, self.dof, self.version,
        )  # fmt: skip


@dataclass(frozen=True, slots=True)
class WallPayload:
    """Local mode: the wall the firmware renders at 1 kHz.

    x_e [m], k_e [N/m], b_e [N s/m], m_d [kg], f_max [N], normal +1 (the wall fills x > x_e) or
    -1, telemetry_div: a state frame every that many device ticks.
    """

    x_e: float
    k_e: float
    b_e: float
    m_d: float
    f_max: float
    normal: int = 1
    telemetry_div: int = 10

    def pack(self) -> bytes:
        vals = (self.x_e, self.k_e, self.b_e, self.m_d, self.f_max)
        if not all(math.isfinite(v) for v in vals):
            raise FrameError(f"wall parameters must be finite, got {vals}")
        div = max(1, min(255, self.telemetry_div))
        return _WALL.pack(*vals, 1 if self.normal >= 0 else -1, div)


def force_payload(force: float) -> bytes:
    """Hand mode: the force [N] to hold from the device's next tick."""
    return _FORCE.pack(float(force))
