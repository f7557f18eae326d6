"""The live time scale: validated everywhere it is given, the same control steps at any scale,
only the wall clock between them changes."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from _net import wait_until
from fastapi.testclient import TestClient

from hule_viz.cli import main
from hule_viz.commands import TIME_SCALE_RANGE, SetOptions, parse_command
from hule_viz.config import SessionConfig
from hule_viz.errors import ParamError
from hule_viz.server.api import create_app
from hule_viz.server.runtime import LiveRuntime
from hule_viz.session import Session

SPAN_STEPS = 150
"""Control steps compared between two scales (0.15 s of simulated time)."""


def _runtime(scale: float, **kw: object) -> LiveRuntime:
    session = Session(SessionConfig().validate(), live=True)
    return LiveRuntime(session, realtime=True, process=False, start_paused=True,
                       time_scale=scale, rt_priority=0, **kw)  # type: ignore[arg-type]  # fmt: skip


def _rows_after(rt: LiveRuntime, steps: int, timeout: float) -> np.ndarray:
    """Play until ``steps`` rows are in the ring, pause, return the first ``steps`` of them."""
    rt.submit("play").result(5)
    assert wait_until(lambda: rt.rows_ring.n >= steps, timeout=timeout)
    rt.submit("pause").result(5)
    _, rows = rt.trace_window(60.0)
    return rows[:steps]


@pytest.mark.parametrize("bad", [0.0, 0.005, 1.5, -1.0, float("nan"), "fast", True])
def test_a_time_scale_out_of_range_is_refused_naming_it_and_its_range(bad: object) -> None:
    with pytest.raises(ParamError, match=r"time_scale") as err:
        parse_command("set_options", {"time_scale": bad})
    assert "[0.01, 1]" in str(err.value)
    with pytest.raises(ParamError, match=r"time_scale.*\[0\.01, 1\]"):
        _runtime(bad if isinstance(bad, float) else 2.0)


def test_the_range_is_the_documented_one() -> None:
    assert TIME_SCALE_RANGE == (0.01, 1.0)
    assert parse_command("set_options", {"time_scale": 0.05}) == SetOptions(time_scale=0.05)
    assert parse_command("set_options", {"time_scale": 1}) == SetOptions(time_scale=1.0)


def test_the_steps_at_0_05_are_the_steps_at_1() -> None:
    with _runtime(1.0) as fast:
        at_one = _rows_after(fast, SPAN_STEPS, timeout=30.0)
    t0 = time.perf_counter()
    with _runtime(0.05) as slow:
        at_slow = _rows_after(slow, SPAN_STEPS, timeout=60.0)
        wall = time.perf_counter() - t0
        assert slow.state()["time_scale"] == 0.05
    assert at_one.shape == at_slow.shape == (SPAN_STEPS, at_one.shape[1])
    np.testing.assert_array_equal(at_slow, at_one)  # bit for bit, every column
    # 0.15 s of simulated time took at least 3 s of wall-clock time (20x slower)
    assert wall >= 0.9 * SPAN_STEPS * 1e-3 / 0.05


def test_the_scale_changes_live_and_the_clock_follows() -> None:
    with _runtime(1.0) as rt:
        out = rt.submit("set_options", time_scale=0.02).result(5)
        assert out == {"time_scale": 0.02}
        assert rt.state()["time_scale"] == 0.02
        rt.submit("play").result(5)
        time.sleep(1.0)
        rt.submit("pause").result(5)
        t = rt.state()["t"]
        # 1 s of wall-clock time at 0.02: about 20 ms of simulated time, never the 1 s of 1x
        assert 0.005 < t < 0.1, t
        with pytest.raises(ParamError, match="time_scale"):
            rt.submit("set_options", time_scale=3.0)
        assert rt.state()["time_scale"] == 0.02


def test_the_api_refuses_a_bad_scale_with_422_and_applies_a_good_one(tmp_path: Path) -> None:
    with _runtime(1.0) as rt:
        client = TestClient(create_app(rt, recordings_dir=tmp_path), base_url="http://127.0.0.1")
        bad = {"kind": "set_options", "payload": {"time_scale": 7}}
        r = client.post("/api/sessions/live/commands", json=bad)
        assert r.status_code == 422, r.text
        assert "time_scale" in r.text and "[0.01, 1]" in r.text
        good = {"kind": "set_options", "payload": {"time_scale": 0.05}}
        r = client.post("/api/sessions/live/commands", json=good)
        assert r.status_code == 200, r.text
        assert r.json()["result"] == {"time_scale": 0.05}
        assert rt.state()["time_scale"] == 0.05


def test_serve_refuses_a_bad_time_scale_before_starting(capsys: pytest.CaptureFixture) -> None:
    assert main(["serve", "--time-scale", "5", "--api-port", "0"]) == 2
    err = capsys.readouterr().err
    assert "time_scale" in err and "[0.01, 1]" in err


def test_app_py_passes_the_time_scale_to_serve() -> None:
    import importlib.util

    from hule_viz.cli import build_parser

    spec = importlib.util.spec_from_file_location("app", Path(__file__).parents[1] / "app.py")
    assert spec is not None and spec.loader is not None
    app = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(app)
    args = build_parser().parse_args(app.demo_argv(["--time-scale", "0.05"]))
    assert args.func.__name__ == "cli_serve" and args.time_scale == 0.05
    assert build_parser().parse_args(app.demo_argv([])).time_scale == 1.0
