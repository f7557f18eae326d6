"""The numbered examples run as a user runs them, each in its own interpreter, and show what
their docstrings promise."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

TIMEOUT_S = 600
"""Generous cap against a hung example (a server that never stops), not a speed check."""


def _run(name: str, cwd: Path, *args: str) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )
    assert proc.returncode == 0, f"{name} failed ({proc.returncode}):\n{proc.stderr[-3000:]}"
    return proc.stdout


def _check_00(out: str, tmp: Path) -> None:
    assert "controller vdc, scenario wall" in out
    assert re.search(r"ran 4\.00 s of simulated time \(4000 control steps\)", out)
    assert re.search(r"first contact at 1\.\d+ s", out)
    assert re.search(r"passive: (True|False), stable: (True|False)", out)


def _check_01(out: str, tmp: Path) -> None:
    rows = [ln for ln in out.splitlines() if re.match(r"\s+(2500|20000) ", ln)]
    assert len(rows) == 6, out
    assert all(re.search(r" (True|False) +[+-]\d+\.\d{3} ", r) for r in rows), rows
    png = tmp / "wall_energy.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _check_02(out: str, tmp: Path) -> None:
    rows = [ln.split() for ln in out.splitlines() if re.match(r"\s+[\d.]+\s+[01]\s+\d", ln)]
    assert len(rows) == 3, out
    for r in rows:
        formula, eigen = float(r[2]), float(r[3])
        assert abs(eigen / formula - 1.0) < 0.01  # the closed form within 1 % of the eigenvalues
    assert out.count("(decays)") == 3  # below the boundary every contact settles ...
    assert out.count("(grows)") + out.count("left the wall") == 3  # ... above, none does


def _check_03(out: str, tmp: Path) -> None:
    assert (tmp / "wall.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"  # the MCAP magic
    assert "3000 rows x" in out
    assert "'kind': 'set_params'" in out
    assert re.search(r"topics \{[^}]*'/trace': 3000", out)  # read with the mcap library alone
    assert re.search(r"replayed 3000 rows in [\d.]+ s: exact True, max \|error\| 0\b", out)
    m = re.search(r"every 10th row stored: (\d+) KiB, 300 rows stored, replay of all 3000: "
                  r"exact True", out)  # fmt: skip
    full = re.search(r"recorded wall\.mcap \((\d+) KiB\)", out)
    assert m and full and int(m.group(1)) < int(full.group(1)) / 4, out


def _check_04(out: str, tmp: Path) -> None:
    assert re.search(r"API \S+ on http://127\.0\.0\.1:\d+", out)
    assert "now k_e = 5000 N/m, gamma = inf" in out
    assert "k_e = -1 refused: 422 k_e:" in out
    assert "sessions left: 0" in out
    assert out.rstrip().endswith("server stopped")


def _check_05(out: str, tmp: Path) -> None:
    imp = re.search(r"impedance: x-y RMS ([\d.]+) mm, peak \|tau\| ([\d.]+) N m", out)
    sat = re.search(r"saturated: x-y RMS ([\d.]+) mm, peak \|tau\| ([\d.]+) N m, "
                    r"at the limit in (\d+) of (\d+) steps", out)  # fmt: skip
    assert imp and sat, out
    assert float(imp.group(2)) > 8.0 and float(sat.group(2)) <= 8.0  # the clip bites
    assert 0 < int(sat.group(3)) < int(sat.group(4))  # at the limit, but not always
    assert "refused: controller:" in out and "saturated" in out.splitlines()[-1]


def _check_06(out: str, tmp: Path) -> None:
    assert re.search(r"page on http://127\.0\.0\.1:\d+ with the tab 'Energy'", out)
    assert re.search(r"the tab shows: t = 2\.00 s, E_c = [+-][\d.]+ mJ, k_e = 2000 N/m", out)
    assert out.rstrip().endswith("page stopped")


def _check_07(out: str, tmp: Path) -> None:
    rows = [ln.split() for ln in out.splitlines() if re.match(r"\s*[01]\s+[\d.]+\s+[\d.]+\s", ln)]
    assert len(rows) == 4, out
    for r in rows:
        assert abs(float(r[5].rstrip("%"))) <= 5.0  # within the search's 5 % of the formula
        assert float(r[2]) <= float(r[3])  # passive within stable on the paddle
    assert (tmp / "paddle_delay.csv").is_file() and (tmp / "paddle_delay.toml").is_file()


def _check_08(out: str, tmp: Path) -> None:
    rows = re.findall(r"batched True, passive (\w+) / (\w+), stable (\w+) / (\w+)", out)
    assert len(rows) == 4, out
    assert all(r[0] == r[1] and r[2] == r[3] for r in rows)  # the same verdicts
    assert {r[0] for r in rows} == {"True", "False"}  # the trials straddle the boundary
    diff = re.search(r"largest relative difference over every trace value: (\S+)", out)
    assert diff and float(diff.group(1)) <= 1e-9
    assert "an impedance trial runs serially: controller 'impedance'" in out


def _check_09(out: str, tmp: Path) -> None:
    assert "k_e: virtual wall stiffness (eq. 28) [N/m], range [0, 100000]" in out
    assert "plant able, fields changed from the profile {'delay': 1}" in out
    for name in ("k_e", "element", "K_d", "delay"):
        assert re.search(rf"refused \{{'{name}': .*\}}: {name}: ", out), name
    assert re.search(r"k_e 4000 N/m, gamma inf, t = 1\.49\d s", out)


def _check_10(out: str, tmp: Path) -> None:
    assert out.count("kept its word") == 2 and "BROKEN" not in out
    assert "unstable_wall:" in out and "perfect_device:" in out


CHECKS: dict[str, Callable[[str, Path], None]] = {
    "00_run_a_session.py": _check_00,
    "01_wall_energy.py": _check_01,
    "02_zwidth_paddle.py": _check_02,
    "03_record_and_replay.py": _check_03,
    "04_api_client.py": _check_04,
    "05_custom_controller.py": _check_05,
    "06_custom_panel.py": _check_06,
    "07_study_file.py": _check_07,
    "08_batch.py": _check_08,
    "09_parameters.py": _check_09,
    "10_presets.py": _check_10,
}
"""Example -> the check of its output (stdout, and the folder handed to it)."""


def test_every_example_is_checked() -> None:
    found = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert found == sorted(CHECKS), f"examples without a check (or checks without one): {found}"
    assert len(found) >= 10
    listed = (EXAMPLES / "README.md").read_text()
    assert all(f"`{name}`" in listed for name in found), "examples/README.md misses one"
    for name in found:
        text = (EXAMPLES / name).read_text()
        assert text.startswith('"""') and "What it teaches" in text, f"{name}: no docstring"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CHECKS))
def test_example_runs_and_shows_what_it_says(name: str, tmp_path: Path) -> None:
    out = _run(name, tmp_path, str(tmp_path))
    CHECKS[name](out, tmp_path)
