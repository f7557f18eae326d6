"""The command line: JSON output, clear errors for bad input (exit 2, parameter named)."""

from __future__ import annotations

import json

import pytest

from hule_viz.cli import main


def test_run_json(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", "--scenario", "wall", "--controller", "impedance", "--ke", "1000",
                 "--element", "mass", "--md", "0.14", "--duration", "0.5", "--json"])  # fmt: skip
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("passive", "E_c_min", "f_max", "rms", "sim_time_s", "wall_time_s",
                "realtime_factor", "diverged"):  # fmt: skip
        assert key in out
    assert out["diverged"] is False
    assert out["sim_time_s"] == pytest.approx(0.5, abs=2e-3)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", "--ke", "-5"], "k_e"),
        (["run", "--md", "nan"], "m_d"),
        (["run", "--tf", "0"], "t_f"),
        (["run", "--kd", "1,2,3"], "K_d"),
        (["run", "--controller", "pid"], "controller"),
        (["run", "--duration", "-1"], "duration"),
    ],
)
def test_bad_input_exits_2_naming_the_parameter(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert "Traceback" not in err


def test_argparse_rejects_non_numbers(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", "--ke", "stiff"])
    assert info.value.code == 2
    assert "--ke" in capsys.readouterr().err
