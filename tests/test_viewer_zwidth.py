"""The Z-width tab shows the map of the session's own model, plant and settings: the shipped map
for the paper's settings on the ideal and the able plant, a computed one under the key the tab
looks up, and, for settings without a map, a sentence saying so instead of another map."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser
from _net import free_port, wait_until

from hule_viz.analysis import zwidth
from hule_viz.analysis.zwidth import cache
from hule_viz.config import SessionConfig
from hule_viz.plant_config import make_plant_config
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer import LiveViewer
from hule_viz.server.viewer.status import light_of
from hule_viz.server.viewer.zwidth_maps import find_map, map_settings, target_of
from hule_viz.server.viewer.zwidth_panel import ZwidthPanel, live_config
from hule_viz.session import Session, session_status


class _Event:
    client_id = 1
    client = None


@pytest.fixture(scope="module")
def empty_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A fresh writable Z-width cache: what the tab finds is shipped or computed here."""
    old = os.environ.get("HULE_VIZ_CACHE")
    path = tmp_path_factory.mktemp("cache")
    os.environ["HULE_VIZ_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("HULE_VIZ_CACHE", None)
    else:
        os.environ["HULE_VIZ_CACHE"] = old


@pytest.fixture(scope="module")
def viewer(empty_cache: Path) -> Iterator[LiveViewer]:
    """The page of `python app.py`: VDC on the able plant (the viewer thread not started:
    the test drives the tab's updates)."""
    cfg = SessionConfig()
    cfg.plant = make_plant_config("able")
    session = Session(cfg.validate(), live=True)
    rt = LiveRuntime(session, realtime=False, start_paused=True)
    rt.start()
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    v = LiveViewer(rt, server, zwidth_workers=1)
    yield v
    v.stop()
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
    rt.stop()


def _shown(panel: ZwidthPanel, rt: LiveRuntime) -> str:
    """The tab's sentence once the map lookup for the session's settings is done."""

    def ready() -> bool:
        panel.update(rt.published["params"])
        return not str(panel.md.content).startswith("loading")

    assert wait_until(ready, 20.0), panel.md.content
    return str(panel.md.content)


def _set(rt: LiveRuntime, **params: Any) -> None:
    rt.submit("set_params", **params).result(10)
    assert wait_until(lambda: all(rt.published["params"][k] == v for k, v in params.items()))


def _plant(rt: LiveRuntime, plant: str, plant_set: dict[str, Any] | None = None) -> None:
    rt.submit("set_options", plant=plant, plant_set=plant_set or {}).result(20)
    assert wait_until(
        lambda: rt.published["plant"] == plant and rt.published["plant_set"] == (plant_set or {})
    )


@pytest.mark.parametrize("plant", ["able", "ideal"])
def test_the_tab_quotes_the_shipped_map_of_the_sessions_plant(
    viewer: LiveViewer, plant: str
) -> None:
    rt, panel = viewer.rt, viewer.zwidth
    _plant(rt, plant)
    _set(rt, element="mass", m_d=0.14, k_e=3000.0)
    text = _shown(panel, rt)
    energy = light_of(rt.published)["energy"]
    name = "the measured energy E_meas" if energy == "measured" else "the port energy E_c"
    head = (
        f"**Z-width map of hule7 on the {plant} plant, controller vdc, t_f = 5 s, passivity "
        f"judged on {name}** (shipped). At m_d = 0.14, k_max is about "
    )
    assert text.startswith(head), text
    target = panel.target
    assert target is not None and target.plant == plant and target.energy == energy
    view = find_map(target, zwidth.PAPER_VALUES["mass"], live_config(rt))
    assert view is not None and view.source == "shipped"
    k_at = float(np.interp(0.14, *zip(*view.curve, strict=True)))
    verdict = "inside (expect passive)" if k_at >= 3000.0 else "outside (expect"
    assert f"k_max is about {k_at:.0f} N/m; your k_e = 3000 N/m is **{verdict}" in text
    # the plotted curve is that map's
    xs, ys, stem, top = (np.asarray(a) for a in panel.plot.data)
    assert np.allclose(ys, np.interp(xs, *zip(*view.curve, strict=True)))
    assert stem.max() == 3000.0
    # the shaded band above the curve is each value's bracket, within the search's 2 %
    assert view.band is not None and view.coarse is None
    assert np.all(top >= ys)
    assert all(hi / lo - 1.0 <= 0.02 + 1e-9 for _v, lo, hi in view.band if lo > 0.0)
    assert np.allclose(top, np.interp(xs, [b[0] for b in view.band], [b[2] for b in view.band]))


def test_settings_without_a_map_say_so_and_quote_none(viewer: LiveViewer) -> None:
    rt, panel = viewer.rt, viewer.zwidth
    _plant(rt, "able", {"delay": 3})
    _set(rt, element="mass", m_d=0.14, k_e=3000.0)
    text = _shown(panel, rt)
    assert text.startswith(
        "**No Z-width map for these settings** (hule7 on the able plant with delay = 3, "
        "controller vdc, t_f = 5 s, passivity judged on "
    ), text
    assert "Press **Compute this Z-width map** to map them." in text
    assert "k_max" not in text and "inside" not in text
    _xs, ys, _stem, _top = panel.plot.data
    assert not np.any(ys)  # no curve drawn
    # moving k_e keeps the settings: still no map, no lookup of another one
    n = len(panel._maps)
    _set(rt, k_e=2000.0)
    assert _shown(panel, rt).startswith("**No Z-width map for these settings**")
    assert len(panel._maps) == n
    _set(rt, B_d=[30.0] * 6)  # other settings: another lookup, still none
    assert _shown(panel, rt).startswith("**No Z-width map for these settings**")
    assert len(panel._maps) == n + 1
    _set(rt, B_d=[40.0] * 6)
    _plant(rt, "ideal")  # the same profile keeps its overrides: through another one
    _plant(rt, "able")


def test_a_computed_map_is_found_under_the_key_the_tab_looks_up(
    viewer: LiveViewer, empty_cache: Path
) -> None:
    """The paddle's quick map, computed by a tab that maps the paddle beside a hule7 session:
    stored under the key the lookup builds, quoted without a verdict on the hule7 setting."""
    rt = viewer.rt
    values = {"damping": [0.0, 20.0], "mass": [0.0, 0.5]}
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    panel = ZwidthPanel(rt, server, viewer.actions, model="paddle", values=values, workers=1)
    try:
        _set(rt, element="damping", b_e=10.0)
        assert _shown(panel, rt).startswith("**No Z-width map for these settings** (the paddle")
        panel.compute(_Event())
        job = panel.sweep.job
        assert wait_until(lambda: job.status == "done", 120.0), job.status
        text = _shown(panel, rt)
        assert text.startswith("**Z-width map of the paddle model's standard trial"), text
        assert "(computed)" in text and "no verdict on your setting" in text
        target = panel.target
        view = find_map(target, values["damping"], live_config(rt))
        assert view is not None and view.source == "cache"
        assert view.curve == [(p["value"], p["k_max"]) for p in job.result["points"]]
        key = zwidth.params_key(map_settings(target, None), "damping", values["damping"])
        assert cache.cache_path(key).parent == empty_cache / "zwidth"
        assert json.loads(cache.cache_path(key).read_text())["key"]["element"] == "damping"
    finally:
        panel.close()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


@pytest.mark.parametrize("element", ["mass", "damping"])
def test_the_shipped_able_maps_are_this_codes(element: str) -> None:
    """The able maps the tab quotes for `python app.py` are in the bundled cache under the
    page's key, computed by this code (regenerate: docs/zwidth.md, "Regenerating the shipped
    results")."""
    cfg = SessionConfig()
    cfg.plant = make_plant_config("able")
    st = {**session_status(Session(cfg.validate())), "plant": "able", "plant_set": {}}
    st["params"] = dict(st["params"], element=element)
    target = target_of(st, light_of(st)["energy"], zwidth.PAPER_VALUES[element])
    s = map_settings(target, cfg).resolved()
    # the CLI's sweep of both criteria (docs/zwidth.md) holds the map's points
    both = zwidth.params_key(
        dataclasses.replace(s, criteria=zwidth.CRITERIA, coarse=0.0),
        element,
        zwidth.PAPER_VALUES[element],
    )
    path = cache.cache_path(both, cache.bundled_dir())
    assert path.is_file(), path
    data = json.loads(path.read_text())
    assert data["key"] == json.loads(json.dumps(both))
    assert data["code_hash"] == cache.code_hash(controller=s.controller), "regenerate: " + str(path)
    assert len(data["result"]["points"]) == len(zwidth.PAPER_VALUES[element])


def test_a_paddle_session_gets_the_paddles_map_with_a_verdict(viewer: LiveViewer) -> None:
    """Switched live to the paddle, a tab that follows the session (model None) looks for the
    paddle's map of the session's settings: none at first, then the one its Compute made,
    quoted with a verdict on the setting (the paddle's settings here equal its standard
    trial's, so a grid no other test computes)."""
    rt = viewer.rt
    values = {"damping": [0.0, 30.0], "mass": [0.0, 0.7]}
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    panel = ZwidthPanel(rt, server, viewer.actions, model=None, values=values, workers=1)
    try:
        _plant(rt, "ideal")  # the paddle's trials refuse the able profile's arm parts
        rt.submit("set_options", model="paddle").result(30)
        assert wait_until(lambda: rt.published["model"] == "paddle", 20.0)
        _set(rt, element="damping", b_e=10.0, k_e=500.0)
        text = _shown(panel, rt)
        assert text.startswith("**No Z-width map for these settings** (paddle on the "), text
        assert "controller" not in text  # the paddle's trial renders the wall alone
        panel.compute(_Event())
        job = panel.sweep.job
        assert job.params["model"] == "paddle"
        assert wait_until(lambda: job.status == "done", 120.0), job.status
        text = _shown(panel, rt)
        assert text.startswith("**Z-width map of paddle on the "), text
        assert "(computed)" in text and "your k_e = 500 N/m is **" in text
        k_at = float(np.interp(10.0, *zip(*panel._maps[panel.target.ident].curve, strict=True)))
        assert ("inside" if k_at >= 500.0 else "outside") in text
    finally:
        panel.close()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        rt.submit("set_options", model="hule7").result(30)
        assert wait_until(lambda: rt.published["model"] == "hule7", 20.0)
        _plant(rt, "able")
