"""``hule-viz serve --classroom`` from the command line, on loopback: its one JSON line, the
teacher's token working, the join over HTTP; and a bind beyond loopback refused without it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

import httpx
import pytest
from _net import free_port

from hule_viz.cli import main


@pytest.mark.parametrize(
    "argv",
    [["serve", "--host", "0.0.0.0", "--api-port", "0"], ["serve", "--host", "192.0.2.7"],
     ["api", "--host", "0.0.0.0"]],
)  # fmt: skip
def test_a_bind_beyond_loopback_without_the_classroom_is_refused(
    argv: list[str], capsys: Any
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "host:" in err and "--classroom" in err and "127.0.0.1" in err


def test_a_bad_join_code_is_refused(capsys: Any) -> None:
    assert main(["serve", "--classroom", "--join-code", "ABC10O", "--api-port", "0"]) == 2
    assert "join_code" in capsys.readouterr().err


def test_serve_classroom_json_and_a_join(tmp_path: Any) -> None:
    port, api_port = free_port(), free_port()
    audit = tmp_path / "audit.jsonl"
    cmd = [sys.executable, "-m", "hule_viz.cli", "serve", "--classroom", "--json", "--port",
           str(port), "--api-port", str(api_port), "--audit", str(audit), "--max-clients", "2",
           "--join-code", "XYZ789"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip
    try:
        assert proc.stdout is not None
        info = json.loads(proc.stdout.readline())
        assert {"url", "api_url", "lan_urls", "join_code", "teacher_token", "teacher_url"} <= set(
            info
        )
        assert info["join_code"] == "XYZ789" and info["lan_urls"] == []  # a loopback bind
        assert len(info["teacher_token"]) >= 32 and info["teacher_token"] in info["teacher_url"]
        api = info["api_url"]
        assert httpx.get(f"{api}/api/health").status_code == 200
        assert httpx.get(f"{api}/api/sessions").status_code == 401
        j = httpx.post(f"{api}/api/classroom/join", json={"code": "xyz789", "name": "Ada"})
        assert j.status_code == 200 and j.json()["session"] == "live-1"
        assert "hule_student=" in j.headers["set-cookie"] and "HttpOnly" in j.headers["set-cookie"]
        t = {"Authorization": f"Bearer {info['teacher_token']}"}
        rows = httpx.get(f"{api}/api/classroom/students", headers=t).json()
        assert [r["name"] for r in rows] == ["Ada"]
        assert httpx.get(info["teacher_url"]).status_code == 200
        page = httpx.get(info["url"], follow_redirects=False)
        assert page.status_code == 302 and page.headers["location"].endswith("code=XYZ789")
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    events = [json.loads(x)["action"] for x in audit.read_text().splitlines()]
    assert "join" in events
