"""``hule-viz zwidth --elements a,b``: several elements in one sweep, each its own cached sweep."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hule_viz.cli import main


def test_bad_elements_exit_2_naming_the_flag(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["zwidth", "--model", "paddle", "--elements", "damping,bogus", "--json"]) == 2
    err = json.loads(capsys.readouterr().out)["error"]
    assert "elements" in err and "bogus" in err and "damping, mass, tdpa" in err


def test_elements_sweep_is_each_elements_own_sweep(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    common = ["--model", "paddle", "--values", "1", "--checks", "0", "--cache-dir", str(tmp_path)]
    assert main(["zwidth", "--elements", "damping,mass", *common, "--json"]) == 0
    both = json.loads(capsys.readouterr().out)["results"]
    assert set(both) == {"damping", "mass"}
    # the same sweep of one element alone is read from the cache the joint sweep wrote
    assert main(["zwidth", "--element", "damping", *common, "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert alone["points"] == both["damping"]["points"]
    assert alone["cache"] == "hit"
