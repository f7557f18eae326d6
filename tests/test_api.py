"""The HTTP API: endpoints, bad input (422 naming the parameter), ids, recordings, live, fuzz."""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import math
import os
import threading
import time
import urllib.parse
from collections.abc import Iterator, MutableMapping
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hule_viz.config import SessionConfig
from hule_viz.params import ParamError, validate_param
from hule_viz.recording import LIVE_DECIMATE, load, replay
from hule_viz.server.api import ApiServer, create_app
from hule_viz.server.runtime import LiveRuntime
from hule_viz.session import Session

FUZZ_EXAMPLES = int(os.environ.get("HULE_FUZZ_EXAMPLES", "10"))
"""Cases per operation and mode in the schema fuzz (raise it for a longer run)."""

QUICK = {"controller": "impedance", "t_f": 0.2, "t_reg": 0.2}


def quick_cfg() -> SessionConfig:
    return SessionConfig(controller="impedance", t_f=0.2, t_reg=0.2).validate()


def fake_zwidth(
    element: str, values: list[float] | None, model: str, t_f: float, workers: int,
    progress: Any = None, on_point: Any = None, **_: Any,
) -> dict[str, Any]:  # fmt: skip
    """run_zwidth's interface, instantly: k_max = 1000 v, k_max_stable = inf."""
    vals = values or [0.1, 0.2]
    points = [{"value": v, "k_max": 1e3 * v, "k_max_stable": math.inf} for v in vals]
    for i, p in enumerate(points):
        if on_point is not None:
            on_point(p["value"], p["k_max"], p["k_max_stable"])
        if progress is not None:
            progress((i + 1) / len(vals))
    return {"element": element, "model": model, "points": points, "eps": 1e-5}


@pytest.fixture
def rt() -> Iterator[LiveRuntime]:
    runtime = LiveRuntime(Session(quick_cfg()), realtime=True, start_paused=True)
    runtime.start()
    yield runtime
    runtime.stop()


@pytest.fixture
def app(tmp_path: Path, rt: LiveRuntime) -> FastAPI:
    return create_app(rt, recordings_dir=tmp_path / "recordings", zwidth=fake_zwidth)


@pytest.fixture
def client(app: FastAPI) -> TestClient:
    return TestClient(app, base_url="http://127.0.0.1")


@pytest.fixture
def sid(client: TestClient) -> str:
    r = client.post("/api/sessions", json=QUICK)
    assert r.status_code == 201, r.text
    return str(r.json()["id"])


def raw_get(app: FastAPI, raw_path: str) -> tuple[int, bytes]:
    """GET ``raw_path`` exactly as a server would hand it over (decoded, no normalising)."""

    async def go() -> tuple[int, bytes]:
        status, body = 0, b""
        path, _, query = raw_path.partition("?")
        scope = {
            "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "GET",
            "scheme": "http", "path": urllib.parse.unquote(path), "raw_path": path.encode(),
            "query_string": query.encode(), "root_path": "", "headers": [(b"host", b"127.0.0.1")],
            "client": ("test", 1), "server": ("test", 80),
        }  # fmt: skip

        async def receive() -> dict[str, Any]:
            return {"type": "http.request", "body": b"", "more_body": False}

        async def send(message: MutableMapping[str, Any]) -> None:
            nonlocal status, body
            if message["type"] == "http.response.start":
                status = message["status"]
            elif message["type"] == "http.response.body":
                body += message.get("body", b"")

        await app(scope, receive, send)
        return status, body

    return asyncio.run(go())


# ---------------------------------------------------------------------------- basics
def test_health_docs_and_openapi(client: TestClient) -> None:
    h = client.get("/api/health").json()
    assert h["status"] == "ok" and h["live"] is True and "impedance" in h["controllers"]
    assert client.get("/docs").status_code == 200
    spec = client.get("/openapi.json").json()
    for path in ("/api/health", "/api/sessions", "/api/sessions/{sid}",
                 "/api/sessions/{sid}/params", "/api/sessions/{sid}/run",
                 "/api/sessions/{sid}/trace", "/api/zwidth", "/api/zwidth/{job}",
                 "/api/recordings", "/api/recordings/{rid}"):  # fmt: skip
        assert path in spec["paths"], path
    k_e = spec["components"]["schemas"]["ParamsPatch"]["properties"]["k_e"]
    assert k_e["minimum"] == 0.0 and k_e["maximum"] == 1e5 and "[N/m]" in k_e["description"]


def test_headless_session_lifecycle(client: TestClient, sid: str) -> None:
    ids = [s["id"] for s in client.get("/api/sessions").json()]
    assert ids[0] == "live" and sid in ids
    st0 = client.get(f"/api/sessions/{sid}").json()
    assert st0["kind"] == "headless" and st0["t"] == 0.0 and st0["diverged"] is False
    r = client.patch(f"/api/sessions/{sid}/params", json={"k_e": 2000, "K_d": [150] * 6})
    assert r.status_code == 200 and r.json()["k_e"] == 2000.0 and r.json()["K_d"] == [150.0] * 6
    assert client.get(f"/api/sessions/{sid}/params").json()["k_e"] == 2000.0
    r = client.post(f"/api/sessions/{sid}/run", json={"duration": 0.5})
    assert r.status_code == 200, r.text
    summary = r.json()["summary"]
    for key in ("passive", "E_c_min", "f_max", "rms", "sim_time_s", "wall_time_s",
                "realtime_factor", "diverged"):  # fmt: skip
        assert key in summary
    # speed is a benchmark's business (benchmarks/), not a test's: only check it is reported
    assert summary["realtime_factor"] > 0.0
    assert abs(r.json()["state"]["t"] - 0.5) < 2e-3 and r.json()["state"]["trace_rows"] == 500
    tj = client.get(f"/api/sessions/{sid}/trace", params={"decimate": 10}).json()
    assert tj["rows"] == 50 and len(tj["data"]) == 50 and tj["units"]["f_c"] == "N"
    last = client.get(f"/api/sessions/{sid}/trace", params={"seconds": 0.1}).json()
    assert last["rows"] == 100
    tc = client.get(f"/api/sessions/{sid}/trace", params={"format": "csv", "decimate": 10})
    assert tc.headers["content-type"].startswith("text/csv")
    lines = tc.text.strip().splitlines()
    assert lines[0].split(",") == tj["columns"]
    np.testing.assert_array_equal(np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]]),
                                  np.array(tj["data"]))  # fmt: skip
    sel = client.get(f"/api/sessions/{sid}/trace", params={"channels": "t,x"}).json()
    assert sel["columns"] == ["t", "x0", "x1", "x2"]
    r = client.post(f"/api/sessions/{sid}/reset")
    assert r.status_code == 200 and r.json()["t"] == 0.0
    assert client.delete(f"/api/sessions/{sid}").status_code == 204
    assert client.get(f"/api/sessions/{sid}").status_code == 404


def test_gamma_inf_is_the_string_inf(client: TestClient, sid: str) -> None:
    r = client.patch(f"/api/sessions/{sid}/params", json={"gamma": "inf"})
    assert r.status_code == 200 and r.json()["gamma"] == "inf"
    assert client.get(f"/api/sessions/{sid}/params").json()["gamma"] == "inf"
    assert client.patch(f"/api/sessions/{sid}/params", json={"gamma": 5}).json()["gamma"] == 5.0


# ---------------------------------------------------------------------------- bad input
BAD_PATCH = [
    ('{"k_e": NaN}', "k_e"),
    ('{"k_e": Infinity}', "k_e"),
    ('{"k_e": -Infinity}', "k_e"),
    ('{"k_e": 1e400}', "k_e"),
    ('{"k_e": -1}', "k_e"),
    ('{"k_e": 1e9}', "k_e"),
    ('{"b_e": "5"}', "b_e"),
    ('{"m_d": true}', "m_d"),
    ('{"m_d": null}', "m_d"),
    ('{"f_d": [1]}', "f_d"),
    ('{"z_e": {"a": 1}}', "z_e"),
    ('{"t_f": 0.01}', "t_f"),
    ('{"K_d": [1, 2, 3]}', "K_d"),
    ('{"K_d": 100}', "K_d"),
    ('{"B_d": [1, 1, 1, 1, 1, NaN]}', "B_d[5]"),
    ('{"B_d": [1, 1, 1, 1, 1, "x"]}', "B_d[5]"),
    ('{"B_d": [0, 1, 1, 1, 1, 1]}', "B_d[0]"),
    ('{"gamma": "x"}', "gamma"),
    ('{"gamma": -1}', "gamma"),
    ('{"gamma": Infinity}', "gamma"),
    ('{"element": "foam"}', "element"),
    ('{"controller": "pid"}', "controller"),
    ('{"scenario": 3}', "scenario"),
    ('{"kk": 1}', "kk"),
    ('{"k_e": 1, "k_E": 2}', "k_E"),
    ("[1, 2]", "body"),
    ("5", "body"),
    ("not json", "body"),
    ("", "body"),
]


@pytest.mark.parametrize("target", ["headless", "live"])
@pytest.mark.parametrize(("text", "name"), BAD_PATCH)
def test_bad_params_are_422_naming_the_parameter(
    client: TestClient, sid: str, target: str, text: str, name: str
) -> None:
    who = sid if target == "headless" else "live"
    before = client.get(f"/api/sessions/{who}/params").json()
    r = client.patch(
        f"/api/sessions/{who}/params", content=text, headers={"content-type": "application/json"}
    )
    assert r.status_code == 422, r.text
    assert r.json()["message"].startswith(name) or f"{name}:" in r.json()["message"], r.text
    assert client.get(f"/api/sessions/{who}/params").json() == before  # nothing applied


BAD_REQUESTS = [
    ("POST", "/api/sessions", '{"t_f": 0.01}', "t_f"),
    ("POST", "/api/sessions", '{"seed": -1}', "seed"),
    ("POST", "/api/sessions", '{"seed": 1.5}', "seed"),
    ("POST", "/api/sessions", '{"delay": 1000}', "delay"),
    ("POST", "/api/sessions", '{"model": "robot"}', "model"),
    ("POST", "/api/sessions", '{"k_e": NaN}', "k_e"),
    ("POST", "/api/sessions", '{"controller": "pid"}', "controller"),
    ("POST", "/api/sessions", '{"colour": "red"}', "colour"),
    ("POST", "/api/sessions/{sid}/run", "{}", "duration"),
    ("POST", "/api/sessions/{sid}/run", "", "body"),
    ("POST", "/api/sessions/{sid}/run", '{"duration": 0}', "duration"),
    ("POST", "/api/sessions/{sid}/run", '{"duration": -1}', "duration"),
    ("POST", "/api/sessions/{sid}/run", '{"duration": 1e9}', "duration"),
    ("POST", "/api/sessions/{sid}/run", '{"duration": NaN}', "duration"),
    ("POST", "/api/sessions/{sid}/run", '{"duration": Infinity}', "duration"),
    ("POST", "/api/sessions/{sid}/run", '{"duration": "1"}', "duration"),
    ("POST", "/api/sessions/{sid}/run", '{"duration": 1, "fast": true}', "fast"),
    ("POST", "/api/zwidth", "{}", "element"),
    ("POST", "/api/zwidth", '{"element": "spring"}', "element"),
    ("POST", "/api/zwidth", '{"element": "mass", "values": [NaN]}', "values[0]"),
    ("POST", "/api/zwidth", '{"element": "mass", "values": [0.1, -1]}', "values"),
    ("POST", "/api/zwidth", '{"element": "mass", "values": [1e9]}', "values"),
    ("POST", "/api/zwidth", '{"element": "mass", "values": []}', "values"),
    ("POST", "/api/zwidth", '{"element": "damping", "workers": 0}', "workers"),
    ("POST", "/api/zwidth", '{"element": "damping", "workers": 100000}', "workers"),
    ("POST", "/api/zwidth", '{"element": "damping", "t_f": Infinity}', "t_f"),
    ("POST", "/api/zwidth", '{"element": "damping", "t_f": 0.01}', "t_f"),
    ("POST", "/api/zwidth", '{"element": "damping", "controller": "pid"}', "controller"),
    ("POST", "/api/zwidth", '{"element": "damping", "session": 5}', "session"),
    ("POST", "/api/sessions/{sid}/recording", '{"name": "../x"}', "name"),
    ("POST", "/api/sessions/{sid}/recording", '{"name": "/etc/passwd"}', "name"),
    ("POST", "/api/sessions/{sid}/recording", '{"name": "a/b"}', "name"),
    ("POST", "/api/sessions/{sid}/recording", '{"decimate": 0}', "decimate"),
    ("GET", "/api/sessions/{sid}/trace?decimate=0", "", "decimate"),
    ("GET", "/api/sessions/{sid}/trace?decimate=x", "", "decimate"),
    ("GET", "/api/sessions/{sid}/trace?seconds=nan", "", "seconds"),
    ("GET", "/api/sessions/{sid}/trace?seconds=inf", "", "seconds"),
    ("GET", "/api/sessions/{sid}/trace?seconds=-1", "", "seconds"),
    ("GET", "/api/sessions/{sid}/trace?format=xml", "", "format"),
    ("GET", "/api/sessions/{sid}/trace?channels=,,", "", "channels"),
]


@pytest.mark.parametrize("where", ["{sid}", "live"])
def test_a_channel_the_trace_does_not_have_is_404_listing_the_ones_it_has(
    client: TestClient, sid: str, where: str
) -> None:
    r = client.get(f"/api/sessions/{where.replace('{sid}', sid)}/trace?channels=f_c,torque")
    assert r.status_code == 404, r.text
    message = r.json()["message"]
    assert message.startswith("channels: this trace has no channel 'torque'")
    assert "f_c" in message.split("it has:")[1]


@pytest.mark.parametrize(("method", "path", "text", "name"), BAD_REQUESTS)
def test_bad_requests_are_422_naming_the_parameter(
    client: TestClient, sid: str, method: str, path: str, text: str, name: str
) -> None:
    r = client.request(
        method, path.replace("{sid}", sid), content=text or None,
        headers={"content-type": "application/json"} if text else {},
    )  # fmt: skip
    assert r.status_code == 422, r.text
    message = r.json()["message"]
    assert message.startswith(name) or f"{name}:" in message or f"{name}[" in message, message


# ---------------------------------------------------------------------------- ids
@pytest.mark.parametrize(
    ("method", "path"),
    [("GET", "/api/sessions/nope"), ("DELETE", "/api/sessions/nope"),
     ("GET", "/api/sessions/nope/params"), ("PATCH", "/api/sessions/nope/params"),
     ("POST", "/api/sessions/nope/run"), ("POST", "/api/sessions/nope/reset"),
     ("GET", "/api/sessions/nope/trace"), ("POST", "/api/sessions/nope/recording"),
     ("DELETE", "/api/sessions/nope/recording"), ("GET", "/api/zwidth/nope"),
     ("GET", "/api/recordings/nope"), ("GET", "/api/recordings/nope/header")],
)  # fmt: skip
def test_unknown_ids_are_404(client: TestClient, method: str, path: str) -> None:
    body = {"duration": 0.1} if path.endswith("/run") else {}
    r = client.request(method, path, json=body if method in ("POST", "PATCH") else None)
    assert r.status_code == 404, r.text
    assert "nope" in r.json()["message"]


def test_live_session_cannot_be_deleted(client: TestClient) -> None:
    assert client.delete("/api/sessions/live").status_code == 409


TRAVERSALS = [
    "/api/recordings/../secret",
    "/api/recordings/..%2Fsecret",
    "/api/recordings/%2e%2e%2fsecret",
    "/api/recordings/%2E%2E",
    "/api/recordings/..",
    "/api/recordings/.",
    "/api/recordings/%2fetc%2fpasswd",
    "/api/recordings//etc/passwd",
    "/api/recordings/..%5Csecret",
    "/api/recordings/%252e%252e%252fsecret",
    "/api/recordings/r1%00",
    "/api/recordings/r1%00.hulerec",
    "/api/recordings/.r1",
    "/api/recordings/r1..",
    "/api/recordings/" + "a" * 300,
    "/api/recordings/..%2F..%2Fsecret/header",
    "/api/recordings/%2e%2e/header",
    "/api/recordings/link",
    "/api/recordings/C:%5Csecret",
    "/api/recordings/~root",
    "/api/recordings/r1%2F..%2F..%2Fsecret",
]


@pytest.mark.parametrize("raw", TRAVERSALS)
def test_recording_ids_that_try_paths_are_refused(app: FastAPI, tmp_path: Path, raw: str) -> None:
    recs = tmp_path / "recordings"
    recs.mkdir(exist_ok=True)
    for name in ("secret.hulerec", "secret.mcap", "secret"):
        (tmp_path / name).write_bytes(b"SECRET-CONTENT")
    (recs / "link.hulerec").symlink_to(tmp_path / "secret.hulerec")
    (recs / "link.mcap").symlink_to(tmp_path / "secret.mcap")
    status, body = raw_get(app, raw)
    assert status in (404, 422), (status, body[:200])
    assert b"SECRET" not in body


def test_a_plain_recording_id_downloads(client: TestClient, sid: str, tmp_path: Path) -> None:
    assert client.post(f"/api/sessions/{sid}/recording", json={"name": "r1"}).status_code == 201
    client.post(f"/api/sessions/{sid}/run", json={"duration": 0.2})
    assert client.delete(f"/api/sessions/{sid}/recording").json()["rows"] == 200
    r = client.get("/api/recordings/r1")
    assert r.status_code == 200 and r.headers["content-type"] == "application/x-mcap"
    assert r.content[:5] == b"\x89MCAP"
    assert client.get("/api/recordings/r1/header").json()["rows"] == 200
    assert client.post(f"/api/sessions/{sid}/recording", json={"name": "r1"}).status_code == 409


# ---------------------------------------------------------------------------- recordings
def test_interrupted_recordings_are_listed_as_recoverable(
    client: TestClient, sid: str, tmp_path: Path
) -> None:
    import shutil

    recs = tmp_path / "recordings"
    assert client.post(f"/api/sessions/{sid}/recording", json={"name": "now"}).status_code == 201
    client.post(f"/api/sessions/{sid}/run", json={"duration": 0.2})
    # what a writer killed at this point leaves (no process holds it)
    shutil.copy(recs / "now.mcap.partial", recs / "crashed.mcap.partial")
    states = {x["id"]: x["state"] for x in client.get("/api/recordings").json()}
    assert states == {"now": "in_progress", "crashed": "recoverable"}
    assert client.get("/api/recordings/crashed").status_code == 404  # not a finished one
    r = client.post(f"/api/sessions/{sid}/recording", json={"name": "crashed"})
    assert r.status_code == 409 and r.json()["message"].startswith("name")


def test_headless_recording_over_http_replays_exactly(
    client: TestClient, sid: str, tmp_path: Path
) -> None:
    r = client.post(f"/api/sessions/{sid}/recording", json={"name": "api-run"})
    assert r.status_code == 201 and r.json() == {"recording": "api-run", "file": "api-run.mcap"}
    assert client.get(f"/api/sessions/{sid}").json()["recording"].endswith("api-run.mcap")
    client.post(f"/api/sessions/{sid}/run", json={"duration": 0.3})
    client.patch(f"/api/sessions/{sid}/params", json={"k_e": 3000.0, "gamma": "inf"})
    client.post(f"/api/sessions/{sid}/run", json={"duration": 0.2})
    client.post(f"/api/sessions/{sid}/reset")
    client.post(f"/api/sessions/{sid}/run", json={"duration": 0.2})
    info = client.delete(f"/api/sessions/{sid}/recording").json()
    assert info["id"] == "api-run" and info["rows"] == 700 and info["events"] == 5
    assert [x["id"] for x in client.get("/api/recordings").json()] == ["api-run"]
    saved = tmp_path / "downloaded.mcap"
    saved.write_bytes(client.get("/api/recordings/api-run").content)
    assert replay(saved).exact


def test_live_recording_over_http_replays_exactly(
    client: TestClient, rt: LiveRuntime, tmp_path: Path
) -> None:
    assert client.post("/api/sessions/live/recording", json={"name": "live-run"}).status_code == 201
    assert client.post("/api/sessions/live/recording", json={}).status_code == 409
    client.post("/api/sessions/live/run", json={"duration": 0.3})
    client.patch("/api/sessions/live/params", json={"k_e": 1800.0, "element": "damping"})
    rt.submit("set_hand_target", target=[0.3, 0.0, 0.1], stiffness=20.0).result(5)  # the page
    client.post("/api/sessions/live/run", json={"duration": 0.3})
    info = client.delete("/api/sessions/live/recording").json()
    assert info["rows"] == 600 and info["events"] == 4
    res = replay(tmp_path / "recordings" / "live-run.mcap")
    assert res.exact, res.messages
    # the live session's default keeps every LIVE_DECIMATE-th row, and replay checks them all
    stored = load(tmp_path / "recordings" / "live-run.mcap").trace.shape[0]
    assert res.rows == 600 and stored == 600 // LIVE_DECIMATE == 60


# ---------------------------------------------------------------------------- the live session
def test_live_session_is_one_of_the_sessions(client: TestClient) -> None:
    live = client.get("/api/sessions/live").json()
    assert live["kind"] == "live" and live["paused"] is True
    r = client.patch("/api/sessions/live/params", json={"k_e": 1234.0, "gamma": "inf"})
    assert r.status_code == 200 and r.json()["k_e"] == 1234.0 and r.json()["gamma"] == "inf"
    assert client.get("/api/sessions/live/params").json()["k_e"] == 1234.0
    r = client.post("/api/sessions/live/run", json={"duration": 0.25})
    assert r.status_code == 200 and abs(r.json()["state"]["t"] - 0.25) < 2e-3
    tr = client.get("/api/sessions/live/trace", params={"decimate": 5, "channels": "t,f_c"}).json()
    assert tr["columns"] == ["t", "f_c"] and tr["rows"] == 50
    assert client.post("/api/sessions/live/reset").json()["t"] == 0.0


def test_a_stopped_live_loop_answers_503(client: TestClient, rt: LiveRuntime) -> None:
    rt.stop()
    r = client.patch("/api/sessions/live/params", json={"k_e": 1000.0})
    assert r.status_code == 503 and "not running" in r.json()["message"]


# ---------------------------------------------------------------------------- zwidth
def test_zwidth_job_reports_progress_and_result(tmp_path: Path) -> None:
    gate = threading.Event()
    seen: list[float] = []

    def slow(element: str, values: Any, model: str, t_f: float, workers: int, progress: Any,
             **kw: Any) -> Any:  # fmt: skip
        progress(0.5)
        seen.append(0.5)
        gate.wait(10)
        return fake_zwidth(element, values, model, t_f, workers, progress, **kw)

    client = TestClient(
        create_app(recordings_dir=tmp_path, zwidth=slow), base_url="http://127.0.0.1"
    )
    r = client.post("/api/zwidth", json={"element": "damping", "values": [0.5, 1.0]})
    assert r.status_code == 202
    job = r.json()["job"]
    deadline = time.monotonic() + 10
    while not seen and time.monotonic() < deadline:
        time.sleep(0.01)
    running = client.get(f"/api/zwidth/{job}").json()
    assert running["status"] == "running" and running["progress"] == 0.5
    gate.set()
    while client.get(f"/api/zwidth/{job}").json()["status"] == "running":
        time.sleep(0.01)
    done = client.get(f"/api/zwidth/{job}").json()
    assert done["status"] == "done" and done["progress"] == 1.0
    assert done["result"]["points"][1] == {"value": 1.0, "k_max": 1000.0, "k_max_stable": "inf"}
    assert [j["job"] for j in client.get("/api/zwidth").json()] == [job]


def test_a_failing_zwidth_job_says_why(tmp_path: Path) -> None:
    def broken(**_: Any) -> Any:
        raise ParamError("values", "too many")

    client = TestClient(
        create_app(recordings_dir=tmp_path, zwidth=broken), base_url="http://127.0.0.1"
    )
    job = client.post("/api/zwidth", json={"element": "mass"}).json()["job"]
    while (info := client.get(f"/api/zwidth/{job}").json())["status"] in ("queued", "running"):
        time.sleep(0.01)
    assert info["status"] == "failed" and "values: too many" in info["error"]


def test_a_zwidth_job_shows_its_points_as_found_and_can_be_cancelled(tmp_path: Path) -> None:
    from hule_viz.analysis.zwidth.scheduler import SweepCancelled

    gate = threading.Event()

    def stepwise(element: str, values: Any, model: str, t_f: float, workers: int,
                 progress: Any, on_point: Any, cancel: Any, **_: Any) -> Any:  # fmt: skip
        for i, v in enumerate(values):
            on_point(v, 1e3 * v, 2e3 * v)
            progress((i + 1) / len(values))
            gate.wait(10)
            if cancel.is_set():
                raise SweepCancelled("cancelled")  # as run_zwidth does
        raise AssertionError("not cancelled")

    client = TestClient(
        create_app(recordings_dir=tmp_path, zwidth=stepwise), base_url="http://127.0.0.1"
    )
    job = client.post("/api/zwidth", json={"element": "mass", "values": [0.1, 0.2, 0.3]}).json()
    jid = job["job"]
    while not (info := client.get(f"/api/jobs/{jid}").json())["result"]:
        time.sleep(0.01)
    assert info["status"] == "running" and info["result"]["partial"] is True
    assert info["result"]["points"] == [{"value": 0.1, "k_max": 100.0, "k_max_stable": 200.0}]
    assert info["progress"] == pytest.approx(1 / 3)
    r = client.post(f"/api/jobs/{jid}/cancel")
    assert r.status_code == 200 and r.json()["cancel_requested"] is True
    gate.set()
    while (info := client.get(f"/api/jobs/{jid}").json())["status"] == "running":
        time.sleep(0.01)
    assert info["status"] == "cancelled" and info["error"] is None
    assert [p["value"] for p in info["result"]["points"]] == [0.1]
    assert client.post("/api/jobs/nope/cancel").status_code == 404
    assert [j["job"] for j in client.get("/api/jobs").json()] == [jid]


def test_a_zwidth_job_sweeps_the_settings_of_a_session(client: TestClient, sid: str) -> None:
    client.patch(f"/api/sessions/{sid}/params", json={"t_f": 3.0})
    calls: list[dict[str, Any]] = []

    def record(**kw: Any) -> Any:
        calls.append(kw)
        return fake_zwidth(**kw)

    client.app.state.ctx.zwidth = record  # type: ignore[attr-defined]
    jid = client.post("/api/zwidth", json={"element": "damping", "session": sid}).json()["job"]
    while client.get(f"/api/jobs/{jid}").json()["status"] in ("queued", "running"):
        time.sleep(0.01)
    assert (calls[0]["t_f"], calls[0]["controller"], calls[0]["model"]) == (
        3.0,
        "impedance",
        "hule7",
    )
    jid = client.post("/api/zwidth", json={"element": "damping", "session": sid, "t_f": 4.0})
    while client.get(f"/api/jobs/{jid.json()['job']}").json()["status"] in ("queued", "running"):
        time.sleep(0.01)
    assert calls[1]["t_f"] == 4.0
    # any session parameter of the table: the trial of that configuration
    body = {"element": "mass", "B_d": [30.0] * 6, "plant": "able", "controller": "impedance"}
    jid = client.post("/api/zwidth", json=body).json()["job"]
    while client.get(f"/api/jobs/{jid}").json()["status"] in ("queued", "running"):
        time.sleep(0.01)
    trial = calls[2]["settings"].session
    assert trial["impedance"]["B_d"] == [30.0] * 6 and trial["plant"]["profile"] == "able"
    assert calls[2]["controller"] == "impedance"
    for bad, named in (({"plant_set": {"delay": 1000}}, "plant_set.delay"),
                       ({"K_d": [1.0, 2.0]}, "K_d"), ({"plant": "robot"}, "plant")):  # fmt: skip
        r = client.post("/api/zwidth", json={"element": "mass", **bad})
        assert r.status_code == 422 and r.json()["message"].startswith(named), r.text
    assert (
        client.post("/api/zwidth", json={"element": "damping", "session": "nope"}).status_code
        == 404
    )


def test_a_real_paddle_sweep_runs_as_a_job(tmp_path: Path) -> None:
    import functools

    from hule_viz.analysis.zwidth import run_zwidth

    sweep = functools.partial(run_zwidth, cache_dir=tmp_path / "cache")
    client = TestClient(
        create_app(recordings_dir=tmp_path, zwidth=sweep), base_url="http://127.0.0.1"
    )
    body = {"element": "damping", "model": "paddle", "values": [0.0, 2.0]}
    jid = client.post("/api/zwidth", json=body).json()["job"]
    while (info := client.get(f"/api/jobs/{jid}").json())["status"] in ("queued", "running"):
        time.sleep(0.05)
    assert info["status"] == "done", info["error"]
    points = info["result"]["points"]
    assert [p["value"] for p in points] == [0.0, 2.0] and info["progress"] == 1.0
    assert points[1]["k_max"] > points[0]["k_max"] > 0  # damping widens the Z-width


def test_a_queued_job_cancelled_never_runs(tmp_path: Path) -> None:
    gate = threading.Event()
    ran: list[str] = []

    def blocking(element: str, **_: Any) -> Any:
        ran.append(element)
        gate.wait(10)
        return {"element": element, "points": []}

    client = TestClient(
        create_app(recordings_dir=tmp_path, zwidth=blocking), base_url="http://127.0.0.1"
    )
    first = client.post("/api/zwidth", json={"element": "mass"}).json()["job"]
    second = client.post("/api/zwidth", json={"element": "damping"}).json()["job"]
    assert client.get(f"/api/jobs/{second}").json()["status"] == "queued"
    assert client.post(f"/api/jobs/{second}/cancel").json()["status"] == "cancelled"
    gate.set()
    while client.get(f"/api/jobs/{first}").json()["status"] == "running":
        time.sleep(0.01)
    assert ran == ["mass"] and client.get(f"/api/jobs/{second}").json()["status"] == "cancelled"


# ---------------------------------------------------------------------------- bounds, threads
def test_session_cap_evicts_the_least_recently_used(tmp_path: Path) -> None:
    client = TestClient(
        create_app(recordings_dir=tmp_path, max_sessions=2), base_url="http://127.0.0.1"
    )
    a, b = (client.post("/api/sessions", json=QUICK).json()["id"] for _ in range(2))
    client.get(f"/api/sessions/{a}")  # a is now more recent than b
    c = client.post("/api/sessions", json=QUICK).json()["id"]
    assert client.get(f"/api/sessions/{b}").status_code == 404
    assert {s["id"] for s in client.get("/api/sessions").json()} == {a, c}


def test_parallel_runs_on_one_session_are_serialised(client: TestClient, sid: str) -> None:
    def run() -> int:
        return client.post(f"/api/sessions/{sid}/run", json={"duration": 0.2}).status_code

    threads = [threading.Thread(target=run) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    state = client.get(f"/api/sessions/{sid}").json()
    assert abs(state["t"] - 0.8) < 2e-3 and state["trace_rows"] == 800


def test_server_binds_localhost_and_8_clients_lose_no_update(tmp_path: Path) -> None:
    from hule_viz.cli import build_parser

    assert build_parser().parse_args(["api"]).host == "127.0.0.1"
    assert build_parser().parse_args(["serve"]).host == "127.0.0.1"
    runtime = LiveRuntime(Session(quick_cfg()), realtime=True)
    runtime.start()
    server = ApiServer(create_app(runtime, recordings_dir=tmp_path), port=0).start()
    assert server.host == "127.0.0.1"
    names = ["k_e", "b_e", "m_d", "f_d", "t_f", "gamma", "K_d", "B_d"]
    last: dict[str, Any] = {}
    errors: list[str] = []

    def client(name: str) -> None:
        with httpx.Client(base_url=server.url, timeout=10) as c:
            for i in range(15):
                value: Any = 1.0 + i if name not in ("K_d", "B_d") else [10.0 + i] * 6
                if name == "k_e":
                    value = 1000.0 + i
                r = c.patch("/api/sessions/live/params", json={name: value})
                if r.status_code != 200 or r.json()[name] != value:
                    errors.append(f"{name}: {r.status_code} {r.text[:100]}")
                last[name] = value
                if c.get("/api/sessions/live/trace", params={"seconds": 0.5}).status_code != 200:
                    errors.append("trace")

    try:
        threads = [threading.Thread(target=client, args=(n,)) for n in names]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        final = httpx.get(f"{server.url}/api/sessions/live/params").json()
    finally:
        server.stop()
        runtime.stop()
    assert errors == []
    assert {n: final[n] for n in names} == last


# ---------------------------------------------------------------------------- fuzz
JSON_LEAF = (
    st.none() | st.booleans() | st.integers(-(10**30), 10**30) | st.floats(allow_nan=True)
    | st.text(max_size=8) | st.sampled_from(["inf", "nan", "vdc", "mass", "square", "1e3"])
)  # fmt: skip
JSON_VALUE = st.recursive(JSON_LEAF, lambda c: st.lists(c, max_size=7) | st.dictionaries(
    st.text(max_size=4), c, max_size=3), max_leaves=12)  # fmt: skip
PATCH_KEYS = ["k_e", "b_e", "m_d", "element", "z_e", "f_d", "K_d", "B_d", "gamma", "t_f",
              "controller", "scenario"]  # fmt: skip


@settings(
    max_examples=4 * FUZZ_EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(body=st.dictionaries(st.sampled_from(PATCH_KEYS) | st.text(max_size=5), JSON_VALUE,
                            max_size=4))  # fmt: skip
def test_fuzz_patch_bodies_accept_exactly_what_the_parameter_table_accepts(
    client: TestClient, sid: str, body: dict[str, Any]
) -> None:
    text = json.dumps(body, allow_nan=True)  # NaN and Infinity tokens too
    r = client.patch(
        f"/api/sessions/{sid}/params", content=text, headers={"content-type": "application/json"}
    )
    assert r.status_code in (200, 422), r.text
    if r.status_code == 422:
        assert any(r.json()["message"].startswith(k) for k in body), (body, r.text)
        return
    for key, value in body.items():  # accepted: the table agrees, value by value
        v = math.inf if (key == "gamma" and value == "inf") else value
        try:
            validate_param(key, v)
        except ParamError as exc:
            pytest.fail(f"API accepted {key}={value!r} that the table refuses: {exc}")


def _on_loopback(app: Any) -> Any:
    """``app`` seen as reached at 127.0.0.1 (schemathesis' test client names another host,
    which the API's Host check refuses)."""

    async def shim(scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] == "http":
            kept = [(k, v) for k, v in scope["headers"] if k != b"host"]
            scope = {**scope, "headers": [*kept, (b"host", b"127.0.0.1")]}
        await app(scope, receive, send)

    return shim


def _schema_case_runner(
    op: Any, mode: Any, strategy: Any, tried: collections.Counter[tuple[str, str, int]],
    failures: list[str],
) -> Any:  # fmt: skip
    """A Hypothesis test that sends the cases of ``strategy`` and tallies the answers."""

    @settings(max_examples=FUZZ_EXAMPLES, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(case=strategy)
    def run(case: Any) -> None:
        body = case.body
        if op.path.endswith("/run") and isinstance(body, dict) and mode.value == "positive":
            d = body.get("duration")
            if isinstance(d, (int, float)) and not isinstance(d, bool) and d > 0.02:
                body["duration"] = 0.02  # keep the fuzz fast
        if op.path.endswith("/commands") and isinstance(body, dict):
            payload = body.get("payload")
            if isinstance(payload, dict):  # the same for commands that advance the session
                for key, cap in (("duration", 0.02), ("n", 20)):
                    v = payload.get(key)
                    if isinstance(v, (int, float)) and not isinstance(v, bool) and v > cap:
                        payload[key] = cap
        r = case.call(timeout=120)  # a loaded machine is slow, not wrong (default: 10 s)
        tried[(op.label, mode.value, r.status_code)] += 1
        if r.status_code >= 500:
            failures.append(f"{case.method} {case.formatted_path} {body!r}: {r.text[:300]}")
        elif r.status_code >= 400:
            assert "message" in json.loads(r.content), r.text
        try:  # every built-in check: declared status codes and schemas, Allow on 405, ...
            case.validate_response(r)
        except Exception as exc:  # a failed check
            failures.append(f"{case.method} {case.formatted_path} {body!r}: {str(exc)[:400]}")

    return run


@pytest.mark.slow
def test_fuzz_the_openapi_schema(app: FastAPI, client: TestClient, sid: str) -> None:
    """Schemathesis: positive and negative cases for every operation; no 5xx, ever, and every
    built-in check passes (the answer's status declared, its body matching the schema, a
    schema-valid request accepted, a schema-invalid one refused)."""
    schemathesis = pytest.importorskip("schemathesis")
    from hypothesis.errors import Unsatisfiable
    from schemathesis import GenerationMode

    schema = schemathesis.openapi.from_asgi("/openapi.json", _on_loopback(app))
    tried: collections.Counter[tuple[str, str, int]] = collections.Counter()
    failures: list[str] = []
    for result in schema.get_all_operations():
        op = result.ok()
        fixed: list[dict[str, str] | None] = [None]
        if "{sid}" in op.path:
            if client.get(f"/api/sessions/{sid}").status_code == 404:  # evicted or deleted
                sid = client.post("/api/sessions", json=QUICK).json()["id"]
            fixed = [{"sid": sid}, {"sid": "live"}, None]
        # an operation without parameters or body has no negative cases
        modes = [GenerationMode.POSITIVE]
        if op.path_parameters or op.query or op.body:
            modes.append(GenerationMode.NEGATIVE)
        for mode in modes:
            for path_parameters in fixed:
                strategy = op.as_strategy(generation_mode=mode, path_parameters=path_parameters)
                # Unsatisfiable: nothing negative to make (e.g. for a free-form string)
                with contextlib.suppress(Unsatisfiable):
                    _schema_case_runner(op, mode, strategy, tried, failures)()
    summary: dict[str, collections.Counter[int]] = collections.defaultdict(collections.Counter)
    for (label, kind, status), n in tried.items():
        summary[f"{label} [{kind}]"][status] += n
    report = "\n".join(f"{k}: {dict(v)}" for k, v in sorted(summary.items()))
    print(f"\nschema fuzz: {sum(tried.values())} requests\n{report}")
    assert not failures, failures[:5]
    assert sum(tried.values()) > 10 * FUZZ_EXAMPLES


def test_a_zwidth_job_takes_the_energy_and_resolutions_and_shows_bands(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A real sweep on the paddle: judged on the measured energy, coarse (10 %) then fine (5 %):
    its partial results carry each value's band, its result echoes the settings."""
    monkeypatch.setenv("HULE_VIZ_CACHE", str(tmp_path / "cache"))  # no result to reuse
    client = TestClient(create_app(recordings_dir=tmp_path), base_url="http://127.0.0.1")
    body = {"element": "damping", "values": [0.0, 1.0], "model": "paddle", "t_f": 2.0,
            "energy": "measured", "resolution": 0.05, "coarse": 0.1}  # fmt: skip
    r = client.post("/api/zwidth", json=body)
    assert r.status_code == 202, r.text
    jid = r.json()["job"]
    resolutions: set[float] = set()
    deadline = time.monotonic() + 300
    while (info := client.get(f"/api/jobs/{jid}").json())["status"] in ("queued", "running"):
        for band in (info.get("result") or {}).get("bands", []):
            resolutions.add(float(band["resolution"]))
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert info["status"] == "done", info
    settings = info["result"]["settings"]
    assert settings["energy"] == "measured" and settings["rel_tol"] == 0.05
    assert settings["coarse"] == 0.1
    assert resolutions == {0.1, 0.05}, resolutions  # the coarse pass, then the fine one
    bad = client.post("/api/zwidth", json={**body, "energy": "kinetic"})
    assert bad.status_code == 422 and bad.json()["message"].startswith("energy")
