"""The table "What `able` shows at the paper's numbers" of docs/device.md keeps its word.

The table is read from the page itself, so a cell that is edited without running it, or a plant
change that moves a verdict, fails here. Each able cell is one wall run (t_f = 5 s, the paper's
gains) to the scenario's end; the ideal column is checked at 2500 N/m (the Fig. 4b-c rows).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hule_viz.config import SessionConfig, apply_params
from hule_viz.presets import build_session

DOC = Path(__file__).resolve().parents[1] / "docs" / "device.md"
_ROW = re.compile(
    r"^\| (none|b_e = [\d.]+ Ns/m|m_d = [\d.]+ kg), ([\d /]+) N/m[^|]*\|([^|]+)\|([^|]+)\|$"
)


def _table() -> list[tuple[dict[str, object], float, str, str]]:
    """(wall params, k_e [N/m], ideal verdict, able verdict) for every cell of the table."""
    text = DOC.read_text(encoding="utf-8")
    section = text.split("## What `able` shows at the paper's numbers", 1)[1].split("\n## ", 1)[0]
    cells = []
    for line in section.splitlines():
        m = _ROW.match(line.strip())
        if not m:
            continue
        element, ks, ideal, able = m.groups()
        if element == "none":
            wall: dict[str, object] = {"element": "none"}
        elif element.startswith("b_e"):
            wall = {"element": "damping", "b_e": float(element.split()[2])}
        else:
            wall = {"element": "mass", "m_d": float(element.split()[2])}
        k_list = [float(k) for k in ks.split("/")]
        able_v = [_verdict(v) for v in able.split("/")]
        if len(able_v) == 1:
            able_v *= len(k_list)
        assert len(able_v) == len(k_list), line
        for k, v in zip(k_list, able_v, strict=True):
            cells.append((wall, k, _verdict(ideal), v))
    return cells


def _verdict(cell: str) -> str:
    words = cell.strip().lower()
    for v in ("active, cut", "cut", "passive"):
        if words.startswith(v):
            return v
    raise AssertionError(f"unknown verdict {cell!r} in docs/device.md")


CELLS = _table()


def _run(profile: str, wall: dict[str, object], k_e: float) -> str:
    cfg = apply_params(
        SessionConfig(), {"scenario": "wall", "t_f": 5.0, "k_e": k_e, "plant": profile, **wall}
    )
    s = build_session(cfg)
    out = s.run()
    assert not out["diverged"], out["diverge_reason"]
    if out["safety_cut"] is not None:
        return "cut" if out["passive_measured"] else "active, cut"
    ok = out["passive_measured"] and out["passive"] and out["stable"]
    return "passive" if ok else "not passive"


def test_the_table_was_read() -> None:
    assert len(CELLS) >= 12
    assert {c[3] for c in CELLS} == {"passive", "cut", "active, cut"}


@pytest.mark.parametrize(
    ("wall", "k_e", "want"),
    [(w, k, a) for w, k, _, a in CELLS],
    ids=[f"able-{w['element']}-{k:g}" for w, k, _, _ in CELLS],
)
def test_able_cells(wall: dict[str, object], k_e: float, want: str) -> None:
    assert _run("able", wall, k_e) == want


@pytest.mark.parametrize(
    ("wall", "k_e", "want"),
    [(w, k, i) for w, k, i, _ in CELLS if k == 2500.0],
    ids=[f"ideal-{w['element']}-{k:g}" for w, k, _, _ in CELLS if k == 2500.0],
)
def test_ideal_cells_at_the_papers_stiffness(
    wall: dict[str, object], k_e: float, want: str
) -> None:
    assert _run("ideal", wall, k_e) == want
