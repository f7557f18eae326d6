"""The device's safety layer (hule_viz.sim.safety; docs/device.md, "Safety layer")."""

from __future__ import annotations

import numpy as np

from hule_viz.config import SessionConfig, apply_params
from hule_viz.presets import build_session, preset_session
from hule_viz.sim.safety import SPEED_WINDOW, SafetyLayer

T = 1e-3
COLS = (0, 1, 3)  # force, torques (2), encoders (2)


def _rows(f: float, tau: tuple[float, float], q: np.ndarray) -> np.ndarray:
    rows = np.zeros((len(q), 5))
    rows[:, 0] = f
    rows[:, 1:3] = tau
    rows[:, 3:5] = q
    return rows


def _layer(t_sat: float = 0.005) -> SafetyLayer:
    return SafetyLayer(f_cut=60.0, qd_cut=10.0, t_sat_cut=t_sat, T=T, tau_max=np.array([5, 5.0]))


def test_force_limit_trips_on_the_row_that_passes_it() -> None:
    s = _layer()
    rows = _rows(10.0, (0.0, 0.0), np.zeros((20, 2)))
    rows[12, 0] = 60.5
    hit = s.check(rows, *COLS)
    assert hit is not None and hit[0] == 12 and hit[1].startswith("|f_c| 60.5 N > 60 N")
    assert s.check(_rows(60.0, (0.0, 0.0), np.zeros((5, 2))), *COLS) is None  # at the limit


def test_speed_is_the_mean_over_the_window_so_ringing_does_not_trip() -> None:
    m = round(SPEED_WINDOW / T)
    k = np.arange(200)
    ring = np.stack([0.02 * np.sin(2 * np.pi * 125 * k * T), np.zeros(200)], axis=1)
    assert np.abs(np.diff(ring[:, 0])).max() / T > 10.0  # > 10 rad/s from reading to reading
    assert _layer().check(_rows(0.0, (0.0, 0.0), ring), *COLS) is None
    ramp = np.stack([np.zeros(200), 0.011 * k], axis=1)  # 11 rad/s on joint 2
    s = _layer()
    hit = s.check(_rows(0.0, (0.0, 0.0), ramp), *COLS)
    assert hit is not None and hit[0] == m and "11.00 rad/s > 10 rad/s" in hit[1]


def test_saturation_counts_consecutive_periods_and_carries_across_calls() -> None:
    s = _layer(t_sat=0.005)
    q = np.zeros((3, 2))
    assert s.check(_rows(0.0, (5.0, 0.0), q), *COLS) is None  # 3 periods at the limit
    assert s.check(_rows(0.0, (4.0, 0.0), q[:1]), *COLS) is None  # a break resets the count
    assert s.check(_rows(0.0, (-5.0, 1.0), q), *COLS) is None
    hit = s.check(_rows(0.0, (-5.0, 1.0), q), *COLS)
    assert hit is not None and hit[0] == 1 and "torque limit for 5 ms" in hit[1]
    s.reset()
    assert s.check(_rows(0.0, (5.0, 0.0), q), *COLS) is None


def test_measured_energy_goes_negative_within_a_tenth_of_a_second_then_the_cut() -> None:
    s = preset_session("unstable_wall")
    r = s.run()
    tr = s.trace
    t, E = tr["t"][: s.cut_row], tr["E_meas"][: s.cut_row]
    t0 = float(t[tr["delta"][: s.cut_row] > 0.0][0])
    first = float(t[-r["eps_meas"] > E][0])
    assert first - t0 < 0.1 < r["safety_cut"]["t"] - t0


def test_a_ringing_transmission_is_not_cut_for_speed() -> None:
    """docs/device.md: with MFAI's gains a motor of able rings at the start of the square path,
    more than 10 rad/s from one reading to the next, less than 5 rad/s over 10 ms."""
    cfg = apply_params(
        SessionConfig(),
        {"scenario": "square", "t_f": 2.0, "k_e": 1000.0, "element": "mass", "m_d": 0.14,
         "plant": "able", "controller": "mfai", "plant_set": {"t_sat_cut": 10.0}},
    )  # fmt: skip
    s = build_session(cfg)
    s.run(0.3)
    q = s.trace["q"]
    assert (np.abs(np.diff(q, axis=0)) / T).max() > 10.0
    m = round(SPEED_WINDOW / T)
    assert (np.abs(q[m:] - q[:-m]) / (m * T)).max() < 5.0
    assert s.safety_cut is None or "rad/s" not in s.safety_cut["reason"]


def _run_json(argv: list[str], capsys: object) -> dict:
    import json

    from hule_viz.cli import main

    assert main(argv) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])  # type: ignore[attr-defined]


def test_the_issues_command_on_able_and_ideal(capsys: object) -> None:
    """`hule-viz run --scenario wall --tf 5 --ke 2500 --element none --plant able --json`:
    E_meas_min < 0, no divergence, a safety cut with its reason; on ideal passive on both."""
    argv = ["run", "--scenario", "wall", "--tf", "5", "--ke", "2500", "--element", "none",
            "--json"]  # fmt: skip
    able = _run_json([*argv, "--plant", "able"], capsys)
    assert able["E_meas_min"] < 0.0 and not able["passive_measured"]
    assert able["diverged"] is False
    assert able["safety_cut"]["reason"] and able["safety_cut"]["t"] > 3.2
    # the README's Fig. 4b row quotes this run
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    row = next(line for line in readme.splitlines() if line.startswith("| Fig. 4b"))
    m = re.search(r"falls to (-[\d.]+) J.*cuts the drives ([\d.]+) s after the touch", row)
    assert m, row
    assert round(able["E_meas_min"], 2) == float(m.group(1))
    touch = 3.238  # the hand reaches the wall (the same path on both plants)
    assert round(able["safety_cut"]["t"] - touch, 2) == float(m.group(2))
    ideal = _run_json([*argv, "--plant", "ideal"], capsys)
    assert ideal["passive"] and ideal["passive_measured"] and ideal["safety_cut"] is None
    assert ideal["E_meas_end"] > 0.0 and ideal["E_c_end"] > 0.0
