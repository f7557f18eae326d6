"""The verdicts a Z-width trial reads (``judge``) are those of the full summary."""

from __future__ import annotations

from hule_viz.config import SessionConfig
from hule_viz.session import Session
from hule_viz.verdicts import judge, summarize


def _same(session: Session) -> dict:
    v = judge(session)
    full = summarize(session)
    # the summary has every verdict but the spring peak, which only a Z-width trial keeps
    assert {k: x for k, x in v.items() if k != "E_spring_peak"} == {
        k: full[k] for k in v if k != "E_spring_peak"
    }
    if session.safety_cut is None:  # with a cut: the rows up to it (tests/test_batch.py)
        assert v["E_spring_peak"] == session.wall.E_spring_peak
    return v


def test_judge_is_the_summary_s_verdict_part() -> None:
    cfg = SessionConfig(scenario="wall", t_f=1.0)
    cfg.env.k_e = 40000.0  # stiff enough to chatter within the second
    session = Session(cfg, channels=False)
    assert _same(session)["stability"] == ""  # no rows yet
    session.advance(1500)
    v = _same(session)
    assert v["contact_entries"] >= 1 and v["f_max"] > 0.0
    session.diverged, session.reason = True, "test"
    v = _same(session)
    assert (v["passive"], v["stable"], v["stability"]) == (False, False, "diverged")
