"""The HTTP API on the command model and the parameter table: plant profiles and overrides at
session creation, GET /api/plant, the generic command route, schemas built from the table."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from hule_viz.config import SessionConfig
from hule_viz.params import TABLE, live_params
from hule_viz.plant_config import PLANT_PROFILES, make_plant_config, plant_fields
from hule_viz.server.api import create_app
from hule_viz.server.runtime import LiveRuntime
from hule_viz.session import Session

QUICK = {"controller": "impedance", "t_f": 0.2, "t_reg": 0.2}


@pytest.fixture
def rt() -> Iterator[LiveRuntime]:
    cfg = SessionConfig(controller="impedance", t_f=0.2, t_reg=0.2).validate()
    runtime = LiveRuntime(Session(cfg), realtime=True, start_paused=True)
    runtime.start()
    yield runtime
    runtime.stop()


@pytest.fixture
def client(tmp_path: Path, rt: LiveRuntime) -> TestClient:
    return TestClient(
        create_app(rt, recordings_dir=tmp_path / "recordings"), base_url="http://127.0.0.1"
    )


@pytest.fixture
def sid(client: TestClient) -> str:
    r = client.post("/api/sessions", json=QUICK)
    assert r.status_code == 201, r.text
    return str(r.json()["id"])


# ---------------------------------------------------------------------------- plant
def test_get_plant_lists_the_profiles_and_every_field(client: TestClient) -> None:
    table = client.get("/api/plant").json()
    assert set(table["profiles"]) == set(PLANT_PROFILES)
    assert set(table["fields"]) == set(plant_fields())
    assert table["fields"]["delay"]["range"] == plant_fields()["delay"]["range"]
    assert table["profiles"]["ideal"]["delay"] == make_plant_config("ideal").delay


def test_a_session_on_a_plant_profile_with_overrides(client: TestClient) -> None:
    r = client.post("/api/sessions", json={**QUICK, "plant": "ideal", "plant_set": {"delay": 3}})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    pool = client.app.state.ctx.sessions.pool  # type: ignore[attr-defined]
    cfg = pool.get(sid).session.cfg
    assert cfg.plant.profile == "ideal" and cfg.plant.delay == 3
    assert client.post(f"/api/sessions/{sid}/run", json={"duration": 0.05}).status_code == 200


@pytest.mark.parametrize(
    ("body", "named", "says"),
    [
        ({"plant": "robot"}, "plant", "ideal"),
        ({"plant": 3}, "plant", ""),
        ({"plant_set": {"delay": 1000}}, "plant_set.delay", "[0, 100]"),
        ({"plant_set": {"delay": -1}}, "plant_set.delay", "range"),
        ({"plant_set": {"tau_a": "x"}}, "plant_set.tau_a", ""),
        ({"plant_set": {"nope": 1.0}}, "plant_set.nope", "valid"),
        ({"plant_set": 5}, "plant_set", ""),
        ({"plant_set": {"T": float("nan")}}, "plant_set", ""),
        ({"delay": 1000}, "delay", "[0, 100]"),
    ],
)
def test_bad_plants_are_422_naming_the_field(
    client: TestClient, body: dict, named: str, says: str
) -> None:
    import json

    r = client.post(
        "/api/sessions",
        content=json.dumps({**QUICK, **body}, allow_nan=True),
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 422, r.text
    message = r.json()["message"]
    assert message.startswith(named), message
    assert says in message, message


# ---------------------------------------------------------------------------- the table
def test_the_schemas_are_the_table(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()["components"]["schemas"]
    assert set(spec["ParamsPatch"]["properties"]) == set(live_params())
    create = spec["SessionCreate"]["properties"]
    for name in ("plant", "plant_set", "delay", "seed", "model", "k_e", "K_d"):
        assert name in create, name
    b_e = spec["ParamsPatch"]["properties"]["b_e"]
    assert b_e["maximum"] == TABLE["b_e"].hi and TABLE["b_e"].unit in b_e["description"]


def test_every_live_parameter_patches_headless_and_live(client: TestClient, sid: str) -> None:
    # a parameter the old hand-written schema did not list: it arrives through the table
    for who in (sid, "live"):
        r = client.patch(f"/api/sessions/{who}/params", json={"tdpa_alpha_max": 12.5})
        assert r.status_code == 200, r.text
        assert r.json()["tdpa_alpha_max"] == 12.5
        assert client.get(f"/api/sessions/{who}/params").json()["tdpa_alpha_max"] == 12.5


# ---------------------------------------------------------------------------- commands
@pytest.mark.parametrize("target", ["headless", "live"])
def test_commands_drive_both_kinds_of_session_alike(
    client: TestClient, sid: str, target: str
) -> None:
    who = sid if target == "headless" else "live"
    r = client.post(f"/api/sessions/{who}/commands", json={"kind": "step", "payload": {"n": 20}})
    assert r.status_code == 200, r.text
    assert abs(r.json()["state"]["t"] - 0.02) < 1e-9
    r = client.post(
        f"/api/sessions/{who}/commands",
        json={"kind": "set_hand_target", "payload": {"target": [0.3, 0.0, 0.1], "stiffness": 50}},
    )
    assert r.status_code == 200, r.text
    assert r.json()["result"]["target"] == [0.3, 0.0, 0.1]
    r = client.post(
        f"/api/sessions/{who}/commands", json={"kind": "set_params", "payload": {"k_e": 777.0}}
    )
    assert r.status_code == 200 and client.get(f"/api/sessions/{who}/params").json()["k_e"] == 777
    r = client.post(f"/api/sessions/{who}/commands", json={"kind": "reset"})
    assert r.status_code == 200 and r.json()["state"]["t"] == 0.0


@pytest.mark.parametrize(
    ("body", "named"),
    [
        ({"kind": "jump"}, "kind"),
        ({"kind": "step", "payload": {"n": 0}}, "payload.n"),
        ({"kind": "step", "payload": {"m": 1}}, "payload.m"),
        ({"kind": "set_params", "payload": {"k_e": -5}}, "payload.k_e"),
        ({"kind": "set_params", "payload": {"seed": 1}}, "payload.seed"),
        ({"kind": "set_hand_target", "payload": {"target": [9, 0, 0]}}, "payload.target"),
        ({"kind": "run_for", "payload": {"duration": "x"}}, "payload.duration"),
        ({"kind": "step", "payload": [1]}, "payload"),
    ],
)
@pytest.mark.parametrize("target", ["headless", "live"])
def test_bad_commands_are_422_naming_the_argument(
    client: TestClient, sid: str, target: str, body: dict, named: str
) -> None:
    who = sid if target == "headless" else "live"
    before = client.get(f"/api/sessions/{who}").json()
    r = client.post(f"/api/sessions/{who}/commands", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["message"].startswith(named), r.text
    after = client.get(f"/api/sessions/{who}").json()
    assert (after["t"], after["params"]) == (before["t"], before["params"])


def test_a_headless_plant_change_rebuilds_the_session(client: TestClient, sid: str) -> None:
    client.post(f"/api/sessions/{sid}/run", json={"duration": 0.05})
    r = client.post(
        f"/api/sessions/{sid}/commands",
        json={"kind": "set_options", "payload": {"plant_set": {"delay": 2}}},
    )
    assert r.status_code == 200, r.text
    pool = client.app.state.ctx.sessions.pool  # type: ignore[attr-defined]
    session = pool.get(sid).session
    assert session.cfg.plant.delay == 2 and session.trace.max_rows == pool.trace_rows
    assert r.json()["state"]["t"] == 0.0


# ---------------------------------------------------------------------------- the CLI's plant
def test_the_api_and_serve_commands_take_a_plant(tmp_path: Path) -> None:
    from hule_viz.cli import build_parser, main
    from hule_viz.cli.serve import _base_config

    args = build_parser().parse_args(["api", "--plant", "able", "--plant-set", "delay=2"])
    base = _base_config(args)
    assert (base.plant.profile, base.plant.delay) == ("able", 2)
    client = TestClient(create_app(recordings_dir=tmp_path, base=base), base_url="http://127.0.0.1")
    sid = client.post("/api/sessions", json=QUICK).json()["id"]
    pool = client.app.state.ctx.sessions.pool  # type: ignore[attr-defined]
    assert pool.get(sid).session.cfg.plant.profile == "able"
    # bad plants stop the command before any server starts (exit 2, naming the field)
    assert main(["api", "--plant", "robot"]) == 2
    assert main(["serve", "--plant-set", "delay=1000", "--api-port", "0"]) == 2


def test_a_full_pool_is_409_not_a_bad_parameter(tmp_path: Path) -> None:
    client = TestClient(
        create_app(recordings_dir=tmp_path, max_sessions=1), base_url="http://127.0.0.1"
    )
    sid = client.post("/api/sessions", json=QUICK).json()["id"]
    assert client.post(f"/api/sessions/{sid}/recording", json={}).status_code == 201
    r = client.post("/api/sessions", json=QUICK)  # the one session is recorded: not evicted
    assert r.status_code == 409 and "DELETE one first" in r.json()["message"]
    client.delete(f"/api/sessions/{sid}/recording")
