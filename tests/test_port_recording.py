"""Recordings of a live session with a haptic device attached keep the device's stream (the
``/device`` topic, hule_viz.recording.devicestream); a recording without one has none and
replays exactly as before; a device recording's replay says why it cannot be recomputed."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from hule_viz.analysis.paddle.experiments import make_paddle_session
from hule_viz.device.port import TRACE_COLUMNS
from hule_viz.device.simulate import SimulatedDevice
from hule_viz.recording import Recorder
from hule_viz.recording.devicestream import DEVICE_COLUMNS, read_device_stream
from hule_viz.recording.format import RecordingError
from hule_viz.recording.mcapread import read_mcap
from hule_viz.recording.replay import replay
from hule_viz.server.runtime.live import LiveRuntime


@pytest.mark.parametrize("process", [False, True], ids=["thread", "process"])
def test_a_live_recording_stores_the_device_stream(tmp_path: Path, process: bool) -> None:
    session = make_paddle_session(500.0, 1.0)
    with SimulatedDevice(transport="udp", hand_k=100.0, hand_amp=0.005, hand_freq=2.0) as sim:
        rt = LiveRuntime(session, realtime=True, process=process, publish_hz=50.0)
        with rt:
            rt.submit("device", action="connect", url=sim.url, mode="hand").result(10.0)
            rec = Recorder(tmp_path, decimate=1)
            rec.start("dev", rt, source="api")
            time.sleep(1.5)
            path = rec.stop()
    header = read_mcap(path).header
    cols, rows = read_device_stream(path)  # type: ignore[misc]
    assert cols == list(DEVICE_COLUMNS) == ["step", *TRACE_COLUMNS]
    n = int(header["rows"])
    assert header["device_rows"] == len(rows) and len(rows) > 0.8 * n > 500
    steps = rows[:, 0]
    assert steps[0] >= 0 and steps[-1] < n and np.all(np.diff(steps) == 1)  # one per step
    x = rows[:, cols.index("dev_x")]
    assert np.all(np.isfinite(x)) and np.ptp(x) > 1e-3  # the paddle moved, 5 mm either side
    assert np.all(rows[:, cols.index("dev_rtt_ms")] > 0.0)
    with pytest.raises(RecordingError, match="/device"):
        replay(path)


def test_a_recording_without_a_device_has_no_stream_and_replays_exactly(tmp_path: Path) -> None:
    session = make_paddle_session(500.0, 1.0)
    rt = LiveRuntime(session, realtime=False, process=False)
    with rt:
        rec = Recorder(tmp_path)
        rec.start("plain", rt, source="api")
        rt.submit("run_for", duration=0.3).result(30.0)
        path = rec.stop()
    assert read_device_stream(path) is None
    assert "device_rows" not in read_mcap(path).header
    assert replay(path).exact
