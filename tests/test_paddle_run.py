"""``hule-viz run --model paddle --scenario wall``: the paddle's wall trial (bounce and push)."""

from __future__ import annotations

import json

import pytest

from hule_viz.cli import main


def _run(capsys: pytest.CaptureFixture[str], k_e: float, *extra: str) -> dict:
    argv = ["run", "--model", "paddle", "--scenario", "wall", "--element", "damping", "--be", "1",
            "--ke", f"{k_e:g}", "--json", *extra]  # fmt: skip
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("d", [0, 1])
def test_the_wall_trial_touches_and_judges_around_the_closed_forms(
    d: int, capsys: pytest.CaptureFixture[str]
) -> None:
    """Passive 10 % below (b_e) / (T (1/2 + d)), not 10 % above; stable 10 % below
    (b + b_e) / (T (1/2 + d)), not 10 % above; the bounce enters the wall."""
    probe = _run(capsys, 100.0, "--delay", str(d))
    cf = probe["closed_forms"]
    assert cf["k_stability"] == pytest.approx(2.0 / (1e-3 * (0.5 + d)))
    low_p, high_p = (_run(capsys, f * cf["k_passivity"], "--delay", str(d)) for f in (0.9, 1.1))
    assert low_p["contact_entries"] >= 1 and low_p["passive"] and not high_p["passive"]
    low_s, high_s = (_run(capsys, f * cf["k_stability"], "--delay", str(d)) for f in (0.9, 1.1))
    assert low_s["stable"] and not high_s["stable"]
    assert float(low_s["sigma"]) < 0.0 < float(high_s["sigma"])  # inf: it left the wall
    assert low_s["delay"] == d and low_s["trial"] == "paddle"


def test_the_table_says_what_ran(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--model", "paddle", "--scenario", "wall", "--element", "damping",
                 "--be", "1", "--ke", "500"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "bounce at 0.1 m/s: passive True" in text and "1 contact entries" in text
    assert "stable True" in text and "closed forms: stability k_e < 4000 N/m" in text


def test_a_plant_field_the_paddle_lacks_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--model", "paddle", "--scenario", "wall", "--plant-set", "k_cuff=2000",
                 "--json"]) == 2  # fmt: skip
    assert "k_cuff" in json.loads(capsys.readouterr().out)["error"]
