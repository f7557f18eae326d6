"""The classroom's parts alone: join codes and lockout, rate limits, names and origins, the
lock of a student's page, the QR code."""

from __future__ import annotations

from typing import Any

import pytest

from hule_viz.errors import ParamError
from hule_viz.server.classroom.hosts import HostPolicy, split_host
from hule_viz.server.classroom.join import CODE_ALPHABET, JoinDesk, JoinRefused, new_join_code
from hule_viz.server.classroom.limits import RateLimiter
from hule_viz.server.classroom.lock import LockableRuntime
from hule_viz.server.classroom.qr import qr_svg, qr_text


def test_join_codes_and_the_lockout_per_address() -> None:
    codes = {new_join_code() for _ in range(50)}
    assert len(codes) > 45 and all(len(c) == 6 and set(c) <= set(CODE_ALPHABET) for c in codes)
    desk = JoinDesk("ABC234", max_wrong=10, lockout_s=60.0)
    desk.check("abc234", "10.0.0.5", now=0.0)  # case and spaces do not matter
    for i in range(9):
        with pytest.raises(JoinRefused) as e:
            desk.check("WRONG1", "10.0.0.9", now=float(i))
        assert e.value.status == 403
    with pytest.raises(JoinRefused) as e:
        desk.check("WRONG1", "10.0.0.9", now=9.0)
    assert e.value.status == 429 and e.value.retry_after == 60.0
    with pytest.raises(JoinRefused):  # the right code too, while locked out
        desk.check("ABC234", "10.0.0.9", now=30.0)
    desk.check("ABC234", "10.0.0.7", now=30.0)  # another address is not locked out
    desk.check("ABC234", "10.0.0.9", now=70.0)  # the lockout ends


def test_rate_limiter_bursts_then_refills() -> None:
    lim = RateLimiter(10.0, 5)
    waits = [lim.hit("k", now=0.0) for _ in range(7)]
    assert waits[:5] == [0.0] * 5 and waits[5] == pytest.approx(0.1) and waits[6] > 0
    assert lim.hit("other", now=0.0) == 0.0  # per key
    assert lim.hit("k", now=1.0) == 0.0  # refilled
    with pytest.raises(ValueError, match="rate"):
        RateLimiter(0.0, 1)


def test_host_policy_names_and_origins() -> None:
    loop = HostPolicy.for_bind("127.0.0.1")
    assert loop.names == frozenset({"localhost", "127.0.0.1", "::1"})
    assert (
        loop.host_ok("127.0.0.1:8000") and loop.host_ok("[::1]:8080") and loop.host_ok("localhost.")
    )
    assert not loop.host_ok("evil.example") and not loop.host_ok(None) and not loop.host_ok("")
    assert loop.origin_ok("http://127.0.0.1:8080") and loop.origin_ok("https://localhost")
    for bad in ("http://evil.example", "null", "file://", "http://127.0.0.1.evil.example", None):
        assert not loop.origin_ok(bad), bad
    lan = HostPolicy.for_bind("192.0.2.7", ("hub.school.example",))
    assert lan.host_ok("192.0.2.7:8000") and lan.host_ok("hub.school.example")
    assert split_host("[FD00::2]:80") == "fd00::2"


class _Rt:
    def __init__(self) -> None:
        self.sent: list[Any] = []
        self.T = 0.001

    def submit_command(self, cmd: Any) -> str:
        self.sent.append(cmd)
        return "future"


def test_a_locked_page_sends_nothing() -> None:
    rt, locked, seen = _Rt(), [False], []
    view = LockableRuntime(rt, lambda: locked[0], seen.append)
    assert view.submit_command("a") == "future" and rt.sent == ["a"] and seen == ["a"]
    assert view.T == 0.001  # everything else is the runtime's
    locked[0] = True
    with pytest.raises(ParamError, match="locked"):
        view.submit_command("b")
    assert rt.sent == ["a"] and seen == ["a"]


def test_qr_code_of_the_join_url() -> None:
    text = qr_text("http://192.0.2.7:8000/join?code=ABC234")
    rows = text.splitlines()
    assert len(rows) > 10 and len({len(r) for r in rows}) == 1
    assert qr_svg("http://192.0.2.7:8000/join?code=ABC234").lstrip().startswith("<svg")
