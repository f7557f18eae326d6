"""Replay the committed recordings under tests/data and check their traces match.

The recordings were made with this code and model; when the physics or a controller changes on
purpose, make them again with ``python tests/test_replay.py --regenerate`` and commit them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import pytest

from hule_viz.cli import main as cli_main
from hule_viz.config import SessionConfig
from hule_viz.recording import Recorder, load, record_run, replay

DATA = Path(__file__).parent / "data"
FIXTURES = ("stable_contact", "unstable_wall", "square_path")
DECIMATE = 10  # every 10th row stored (all rows hashed): keeps each file well under 1 MB
REGENERATE = "python tests/test_replay.py --regenerate"


def _path(name: str) -> Path:
    return DATA / f"{name}.hulerec"


@pytest.mark.parametrize("name", FIXTURES)
def test_committed_recording_replays_exactly(name: str) -> None:
    path = _path(name)
    assert path.stat().st_size < 1_000_000
    res = replay(path)
    hint = f"{res.messages}; if the change is intended: {REGENERATE}"
    assert res.rows == res.rows_expected, hint
    assert res.passed, f"max |err| {res.max_abs_err:g} in {res.worst_column}: {hint}"
    if res.same_versions and res.model_hash_matches:
        assert res.exact, f"same machine and versions must replay bit-for-bit: {hint}"


def test_stable_contact_is_stable_and_the_unstable_wall_is_not() -> None:
    stable, unstable = replay(_path("stable_contact")), replay(_path("unstable_wall"))
    assert stable.summary["stable"] is True and stable.summary["passive"] is True
    assert unstable.summary["stable"] is False


def test_square_path_was_recorded_from_the_live_loop_with_commands() -> None:
    rec = load(_path("square_path"))
    assert rec.header["driver"] == "runtime"
    assert rec.header["config"]["scenario"] == "square"
    kinds = {e["kind"] for e in rec.events}
    assert {"set_params", "set_hand_target"} <= kinds


def test_cli_replay_check_passes(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["replay", str(_path("stable_contact")), "--check", "--json"]) == 0
    out = capsys.readouterr().out
    assert '"passed": true' in out


# ---------------------------------------------------------------------------- making them
def _cfg(**kw: object) -> SessionConfig:
    cfg = SessionConfig(controller="impedance", t_f=1.0)
    for key, value in kw.items():
        if key in ("k_e", "element", "b_e", "m_d"):
            setattr(cfg.env, key, value)
        else:
            setattr(cfg, key, value)
    return cfg.validate()


def regenerate() -> None:
    """Write the three recordings (short scenarios, t_f = 1 s, the impedance controller)."""
    from hule_viz.server.runtime import LiveRuntime
    from hule_viz.session import Session

    DATA.mkdir(exist_ok=True)
    # stable contact: the wall with the varying virtual mass, stiffened halfway in
    record_run(
        _cfg(k_e=1000.0, element="mass"),
        _path("stable_contact"),
        events=[(2.5, "set_params", {"k_e": 1500.0})],
        decimate=DECIMATE,
    )
    # unstable wall: a stiff wall whose damping is switched off before contact: chatter
    record_run(
        _cfg(k_e=60000.0, element="damping", b_e=5.0),
        _path("unstable_wall"),
        events=[(1.5, "set_params", {"element": "none"})],
        decimate=DECIMATE,
    )
    # square path, from the live loop (as fast as possible) with page-like commands
    session = Session(_cfg(scenario="square"))
    rt = LiveRuntime(session, realtime=False)
    rt.start()
    try:
        rec = Recorder(DATA, decimate=DECIMATE)
        rec.start(_path("square_path"), rt, source="page")
        for rows, kind, payload in (
            (1500, "set_params", {"K_d": [150.0, 150.0, 100.0, 50.0, 50.0, 50.0]}),
            (2500, "set_hand_target", {"target": [0.35, -0.05, 0.05], "stiffness": 30.0}),
            (3500, "set_params", {"b_e": 10.0, "element": "damping"}),
            (4500, "set_hand_target", {"target": None, "stiffness": 0.0}),
        ):
            while rec.rows < rows:
                time.sleep(0.001)
            rt.submit(kind, **payload).result(timeout=10)
        while rec.rows < 6000:
            time.sleep(0.001)
        rec.stop()
    finally:
        rt.stop()
    for name in FIXTURES:
        print(f"{_path(name)}: {_path(name).stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--regenerate", action="store_true", help="write tests/data/*.hulerec")
    if parser.parse_args().regenerate:
        regenerate()
    else:
        sys.exit(pytest.main([__file__]))
