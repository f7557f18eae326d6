"""``hule-viz zwidth --energy port|measured``: which energy the passivity criterion judges."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hule_viz.analysis.zwidth import ZwidthSettings, params_key
from hule_viz.analysis.zwidth.trial import passive_verdict
from hule_viz.cli import main
from hule_viz.errors import ParamError

PORT = ZwidthSettings()
MEASURED = ZwidthSettings(energy="measured")


def test_the_criterion_takes_the_chosen_energy_and_fails_on_a_safety_cut() -> None:
    v = {"passive": True, "passive_measured": False, "safety_cut": None}
    assert passive_verdict(PORT, v) is True
    assert passive_verdict(MEASURED, v) is False
    cut = {"passive": True, "passive_measured": True, "safety_cut": {"t": 3.3, "reason": "x"}}
    assert passive_verdict(PORT, cut) is False and passive_verdict(MEASURED, cut) is False
    with pytest.raises(ParamError, match="energy"):
        passive_verdict(MEASURED, {"passive": True, "safety_cut": None})


def test_the_energy_is_checked_and_keys_the_cache() -> None:
    with pytest.raises(ParamError, match="energy"):
        ZwidthSettings(energy="kinetic").validate()
    assert params_key(PORT, "mass", [0.0]) != params_key(MEASURED, "mass", [0.0])


def test_the_command_echoes_the_energy_and_judges_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["zwidth", "--model", "paddle", "--element", "damping", "--values", "1", "--checks",
            "0", "--cache-dir", str(tmp_path), "--json"]  # fmt: skip
    out = {}
    for energy in ("port", "measured"):
        assert main([*argv, "--energy", energy]) == 0
        out[energy] = json.loads(capsys.readouterr().out)
        assert out[energy]["settings"]["energy"] == energy and out[energy]["cache"] == "miss"
    # the paddle's encoder reads the true position (delay 0): both energies give one boundary
    kp, km = (out[e]["points"][0]["k_max"] for e in ("port", "measured"))
    assert km == pytest.approx(kp, rel=0.05)
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--energy", "heat"])
    assert exc.value.code == 2 and "--energy" in capsys.readouterr().err
