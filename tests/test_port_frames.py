"""Device port frames: CRC, COBS, the host's decoder and the firmware's receiver on garbage."""

from __future__ import annotations

import random

import pytest

from hule_viz.device import frames as fr
from hule_viz.device.lockstep import LockstepDevice, library


def test_crc_matches_the_check_value_and_the_firmware() -> None:
    assert fr.crc16(b"123456789") == 0x29B1  # CRC-16/CCITT-FALSE check value
    lib = library()
    rng = random.Random(3)
    for n in (0, 1, 38, 100):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert lib.hk_crc16(data, n) == fr.crc16(data)


@pytest.mark.parametrize("n", [0, 1, 40, 253, 254, 255, 600])
def test_cobs_round_trip(n: int) -> None:
    rng = random.Random(n)
    for data in (bytes(n), bytes(rng.randrange(256) for _ in range(n))):
        enc = fr.cobs_encode(data)
        assert 0 not in enc
        assert fr.cobs_decode(enc) == data


def test_frame_has_fixed_size_and_rejects_corruption() -> None:
    w = fr.encode_frame(fr.T_FORCE, 7, 3, fr.force_payload(1.25))
    assert len(w) == fr.WIRE and w[-1] == 0 and 0 not in w[:-1]
    f = fr.parse_frame(w[:-1])
    assert (f.type, f.seq, f.echo) == (fr.T_FORCE, 7, 3)
    bad = bytearray(w[:-1])
    bad[10] ^= 0x40
    with pytest.raises(fr.FrameError):
        fr.parse_frame(bytes(bad))


def test_host_decoder_survives_garbage_and_resyncs() -> None:
    rng = random.Random(1)
    frames = [fr.encode_frame(fr.T_FORCE, k, k, fr.force_payload(0.01 * k)) for k in range(200)]
    stream = bytearray()
    for w in frames:
        if rng.random() < 0.5:  # garbage, sometimes with delimiters inside, before the frame
            stream += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 120)))
        stream += w
    stream += b"\x01\x02\x03"  # a torn frame at the end
    dec = fr.FrameDecoder()
    got = []
    for i in range(0, len(stream), 17):  # arbitrary chunking
        got += dec.feed(bytes(stream[i : i + 17]))
    assert [f.seq for f in got] == list(range(200))  # every frame, in order, none invented
    assert dec.bad > 0


def test_firmware_receiver_survives_garbage() -> None:
    dev = LockstepDevice(ramp_ticks=1)  # no ramp: each frame's force shows at once
    dev.open()
    rng = random.Random(2)
    dev.write(fr.encode_frame(fr.T_ARM, 1, 0))
    dev.step()
    for k in range(50):
        dev.write(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 90))))
        dev.write(fr.encode_frame(fr.T_FORCE, 2 + k, 0, fr.force_payload(0.5)))
        dev.step()
        assert dev.f == pytest.approx(0.5)  # the frame after the garbage was taken in
    dec = fr.FrameDecoder()
    states = [fr.StatePayload.unpack(f.payload) for f in dec.feed(dev.read())
              if f.type == fr.T_STATE]  # fmt: skip
    assert states[-1].n_bad >= 50
    assert states[-1].mode == 1
