"""The firmware core on the lock-step paddle, driven by the host's own FramedDevice: watchdog,
fault latch and re-arm, local mode's wall, the echo round trip, stable stiffness vs delay."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hule_viz.device import frames as fr
from hule_viz.device.lesson import CABLE_DELAY_LESSON, run_cable_delay_lesson
from hule_viz.device.lockstep import LockstepDevice
from hule_viz.device.remote import FramedDevice
from hule_viz.device.stability import DelayPoint, closed_form_k


def opened(**kw: float) -> tuple[LockstepDevice, FramedDevice]:
    sim = LockstepDevice(**kw)  # type: ignore[arg-type]
    dev = FramedDevice(sim, clock=sim.clock, wait=sim.idle_wait)
    dev.open()
    sim.step(2)
    dev.poll()
    return sim, dev


def test_spec_arrives_and_the_device_is_armed() -> None:
    _sim, dev = opened(max_force=1.5)
    assert dev.spec().max_force == 1.5 and dev.spec().watchdog_s == pytest.approx(2e-3)
    assert dev.read() is not None and dev.read().armed  # type: ignore[union-attr]


@pytest.mark.parametrize("delay", [0, 3])
def test_echo_gives_the_round_trip(delay: int) -> None:
    sim, dev = opened(delay_up=delay)
    dev.rtt.clear()
    for _ in range(200):
        dev.command(0.0)
        sim.step()
        dev.poll()
    # sent after tick k, taken in at tick k + 1, reported delay periods later
    assert len(dev.rtt) > 150
    assert min(dev.rtt) == pytest.approx((delay + 1) * 1e-3)
    assert max(dev.rtt) == pytest.approx((delay + 1) * 1e-3)


def test_watchdog_cuts_within_3_ms_of_the_last_frame() -> None:
    sim, dev = opened(push=0.0)
    for _ in range(20):
        dev.command(0.05)  # below contact_force: a cut, not a fault
        sim.step()
    assert sim.f == pytest.approx(0.05)
    t_last = sim.clock()  # the last frame is taken in at the next tick, t_last + 1 ms
    cut_at = None
    for _ in range(10):
        sim.step()
        if sim.f == 0.0:
            cut_at = sim.clock()
            break
    assert cut_at is not None
    assert cut_at - t_last <= 3e-3 + 1e-9
    sim.step()
    st = dev.read()
    assert st is not None and st.cut and st.fault == 0
    # frames again: force again (no fault latched below the contact force), ramped
    got = []
    for _ in range(12):
        dev.command(0.05)
        sim.step()
        got.append(sim.f)
    assert 0.0 < got[1] < 0.05 and got == sorted(got)
    assert got[-1] == pytest.approx(0.05)


def test_disconnect_in_contact_latches_a_fault_and_rearm_clears_it() -> None:
    sim, dev = opened()
    for _ in range(20):
        dev.command(-1.0)  # in contact: 1 N
        sim.step()
    sim.link_up = False  # the cable is pulled
    sim.step(3)
    assert sim.f == 0.0  # cut within 3 ms
    sim.step(30)  # still silent after fault_ms (20 ms): latched
    sim.link_up = True
    for _ in range(10):  # the link is back, the host still asks for force: still zero
        dev.command(-1.0)
        sim.step()
        assert sim.f == 0.0
    st = dev.read()
    assert st is not None and st.fault == 1 and not st.armed
    dev.arm()
    for _ in range(12):
        sim.step()
        dev.command(-1.0)
    sim.step()
    assert sim.f == pytest.approx(-1.0)
    st = dev.read()
    assert st is not None and st.fault == 0 and st.armed


def test_a_short_hiccup_in_contact_cuts_but_does_not_latch() -> None:
    sim, dev = opened()
    for _ in range(20):
        dev.command(-1.0)
        sim.step()
    sim.link_up = False
    sim.step(8)  # 8 ms without frames: cut, but shorter than fault_ms
    assert sim.f == 0.0
    sim.link_up = True
    got = []
    for _ in range(15):
        dev.command(-1.0)
        sim.step()
        got.append(sim.f)
    assert got[-1] == pytest.approx(-1.0)  # back, after the firmware's ramp
    assert -1.0 < got[1] < 0.0
    st = dev.read()
    assert st is not None and st.fault == 0 and st.armed


def test_local_mode_renders_the_wall_on_the_device() -> None:
    K, push = 500.0, 0.5
    sim, dev = opened(res=1e-6, delay_up=20, delay_down=20)  # a slow link
    wall = fr.WallPayload(x_e=0.002, k_e=K, b_e=1.0, m_d=0.0, f_max=2.0, normal=1)
    for k in range(1500):
        if k % 10 == 0:
            dev.set_wall(wall)
        if k == 100:  # the wall is up on the device: the hand pushes into it
            sim.paddle.push = push
        sim.step()
        dev.poll()
    # the paddle rests in the wall at x_e + push / K; the firmware's force balances the push
    assert sim.paddle.x == pytest.approx(0.002 + push / K, abs=2e-6)
    assert sim.f == pytest.approx(-push, rel=0.01)
    st = dev.read()
    assert st is not None and st.mode == "local" and st.contact
    assert st.position == pytest.approx(sim.paddle.x, abs=1e-4)  # 20 ms old, at rest
    assert st.force == pytest.approx(-push, rel=0.01)
    assert st.E_c > 0.0  # the damped contact absorbed energy
    # the firmware clamps the stiffness to its own max
    dev.set_wall(fr.WallPayload(0.002, 1e6, 0.0, 0.0, 2.0))
    sim.step(25)
    assert abs(sim.f) <= 2.0


def test_stable_stiffness_follows_the_closed_form_against_delay() -> None:
    lesson = run_cable_delay_lesson(rel_tol=0.02)
    assert lesson["differs"] == []
    rows = [DelayPoint(**{k: v for k, v in r.items() if k != "ratio"})
            for r in lesson["shows"]["rows"]]  # fmt: skip
    for r in rows:
        assert r.k_closed_form == pytest.approx(closed_form_k(1.0, 0.0, 1e-3, r.d))
        assert r.ratio == pytest.approx(1.0, abs=0.10), r
    hand = [r.k_measured for r in rows if r.mode == "hand"]
    assert hand == sorted(hand, reverse=True)
    local = next(r for r in rows if r.mode == "local")
    assert local.k_measured > 5 * hand[-1]  # local mode recovers the d = 0 bound
    # the lesson's answer quotes these numbers
    answer = CABLE_DELAY_LESSON["answer"]
    assert f"about {round(hand[0], -1):.0f} N/m at 0 ms" in answer
    assert f"about {round(hand[-1], -1):.0f} N/m at 4 ms" in answer
    assert "within 1 %" in answer and max(abs(r.ratio - 1) for r in rows) < 0.01 + 0.02
    assert f"= {local.k_closed_form:.0f} N/m back" in answer
    # docs/device_port.md's table is this one
    doc = (Path(__file__).resolve().parent.parent / "docs" / "device_port.md").read_text()
    table = re.findall(r"^\| (hand|local) +\| (\d+) +\| (\d) \| (\d+) +\| (\d+) +\|$", doc, re.M)
    assert len(table) == len(rows)
    for (mode, delay, d, k, k_cf), r in zip(table, rows, strict=True):
        assert (mode, float(delay), int(d)) == (r.mode, r.delay_ms, r.d)
        assert float(k) == pytest.approx(r.k_measured, rel=0.02)
        assert float(k_cf) == pytest.approx(r.k_closed_form, abs=0.5)
