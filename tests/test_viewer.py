"""The live page's panels without a browser: controls built from the parameter table, commands
sent from the panels, the plant panel, and the status readout."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from typing import Any

import pytest
import viser
from _net import free_port, wait_until

from hule_viz.config import SessionConfig
from hule_viz.params import TABLE, live_params
from hule_viz.plant_config import make_plant_config, plant_fields
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer import LiveViewer
from hule_viz.server.viewer.controls import (
    IMPEDANCE_SLIDERS,
    PAGE_SKIPS,
    WALL_SLIDERS,
    extra_sliders,
)
from hule_viz.session import Session


class _Event:
    """A GUI event as a browser's would be (a client id, no client to notify)."""

    client_id = 1
    client = None


@pytest.fixture(scope="module")
def viewer() -> Iterator[LiveViewer]:
    session = Session(SessionConfig(controller="impedance"), live=True)
    rt = LiveRuntime(session, realtime=False, start_paused=True)
    rt.start()
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    v = LiveViewer(rt, server)
    v.start()
    yield v
    v.stop()
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
    rt.stop()


def test_every_live_parameter_has_a_control_or_a_stated_reason(viewer: LiveViewer) -> None:
    c = viewer.controls
    placed = {s.param for s in c.specs.values()} | set(c.dropdowns)
    for name in live_params():
        assert name in placed or name in PAGE_SKIPS, name
    assert extra_sliders() == ()  # the page places every numeric live parameter it can


def test_sliders_take_unit_doc_and_range_from_the_table(viewer: LiveViewer) -> None:
    for spec in WALL_SLIDERS + IMPEDANCE_SLIDERS:
        table = TABLE[spec.param]
        handle = viewer.controls.sliders[spec.key]
        assert f"[{spec.unit()}]" in handle.label and spec.unit() in table.unit
        assert table.doc in handle.hint and "range [" in handle.hint
        assert table.lo <= handle.min <= handle.max <= table.hi


def test_a_slider_sends_a_command_and_a_refusal_names_the_parameter(viewer: LiveViewer) -> None:
    rt, c = viewer.rt, viewer.controls
    c.sliders["b_e"].value = 12.5  # from Python: client_id None, ignored
    c._slider_cb("b_e")(_Event())
    assert wait_until(lambda: rt.published["params"]["b_e"] == 12.5)
    c.sliders["K_t"].value = 150.0
    c._slider_cb("K_t")(_Event())
    assert wait_until(lambda: rt.published["params"]["K_d"][:3] == [300.0, 300.0, 150.0])
    shown: list[tuple[str, str]] = []

    class Client:
        def add_notification(self, title: str, body: str, **kw: Any) -> None:
            shown.append((title, body))

    event = _Event()
    event.client = Client()  # type: ignore[assignment]
    assert viewer.actions.submit(event, "set_params", k_e=-1.0) is None  # refused at once
    assert shown and "k_e" in shown[0][1] and "range [0, 100000]" in shown[0][1]


def test_the_plant_panel_applies_a_profile_and_shows_it(viewer: LiveViewer) -> None:
    rt, plant = viewer.rt, viewer.plant
    assert set(plant.handles) <= set(plant_fields())
    assert {"delay", "tau_a", "k_j", "f_coulomb", "accel_estimator"} <= set(plant.handles)
    able = make_plant_config("able")
    plant.dd_profile.value = "able"
    plant._on_profile(_Event())  # the page shows the profile's values
    assert plant.handles["delay"].value == able.delay
    assert plant.handles["k_j"].value == able.k_j
    delay = able.delay + 1
    plant.handles["delay"].value = delay
    assert plant.overrides() == {"delay": delay}
    plant.apply(_Event())
    assert wait_until(lambda: rt.published["plant"] == "able")
    assert rt.published["plant_set"] == {"delay": delay}
    assert wait_until(lambda: f"**able** plant with delay = {delay}" in plant.md.content)
    # the able plant's rotor bodies come before the hand: the scene is rebuilt on its model
    bodies = rt.scene_info()["bodies"]
    assert "rotor_j1" in bodies and len(bodies) == len(viewer.rt.model.body_pos)
    mj = viewer.overlays.mj
    hand = mj.body_names.index("human_hand")
    assert wait_until(lambda: mj.body_ids[hand] == bodies.index("human_hand"))
    # another route (the API) back to the ideal plant: the panel follows
    rt.submit("set_options", plant="ideal").result(10)
    assert wait_until(
        lambda: plant.dd_profile.value == "ideal" and plant.handles["delay"].value == 0
    )


def test_the_zwidth_button_maps_the_pages_current_configuration(viewer: LiveViewer) -> None:
    from hule_viz.server.viewer.zwidth_panel import live_config

    rt = viewer.rt
    rt.submit("set_params", B_d=[30.0] * 6, t_f=4.0).result(5)
    rt.submit("set_options", plant="able", plant_set={"delay": 2}).result(10)
    assert wait_until(
        lambda: rt.published["plant"] == "able" and rt.published["params"]["t_f"] == 4.0
    )
    cfg = live_config(rt)
    assert cfg.plant.profile == "able" and cfg.plant.delay == 2
    assert list(cfg.impedance.B_d) == [30.0] * 6 and cfg.t_f == 4.0
    assert cfg.controller == rt.published["params"]["controller"]
    rt.submit("set_options", plant="ideal").result(10)


def test_a_parameter_added_to_the_table_gets_a_slider(monkeypatch: pytest.MonkeyPatch) -> None:
    from hule_viz import params
    from hule_viz.server.viewer import controls

    new = params.ParamSpec("wall_friction", "N s/m", 0.0, 50.0, doc="tangential wall damping",
                           path="env.wall_friction", live=True)  # fmt: skip
    monkeypatch.setitem(params.TABLE, new.name, new)
    (spec,) = controls.extra_sliders()
    assert (spec.param, spec.lo, spec.hi) == ("wall_friction", 0.0, 50.0)
    assert spec.text() == "wall_friction [N s/m]" and "tangential wall damping" in spec.hint()


def test_the_zwidth_tab_keeps_its_workers_between_computations_then_stops_them(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HULE_VIZ_CACHE", str(tmp_path))  # nothing answered from a cache
    session = Session(SessionConfig(controller="impedance"), live=True)
    rt = LiveRuntime(session, realtime=False, start_paused=True)
    rt.start()
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    values = {"damping": [0.0, 20.0], "mass": [0.0, 0.5]}
    v = LiveViewer(rt, server, zwidth_model="paddle", zwidth_values=values, zwidth_workers=2)
    panel = v.zwidth
    try:
        pids = []
        for element in ("damping", "mass"):  # two maps: no cache answers the second
            rt.submit("set_params", element=element).result(5)
            assert wait_until(lambda el=element: rt.published["params"]["element"] == el)
            panel.compute(_Event())
            job = panel.sweep.job
            assert wait_until(lambda job=job: job.status == "done", 120.0), job.status
            assert [p["value"] for p in job.result["points"]] == values[element]
            pool = panel._executor.pool
            pids.append(sorted(pool._processes))
        assert len(pids[0]) == 2 and pids[1] == pids[0]  # the same two worker processes
        # unused for idle_s, the workers stop (the next computation starts new ones)
        procs = list(pool._processes.values())
        assert len(procs) == 2 and all(pr.is_alive() for pr in procs)
        panel.idle_s = 0.3
        panel.compute(_Event())  # the mass map again: from the cache, the pool idle after it
        job = panel.sweep.job
        assert wait_until(lambda: job.status == "done", 60.0), job.status
        assert wait_until(lambda: panel._executor is None, 10.0)
        assert wait_until(lambda: not any(pr.is_alive() for pr in procs), 10.0)
    finally:
        v.zwidth.close()
        assert panel._executor is None
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        rt.stop()
