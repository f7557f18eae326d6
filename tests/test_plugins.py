"""Controller plug-ins: a controller from a distribution on ``sys.path``, entry point only.

The fixture writes a distribution the way ``pip install`` leaves one (a package and its
``*.dist-info/entry_points.txt`` declaring ``jtpd`` in the group ``hule_viz.controllers``) into
a temporary folder; every check runs in a fresh interpreter with that folder on
``PYTHONPATH``, so nothing in hule_viz names the plug-in. The controller is the one of
``examples/plugin_controller``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hule_viz.control import (
    ControllerLoadError,
    UnknownController,
    controller_names,
    make_controller,
    register_controller,
    unregister_controller,
)
from hule_viz.params import TABLE, validate_param

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "plugin_controller"
TIMEOUT_S = 300


def _distribution(site: Path, name: str, version: str, entry_points: str) -> None:
    info = site / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[hule_viz.controllers]\n{entry_points}\n")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding the example plug-in as an installed distribution."""
    root = tmp_path_factory.mktemp("site")
    shutil.copytree(EXAMPLE / "src" / "hule_pd_example", root / "hule_pd_example")
    _distribution(root, "hule-pd-example", "0.1.0", "jtpd = hule_pd_example:make_jtpd")
    return root


@pytest.fixture(scope="module")
def broken_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A distribution whose entry point names a module that does not exist."""
    root = tmp_path_factory.mktemp("broken")
    _distribution(root, "hule-broken-example", "0.2.0", "wobbly = hule_no_such_module:make")
    return root


def _env(site: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _cli(site: Path, *args: str, ok: bool = True) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(
        [sys.executable, "-m", "hule_viz.cli", *args],
        env=_env(site),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )
    if ok:
        assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def _python(site: Path, code: str) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=_env(site),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


# ---------------------------------------------------------------------------- the CLI
def test_controllers_lists_the_plugin_with_its_package(site: Path) -> None:
    out = json.loads(_cli(site, "controllers", "--json").stdout)
    rows = {r["name"]: r for r in out["controllers"]}
    assert rows["vdc"]["package"] == "hule_viz" and rows["vdc"]["entry_point"] == ""
    jtpd = rows["jtpd"]
    assert jtpd["package"] == "hule-pd-example" and jtpd["version"] == "0.1.0"
    assert jtpd["entry_point"] == "jtpd = hule_pd_example:make_jtpd"
    assert jtpd["loaded"] and not jtpd["error"] and not jtpd["hidden"]
    assert out["problems"] == []


def test_run_record_and_replay_the_plugin(site: Path, tmp_path: Path) -> None:
    help_text = _cli(site, "run", "--help").stdout
    assert "jtpd" in help_text  # the flag's choices come from the registry
    run = json.loads(_cli(site, "run", "--controller", "jtpd", "--duration", "2", "--json").stdout)
    assert run["controller"] == "jtpd" and not run["diverged"]
    assert run["rms"]["e_pz_mm"] < 50.0  # it tracks: a PD with gravity compensation
    rec = tmp_path / "jtpd.mcap"
    _cli(site, "record", "--controller", "jtpd", "--duration", "1", "--out", str(rec), "--json")
    replay = json.loads(_cli(site, "replay", str(rec), "--json").stdout)
    assert replay["exact"] and replay["rows"] == 1000
    table = json.loads(_cli(site, "compare", "--controllers", "jtpd", "--json").stdout)
    (row,) = table["rows"]
    assert row["controller"] == "jtpd" and row["label"] == "jtpd" and not row["diverged"]


def test_zwidth_sweeps_the_plugin_on_the_serial_path(site: Path, tmp_path: Path) -> None:
    out = _python(
        site,
        """
        from hule_viz import Session, SessionConfig
        from hule_viz.batch.support import unsupported_reason
        print(unsupported_reason(Session(SessionConfig(controller="jtpd"), channels=False)))
        """,
    )
    assert "controller 'jtpd'" in out  # the lockstep batch leaves it to the serial path
    args = ("zwidth", "--controller", "jtpd", "--element", "damping", "--values", "5",
            "--tf", "1", "--checks", "0", "--workers", "1", "--no-cache",
            "--cache-dir", str(tmp_path), "--json")  # fmt: skip
    z = json.loads(_cli(site, *args).stdout)
    assert z["controller"] == "jtpd" and z["trials"] > 0
    (point,) = z["points"]
    assert 1e3 < point["k_max"] < 1e5 and not point["capped"]  # a boundary, found by bisection


def test_api_and_page_offer_the_plugin_and_draw_its_channels(site: Path, tmp_path: Path) -> None:
    out = _python(
        site,
        f"""
        import contextlib, io, json, socket
        import viser
        from fastapi.testclient import TestClient
        from hule_viz import Session, SessionConfig
        from hule_viz.server.api import create_app
        from hule_viz.server.runtime import LiveRuntime
        from hule_viz.server.viewer import LiveViewer

        cfg = SessionConfig(controller="jtpd")
        rt = LiveRuntime(Session(cfg, live=True), realtime=False, start_paused=True)
        rt.start()
        app = create_app(rt, recordings_dir={str(tmp_path)!r})
        c = TestClient(app, base_url="http://127.0.0.1")
        out = {{"health": c.get("/api/health").json()["controllers"]}}
        r = c.post("/api/sessions", json={{"controller": "jtpd", "t_f": 0.2, "t_reg": 0.2}})
        sid = r.json()["id"]
        run = c.post(f"/api/sessions/{{sid}}/run", json={{"duration": 0.5}}).json()
        out["rows"] = run["state"]["trace_rows"]
        trace = c.get(f"/api/sessions/{{sid}}/trace", params={{"seconds": 0.1}}).json()
        out["columns"] = trace["columns"]
        bad = c.post("/api/sessions", json={{"controller": "nosuch"}})
        out["bad"] = [bad.status_code, bad.text]
        s = socket.socket(); s.bind(("127.0.0.1", 0)); port = s.getsockname()[1]; s.close()
        with contextlib.redirect_stdout(io.StringIO()):
            server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        v = LiveViewer(rt, server)
        v.start()
        out["page"] = list(v.controls.dropdowns["controller"].options)
        rt.submit("run_for", duration=2.5).result(timeout=120)
        v.subsystems.update()
        out["subsystems"] = v.subsystems.html_flows.content
        v.stop()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        rt.stop()
        print(json.dumps(out))
        """,
    )
    got = json.loads(out.strip().splitlines()[-1])
    assert "jtpd" in got["health"] and "vdc" in got["health"]
    assert got["rows"] == 500
    assert {"pd_f_x", "pd_f_y", "pd_f_z"} <= set(got["columns"])  # its channels are traced
    assert got["bad"][0] == 422 and "controller" in got["bad"][1]
    assert "jtpd" in got["page"] and "vdc" in got["page"]
    for words in ("jtpd: its trace channels", "pd_f_x", "pd_f_z", " N</span>"):
        assert words in got["subsystems"], (words, got["subsystems"])  # drawn on the page


# ---------------------------------------------------------------------------- errors
def test_a_broken_plugin_is_an_error_naming_package_and_entry_point(broken_site: Path) -> None:
    proc = _cli(broken_site, "run", "--controller", "wobbly", "--duration", "0.1", ok=False)
    assert proc.returncode == 2
    for words in ("wobbly", "hule-broken-example", "wobbly = hule_no_such_module:make",
                  "hule_viz.controllers", "ModuleNotFoundError"):  # fmt: skip
        assert words in proc.stderr, (words, proc.stderr)
    listing = _cli(broken_site, "controllers", "--json", ok=False)
    assert listing.returncode == 2  # never a silently missing choice
    row = {r["name"]: r for r in json.loads(listing.stdout)["controllers"]}["wobbly"]
    assert row["package"] == "hule-broken-example" and "ModuleNotFoundError" in row["error"]
    ok = _cli(broken_site, "run", "--controller", "impedance", "--duration", "0.1", "--json")
    assert json.loads(ok.stdout)["controller"] == "impedance"  # the others still run


def test_an_unknown_controller_lists_the_valid_names(site: Path) -> None:
    for args in (("run", "--controller", "nosuch"), ("compare", "--controllers", "vdc,nosuch")):
        proc = _cli(site, *args, ok=False)
        assert proc.returncode == 2
        assert "controller" in proc.stderr and "jtpd" in proc.stderr and "vdc" in proc.stderr


# ---------------------------------------------------------------------------- in process
class _Bare:
    name = "bare"


def test_register_in_code_updates_the_table_and_checks_the_protocol() -> None:
    assert "bare" not in controller_names()
    register_controller("bare", lambda robot, cfg: _Bare(), doc="lacks every method")
    try:
        assert "bare" in TABLE["controller"].choices
        assert validate_param("controller", "bare") == "bare"
        with pytest.raises(ControllerLoadError, match="lacks reset, compute"):
            make_controller("bare", None, None)  # type: ignore[arg-type]
        with pytest.raises(ControllerLoadError, match="registered twice"):
            register_controller("bare", lambda robot, cfg: _Bare())
    finally:
        unregister_controller("bare")
    assert "bare" not in TABLE["controller"].choices
    with pytest.raises(UnknownController, match="valid names: vdc"):
        make_controller("bare", None, None)  # type: ignore[arg-type]


def test_rediscover_lists_a_distribution_added_to_sys_path(broken_site: Path) -> None:
    from hule_viz.control import rediscover

    sys.path.insert(0, str(broken_site))
    try:
        rediscover()
        assert "wobbly" in controller_names() and "wobbly" in TABLE["controller"].choices
        with pytest.raises(ControllerLoadError, match="package hule-broken-example"):
            make_controller("wobbly", None, None)  # type: ignore[arg-type]
    finally:
        sys.path.remove(str(broken_site))
        rediscover()
    assert "wobbly" not in controller_names() and "wobbly" not in TABLE["controller"].choices
