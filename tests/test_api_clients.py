"""Per-client sandboxes (``hule-viz serve --per-client``) are live sessions of the API."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from hule_viz.config import SessionConfig
from hule_viz.server.api import create_app
from hule_viz.server.runtime import LiveRuntime
from hule_viz.session import Session


class _Sandboxes:
    """The part of ClientSessions the API reads: the runtimes browsers hold now."""

    def __init__(self) -> None:
        self.held: dict[str, Any] = {}

    def runtimes(self) -> dict[str, Any]:
        return dict(self.held)


def test_sandboxes_are_listed_as_live_sessions_with_independent_parameters(
    tmp_path: Path,
) -> None:
    boxes = _Sandboxes()
    runtimes = [
        LiveRuntime(Session(SessionConfig(t_reg=0.2, t_f=1.0)), start_paused=True) for _ in range(2)
    ]
    for rt in runtimes:
        rt.start()
    try:
        boxes.held = {"live-1": runtimes[0], "live-2": runtimes[1]}
        client = TestClient(
            create_app(None, recordings_dir=tmp_path, clients=boxes), base_url="http://127.0.0.1"
        )
        listed = {s["id"]: s["kind"] for s in client.get("/api/sessions").json()}
        assert listed == {"live-1": "live", "live-2": "live"}
        assert client.patch("/api/sessions/live-1/params", json={"k_e": 1234.0}).status_code == 200
        assert client.get("/api/sessions/live-1/params").json()["k_e"] == 1234.0
        assert client.get("/api/sessions/live-2/params").json()["k_e"] != 1234.0
        del boxes.held["live-2"]  # its browser left and the grace period ended
        assert client.get("/api/sessions/live-2").status_code == 404
        assert [s["id"] for s in client.get("/api/sessions").json()] == ["live-1"]
    finally:
        for rt in runtimes:
            rt.stop()


def test_serve_refuses_a_bad_max_clients(capsys: Any) -> None:
    from hule_viz.cli import main

    assert main(["serve", "--per-client", "--max-clients", "0", "--api-port", "0"]) == 2
    assert "max_clients" in capsys.readouterr().err
