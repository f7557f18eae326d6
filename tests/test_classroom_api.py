"""Classroom mode's HTTP API: tokens and roles on every route, the join and its lockout, a
student's sandbox and quotas, the teacher's controls, and the gate's checks (Host, Origin, body
size, rate limits) in classroom and loopback mode alike."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from hule_viz.config import SessionConfig
from hule_viz.presets import get_preset
from hule_viz.server.api import create_app
from hule_viz.server.classroom import Classroom
from hule_viz.server.classroom.access import OPEN, PAGES
from hule_viz.server.jobs import PoolFullError
from hule_viz.server.runtime import LiveRuntime
from hule_viz.session import Session

LOCAL = "http://127.0.0.1"
CODE = "ABC234"
BURST = (2.0, 10)
"""The write rate limit of the gate tests (per second, burst): a burst faster than 2/s from
one token is refused, however slow the machine runs the test (the default is 20/s, 40)."""


class Boxes:
    """The part of ClientSessions the classroom and the API use: owned sandboxes (paused
    thread runtimes, no page)."""

    def __init__(self, limit: int = 3) -> None:
        self.limit = limit
        self.slots: dict[str, LiveRuntime] = {}
        self.owner: dict[str, str] = {}
        self.n = 0

    def reserve(self, owner: str, label: str = "") -> str:
        for sid, o in self.owner.items():
            if o == owner:
                return sid
        if len(self.slots) >= self.limit:
            raise PoolFullError(f"every sandbox is in use ({self.limit} of {self.limit})")
        self.n += 1
        sid = f"live-{self.n}"
        rt = LiveRuntime(
            Session(SessionConfig(t_reg=0.2, t_f=1.0), live=True), start_paused=True,
            process=False,
        )  # fmt: skip
        rt.start()
        self.slots[sid], self.owner[sid] = rt, owner
        return sid

    def free(self, sid: str) -> bool:
        rt = self.slots.pop(sid, None)
        self.owner.pop(sid, None)
        if rt is not None:
            rt.stop()
        return rt is not None

    def runtimes(self) -> dict[str, Any]:
        return dict(self.slots)

    def sessions(self) -> list[dict[str, Any]]:
        return [{"id": sid, "client": None} for sid in self.slots]

    def close(self) -> None:
        for sid in list(self.slots):
            self.free(sid)


@pytest.fixture
def room(tmp_path: Path) -> Iterator[tuple[Classroom, Boxes]]:
    boxes = Boxes()
    r = Classroom(join_code=CODE, audit_path=tmp_path / "audit.jsonl")
    r.sandboxes = boxes
    r.urls.update(url="http://127.0.0.1:8080", viser_port=8080,
                  join_url=f"http://127.0.0.1:8000/join?code={CODE}")  # fmt: skip
    yield r, boxes
    boxes.close()


@pytest.fixture
def client(room: tuple[Classroom, Boxes], tmp_path: Path) -> TestClient:
    r, boxes = room
    app = create_app(None, recordings_dir=tmp_path / "rec", clients=boxes, room=r)
    c = TestClient(app, base_url=LOCAL)
    c.fastapi = app  # type: ignore[attr-defined]
    return c


def _auth(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def _join(client: TestClient, name: str) -> tuple[str, str]:
    r = client.post("/api/classroom/join", json={"code": CODE, "name": name})
    assert r.status_code == 200, r.text
    return r.json()["token"], r.json()["session"]


def _routes(client: TestClient) -> list[tuple[str, str]]:
    """Every (method, path) of the OpenAPI schema, with ids filled in."""
    out = []
    for path, ops in client.fastapi.openapi()["paths"].items():  # type: ignore[attr-defined]
        filled = path.replace("{sid}", "live-1").replace("{job}", "j1").replace("{rid}", "r1")
        out += [(m.upper(), filled) for m in ops if m in ("get", "post", "put", "patch", "delete")]
    return out


def test_every_route_but_health_and_the_join_needs_a_token(client: TestClient) -> None:
    routes = _routes(client)
    assert len(routes) > 25
    checked = 0
    for method, path in routes:
        r = client.request(method, path)
        if (method, path) in OPEN:
            assert r.status_code != 401, (method, path)
            continue
        checked += 1
        assert r.status_code == 401, (method, path, r.status_code)
        assert "Authorization: Bearer" in r.json()["message"]
    assert checked == len(routes) - 2  # health (GET), the join (POST)
    assert client.get("/join").status_code == 200  # the join form (no schema entry)
    assert client.get("/api/health").status_code == 200
    assert client.get("/docs").status_code == 401 and client.get("/openapi.json").status_code == 401
    for page in PAGES:  # the teacher's and projector's pages check the token they are given
        assert client.get(page).status_code == 401
        assert client.get(page, params={"token": "nonsense"}).status_code == 401


def test_a_student_drives_only_their_sandbox(client: TestClient, room: Any) -> None:
    r, boxes = room
    ada, sid_a = _join(client, "Ada")
    bob, sid_b = _join(client, "Bob")
    assert sid_a != sid_b and set(boxes.slots) == {sid_a, sid_b}
    ok = client.patch(f"/api/sessions/{sid_a}/params", json={"k_e": 1234.0}, headers=_auth(ada))
    assert ok.status_code == 200 and ok.json()["k_e"] == 1234.0
    other = client.patch(f"/api/sessions/{sid_b}/params", json={"k_e": 99.0}, headers=_auth(ada))
    assert other.status_code == 403 and "not yours" in other.json()["message"]
    assert client.get(f"/api/sessions/{sid_b}", headers=_auth(ada)).status_code == 403
    assert boxes.slots[sid_b].state()["params"]["k_e"] != 99.0
    # the listing shows a student their own sandbox only
    assert [s["id"] for s in client.get("/api/sessions", headers=_auth(ada)).json()] == [sid_a]
    # teacher-only routes: 403 naming what is needed
    for method, path, body in (
        ("GET", "/api/classroom/students", None),
        ("POST", "/api/classroom/push", {"preset": "default"}),
        ("POST", "/api/classroom/lock", {"locked": True}),
        ("PUT", "/api/classroom/projector", {"session": sid_a}),
        ("DELETE", f"/api/classroom/sandboxes/{sid_b}", None),
        ("POST", "/api/sessions", {}),
        ("GET", "/api/classroom/audit", None),
    ):
        resp = client.request(method, path, json=body, headers=_auth(ada))
        assert resp.status_code == 403, (method, path, resp.text)
        assert "teacher" in resp.json()["message"]
    me = client.get("/api/classroom/me", headers=_auth(bob)).json()
    assert me == {"role": "student", "name": "Bob", "session": sid_b, "locked": False,
                  "projected": None}  # fmt: skip
    # the teacher sees both on the dashboard's rows
    rows = client.get("/api/classroom/students", headers=_auth(r.teacher.token)).json()
    assert [(x["name"], x["session"]) for x in rows] == [("Ada", sid_a), ("Bob", sid_b)]
    assert rows[0]["k_e"] == 1234.0 and rows[0]["light"]["state"] in ("passive", "active")


def test_a_student_quotas_runs_recordings_and_sweeps(client: TestClient, room: Any) -> None:
    ada, sid = _join(client, "Ada")
    h = _auth(ada)
    long = client.post(f"/api/sessions/{sid}/run", json={"duration": 120.0}, headers=h)
    assert long.status_code == 403 and long.json()["message"].startswith("duration:")
    cmd = {"kind": "run_for", "payload": {"duration": 100.0}}
    assert client.post(f"/api/sessions/{sid}/commands", json=cmd, headers=h).status_code == 403
    first = client.post(f"/api/sessions/{sid}/recording", json={"name": "ada1"}, headers=h)
    assert first.status_code == 201, first.text
    second = client.post(f"/api/sessions/{sid}/recording", json={"name": "ada2"}, headers=h)
    assert second.status_code == 409 and "at a time" in second.json()["message"]
    assert client.delete(f"/api/sessions/{sid}/recording", headers=h).status_code == 200
    listed = client.get("/api/recordings", headers=h).json()
    assert [x["file"].split(".")[0] for x in listed] == ["ada1"]
    sweep = {"element": "damping", "values": [1.0], "session": "live-99", "workers": 1}
    assert client.post("/api/zwidth", json=sweep, headers=h).status_code == 403
    sweep.update(session=sid, workers=2)
    r = client.post("/api/zwidth", json=sweep, headers=h)
    assert r.status_code == 403 and r.json()["message"].startswith("workers:")


def test_the_teacher_pushes_a_preset_to_all_locks_and_frees(client: TestClient, room: Any) -> None:
    r, boxes = room
    t = _auth(r.teacher.token)
    ada, sid_a = _join(client, "Ada")
    _bob, sid_b = _join(client, "Bob")
    preset = get_preset("virtual_damping")
    pushed = client.post("/api/classroom/push", json={"preset": "virtual_damping"}, headers=t)
    assert pushed.status_code == 200, pushed.text
    assert sorted(pushed.json()["applied"]) == [sid_a, sid_b] and pushed.json()["failed"] == {}
    for sid in (sid_a, sid_b):
        params = boxes.slots[sid].state()["params"]
        for k in ("k_e", "element", "b_e"):
            if k in preset["params"]:
                assert params[k] == preset["params"][k], (sid, k)
    bad = client.post("/api/classroom/push", json={"preset": "nope"}, headers=t)
    assert bad.status_code == 422 and "valid:" in bad.json()["message"]
    # lock: the students' writes are refused, the teacher's are not
    assert client.post("/api/classroom/lock", json={"locked": True}, headers=t).status_code == 200
    locked = client.patch(f"/api/sessions/{sid_a}/params", json={"k_e": 800.0}, headers=_auth(ada))
    assert locked.status_code == 403 and locked.json()["message"].startswith("locked:")
    assert client.patch(f"/api/sessions/{sid_a}/params", json={"k_e": 800.0},
                        headers=t).status_code == 200  # fmt: skip
    client.post("/api/classroom/lock", json={"locked": False}, headers=t)
    assert client.patch(f"/api/sessions/{sid_a}/params", json={"k_e": 900.0},
                        headers=_auth(ada)).status_code == 200  # fmt: skip
    assert client.post("/api/classroom/reset", json={}, headers=t).json()["failed"] == {}
    # the projector reads the session on the projector only
    p = _auth(r.projector.token)
    assert client.get(f"/api/sessions/{sid_a}", headers=p).status_code == 403
    assert client.put("/api/classroom/projector", json={"session": sid_a},
                      headers=t).status_code == 200  # fmt: skip
    assert client.get(f"/api/sessions/{sid_a}", headers=p).status_code == 200
    assert client.get(f"/api/sessions/{sid_b}", headers=p).status_code == 403
    assert client.post(f"/api/sessions/{sid_a}/reset", headers=p).status_code == 403
    # free: the loop stops, the student's token stops working
    assert client.delete(f"/api/classroom/sandboxes/{sid_a}", headers=t).status_code == 204
    assert sid_a not in boxes.slots
    assert client.get("/api/classroom/me", headers=_auth(ada)).status_code == 401
    # who changed what: JSON lines
    lines = [json.loads(x) for x in r.audit.path.read_text().splitlines()]
    assert any(e["action"] == "POST /api/classroom/push" and e["who"] == "teacher"
               and e["status"] == 200 for e in lines)  # fmt: skip
    assert any(e["action"] == f"PATCH /api/sessions/{sid_a}/params" and e["who"] == "Ada"
               and e["status"] == 403 for e in lines)  # fmt: skip


def test_ten_wrong_codes_lock_the_address_out(client: TestClient) -> None:
    for i in range(9):
        r = client.post("/api/classroom/join", json={"code": "ZZZZZZ", "name": "Eve"})
        assert r.status_code == 403, (i, r.text)
        assert f"{9 - i} tries left" in r.json()["message"]
    r = client.post("/api/classroom/join", json={"code": "ZZZZZZ", "name": "Eve"})
    assert r.status_code == 429 and int(r.headers["Retry-After"]) > 0
    # locked out: even the right code is refused from this address
    r = client.post("/api/classroom/join", json={"code": CODE, "name": "Eve"})
    assert r.status_code == 429 and "locked out" in r.json()["message"]


def test_the_sandboxes_run_out(client: TestClient, room: Any) -> None:
    for name in ("A", "B", "C"):
        _join(client, name)
    r = client.post("/api/classroom/join", json={"code": CODE, "name": "D"})
    assert r.status_code == 409 and "free one" in r.json()["message"]


@pytest.fixture(params=["classroom", "loopback"])
def any_mode(
    request: Any, room: Any, tmp_path: Path
) -> Iterator[tuple[TestClient, dict[str, str]]]:
    """The gate's checks hold in both modes (with the teacher's token in classroom mode)."""
    if request.param == "classroom":
        r, boxes = room
        app = create_app(None, recordings_dir=tmp_path / "rec", clients=boxes, room=r,
                         write_rate=BURST)  # fmt: skip
        c = TestClient(app, base_url=LOCAL)
        _join(c, "Ada")
        yield c, _auth(r.teacher.token)
        return
    rt = LiveRuntime(Session(SessionConfig(t_reg=0.2, t_f=1.0)), start_paused=True, process=False)
    rt.start()
    try:
        app = create_app(rt, recordings_dir=tmp_path / "rec", write_rate=BURST)
        c = TestClient(app, base_url=LOCAL)
        yield c, {}
    finally:
        rt.stop()


def _sid(c: TestClient, h: dict[str, str]) -> str:
    return str(c.get("/api/sessions", headers=h).json()[0]["id"])


def test_host_origin_body_and_rate_checks_in_every_mode(any_mode: Any) -> None:
    c, h = any_mode
    sid = _sid(c, h)
    # another host name (DNS rebinding): refused
    r = c.get("/api/health", headers={"Host": "evil.example"})
    assert r.status_code == 400 and r.json()["message"].startswith("Host:")
    assert c.get("/api/health", headers={"Host": "localhost:8000"}).status_code == 200
    # a body-less POST from another site: refused, the session untouched
    r = c.post(f"/api/sessions/{sid}/reset", headers={**h, "Origin": "http://evil.example"})
    assert r.status_code == 403 and r.json()["message"].startswith("Origin:")
    r = c.post(f"/api/sessions/{sid}/reset", headers={**h, "Sec-Fetch-Site": "cross-site"})
    assert r.status_code == 403
    ok = c.post(f"/api/sessions/{sid}/reset", headers={**h, "Origin": "http://127.0.0.1:8080"})
    assert ok.status_code == 200, ok.text
    # a 1 MB body: 413, with a length and chunked alike
    big = b'{"k_e": 1000.0, "pad": "' + b"x" * 1_000_000 + b'"}'
    hj = {**h, "Content-Type": "application/json"}
    assert c.patch(f"/api/sessions/{sid}/params", content=big, headers=hj).status_code == 413
    chunks = (big[i : i + 65536] for i in range(0, len(big), 65536))
    assert c.patch(f"/api/sessions/{sid}/params", content=chunks, headers=hj).status_code == 413

    # a burst of PATCHes (empty ones: no waiting for the loop): some 429 with Retry-After
    answers = []
    for _ in range(40):
        r = c.patch(f"/api/sessions/{sid}/params", json={}, headers=h)
        answers.append((r.status_code, r.headers.get("Retry-After")))
    codes = [code for code, _ in answers]
    assert set(codes) <= {200, 429} and codes[:5] == [200] * 5, codes
    assert 429 in codes and all(int(ra or 0) >= 1 for code, ra in answers if code == 429)


def test_405_lists_every_method_of_the_path(any_mode: Any) -> None:
    c, h = any_mode
    for path, methods in (("/api/sessions", "GET, POST"), ("/api/sessions/x", "DELETE, GET"),
                          ("/api/sessions/x/recording", "DELETE, POST"),
                          ("/api/zwidth", "GET, POST")):  # fmt: skip
        r = c.options(path, headers=h)
        assert r.status_code == 405 and r.headers["allow"] == methods, (path, r.headers)
