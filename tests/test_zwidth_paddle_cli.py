"""``hule-viz zwidth --model paddle``: the plant acts on the paddle's trial or is refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hule_viz.analysis import paddle
from hule_viz.cli import main

T = 1e-3


def _sweep(capsys: pytest.CaptureFixture[str], *extra: str) -> dict:
    argv = ["zwidth", "--model", "paddle", "--element", "damping", "--checks", "0", "--json"]
    code = main([*argv, *extra])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out
    return out


@pytest.mark.parametrize("d", [0, 1, 2])
def test_the_stability_boundary_follows_the_delay(
    d: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """k_max_stable within 5 % of (b + B) / (T (1/2 + d)), through the command line."""
    B = 1.0
    r = _sweep(capsys, "--values", str(B), "--plant-set", f"delay={d}", "--cache-dir",
               str(tmp_path))  # fmt: skip
    b = paddle.paddle_params().b
    closed = paddle.k_stability(b, B, T, d)
    (p,) = r["points"]
    assert p["k_stability"] == pytest.approx(closed)
    assert p["k_max_stable"] == pytest.approx(closed, rel=0.05), p
    lo, hi = p["k_max_stable_bracket"]
    assert lo <= closed * 1.05 and hi >= closed * 0.95 and hi / lo <= 1.02 + 1e-9
    assert r["settings"]["session"]["delay"] == d


def test_the_echo_holds_only_what_the_paddle_trial_uses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    r = _sweep(capsys, "--values", "1", "--plant-set", "delay=1", "--cache-dir", str(tmp_path))
    assert set(r["settings"]["session"]) <= {
        "model", "plant", "plant_set", "delay", "counts_per_rev",
    }  # fmt: skip
    assert r["settings"]["session"]["plant_set"] == {"delay": 1}


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["--plant-set", "k_cuff=3000"], "k_cuff"),
        (["--plant-set", "fs_noise=0.1"], "fs_noise"),
        (["--plant-set", "k_grip=500"], "k_grip"),
        (["--plant", "able"], "plant"),
        (["--kd", "1,1,1,1,1,1"], "K_d"),
        (["--gamma", "3"], "gamma"),
        (["--tf", "3"], "t_f"),
    ],
)
def test_what_the_paddle_has_no_part_for_is_refused(
    argv: list[str], name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["zwidth", "--model", "paddle", "--element", "damping", "--values", "1",
                 "--json", *argv])  # fmt: skip
    err = json.loads(capsys.readouterr().out)["error"]
    assert code == 2 and name in err, err


def test_a_field_that_acts_changes_the_trial() -> None:
    """The drive lag of --plant-set tau_a reaches the paddle's push experiment."""
    from hule_viz.analysis.paddle.wall_trial import paddle_wall_trial
    from hule_viz.config import SessionConfig
    from hule_viz.plant_config import make_plant_config

    def sigma(plant: dict) -> float:
        cfg = SessionConfig(
            model="paddle", scenario="wall", plant=make_plant_config("ideal", plant)
        )
        cfg.env.k_e, cfg.env.b_e, cfg.env.element = 2500.0, 1.0, "damping"
        return paddle_wall_trial(cfg, need=frozenset(("stable",)), push_s=0.5)["sigma"]

    assert sigma({"tau_a": 5e-4}) > sigma({}) + 1.0
