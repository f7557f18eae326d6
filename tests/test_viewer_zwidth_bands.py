"""The Z-width tab computes its maps coarse to fine: every value's bracket first to 10 %, drawn
as a band at once and quoted by the verdict sentence, then each refined to 2 %."""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import viser
from _net import free_port, wait_until

from hule_viz.config import SessionConfig
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer import LiveViewer
from hule_viz.server.viewer.zwidth_maps import PAGE_COARSE, MapTarget, MapView, map_text
from hule_viz.server.viewer.zwidth_panel import ZwidthPanel
from hule_viz.server.viewer.zwidth_sweep import MapSweep
from hule_viz.session import Session

_TARGET = MapTarget(
    ident=("t",), element="damping", model="hule7", energy="port", session_model="hule7",
    plant="ideal", plant_set={}, controller="vdc", t_f=5.0, scenario="wall",
)  # fmt: skip


class _Event:
    client_id = 1
    client = None


@pytest.mark.parametrize(
    ("k_e", "verdict"),
    [
        (1000.0, "inside (expect passive)"),
        (1050.0, "in the band (passive or not is not decided at this resolution yet)"),
        (1200.0, "outside (expect E_c below -eps"),
    ],
)
def test_a_coarse_map_quotes_its_band_and_decides_only_outside_it(k_e: float, verdict: str) -> None:
    view = MapView([(0.0, 1000.0), (10.0, 800.0)], "computing",
                   [(0.0, 1000.0, 1100.0), (10.0, 800.0, 880.0)], PAGE_COARSE)  # fmt: skip
    text = map_text(_TARGET, view, {"b_e": 0.0, "k_e": k_e}, (1000.0, 1100.0, True), "passive")
    assert "k_max is between 1000 and 1100 N/m (every value within 10 % so far; refining)" in text
    assert f"your k_e = {k_e:.0f} N/m is **{verdict}" in text


def test_a_cancelled_coarse_map_says_it_was_not_refined() -> None:
    view = MapView([(0.0, 1000.0)], "computed (cancelled)", [(0.0, 1000.0, 1100.0)], PAGE_COARSE)
    text = map_text(_TARGET, view, {"b_e": 0.0, "k_e": 900.0}, (1000.0, 1100.0, True), "passive")
    assert (
        "k_max is between 1000 and 1100 N/m (every value within 10 %; not refined further)" in text
    )


def test_a_final_map_keeps_its_single_number() -> None:
    view = MapView([(0.0, 1000.0)], "shipped", [(0.0, 1000.0, 1020.0)])
    text = map_text(_TARGET, view, {"b_e": 0.0, "k_e": 1010.0}, (1000.0, 1020.0, True), "passive")
    assert "k_max is about 1000 N/m" in text and "**outside (expect" in text


@pytest.fixture
def viewer(tmp_path: Path) -> Iterator[LiveViewer]:
    old = os.environ.get("HULE_VIZ_CACHE")
    os.environ["HULE_VIZ_CACHE"] = str(tmp_path)
    rt = LiveRuntime(Session(SessionConfig().validate(), live=True), realtime=False,
                     start_paused=True)  # fmt: skip
    rt.start()
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    v = LiveViewer(rt, server, zwidth_workers=1)
    try:
        yield v
    finally:
        v.stop()
        rt.stop()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        if old is None:
            os.environ.pop("HULE_VIZ_CACHE", None)
        else:
            os.environ["HULE_VIZ_CACHE"] = old


def test_the_tab_draws_every_value_at_10_percent_before_refining(
    viewer: LiveViewer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The paddle's quick map computed by the tab: each value's bracket arrives first within
    10 % (every value before any refined one), the job's partial result carries the bands,
    and the finished map is the 2 % one, its band each value's final bracket."""
    seen: list[tuple[float, float, float | None, float | None]] = []
    partial: list[dict[str, Any]] = []
    on_band = MapSweep.on_band

    def record(self: MapSweep, point: dict[str, Any]) -> None:
        lo, hi = point["k_max_bracket"]
        seen.append((float(point["value"]), float(point.get("resolution") or 0.02), lo, hi))
        on_band(self, point)
        if self.job is not None and self.job.result is not None:
            partial.append(dict(self.job.result))  # the partial result while it runs

    monkeypatch.setattr(MapSweep, "on_band", record)
    rt = viewer.rt
    values = {"damping": [0.0, 20.0], "mass": [0.0, 0.5]}
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    panel = ZwidthPanel(rt, server, viewer.actions, model="paddle", values=values, workers=1)
    try:
        rt.submit("set_params", element="damping", b_e=10.0).result(30)
        panel.compute(_Event())
        job = panel.sweep.job
        assert wait_until(lambda: job.status == "done", 120.0), job.status
        coarse = [s for s in seen if s[1] == PAGE_COARSE]
        fine = [s for s in seen if s[1] < PAGE_COARSE]
        assert sorted(s[0] for s in coarse) == values["damping"]
        assert sorted(s[0] for s in fine) == values["damping"]
        assert seen.index(fine[0]) >= len(values["damping"])  # every value coarse first
        for _v, res, lo, hi in seen:
            assert lo is not None and hi is not None and hi / lo - 1.0 <= res + 1e-9
        assert any(b["resolution"] == PAGE_COARSE for p in partial for b in p.get("bands", []))
        panel.update(dict(rt.published["params"]))
        view = panel._maps[panel.target.ident]
        assert view is not None and view.coarse is None and view.band is not None
        assert [(v, lo, hi) for v, _r, lo, hi in fine] == sorted(view.band)
    finally:
        panel.close()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
