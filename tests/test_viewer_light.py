"""The page never contradicts itself, without a browser: the light says which energy it judges
and names a safety cut, the energy plot draws both energies from the trace with a title that
names the judged one, the wall colour follows the light, and a value the session refuses is put
back to the session's value in every numeric control."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from concurrent.futures import Future
from typing import Any

import numpy as np
import pytest
from _net import wait_until
from _viewer import Event, live_viewer

from hule_viz.errors import ParamError
from hule_viz.params import TABLE
from hule_viz.plant_config import plant_fields
from hule_viz.server.viewer import LiveViewer
from hule_viz.server.viewer import actions as actions_module
from hule_viz.server.viewer.actions import Actions
from hule_viz.server.viewer.overlays import (
    COLOUR_ACTIVE,
    COLOUR_CONTACT,
    COLOUR_CUT,
    COLOUR_FREE,
    wall_colour,
)
from hule_viz.server.viewer.plots import ENERGY_LABELS, energy_title, trace_png
from hule_viz.server.viewer.status import light_of, status_html


@pytest.fixture(scope="module")
def viewer() -> Iterator[LiveViewer]:
    with live_viewer(start=True) as v:
        yield v


def _status(**kw: Any) -> dict[str, Any]:
    """A published status with the readout's keys (values of a quiet session) and ``kw``."""
    st: dict[str, Any] = {
        "t": 1.0, "t_end": 8.0, "diverged": False, "reason": "", "passive": True,
        "in_contact": False, "E_c": 0.0, "E_min": 0.0, "eps": 1e-5, "f_c": 0.0, "paused": False,
        "realtime_factor": 1.0, "lateness_median_ms": 0.1, "lateness_p99_ms": 0.3,
        "step_ms": 0.2,
    }  # fmt: skip
    st.update(kw)
    return st


# ---------------------------------------------------------------------- the light
def test_the_light_is_the_status_entry_and_names_a_cut() -> None:
    light = {"state": "cut", "energy": "measured", "text": "safety cut at t = 3.35 s: |f_c| > 60 N"}
    cut = {"t": 3.35, "reason": "|f_c| > 60 N"}
    st = _status(light=light, E_meas=-0.012, E_meas_min=-0.0123, eps_meas=2e-5,
                 passive_measured=False, safety_cut=cut)  # fmt: skip
    assert light_of(st) == light
    html = status_html(st)
    assert "SAFETY CUT" in html and "safety cut at t = 3.35 s: |f_c| &gt; 60 N" in html
    assert "the light judges the measured energy E_meas" in html
    assert "Press <b>Reset</b> to re-arm" in html
    assert "E_meas <b>" in html and "-12.000 mJ" in html and "min -12.300 mJ" in html
    assert "E_c <b>" in html  # both energies are read out


def test_the_light_of_a_status_without_one_judges_what_it_has() -> None:
    """A status from before the light entry: the port energy alone, or the measured one when
    its keys are there; a divergence and a cut named as the light would."""
    assert light_of(_status()) == {
        "state": "passive",
        "energy": "port",
        "text": "passive: the port energy stays above -eps (min 0.0 mJ)",
    }
    active = light_of(_status(passive=False, E_min=-0.0042))
    assert (
        active["state"] == "active" and active["text"] == "active: the port energy went to -4.2 mJ"
    )
    measured = light_of(_status(E_meas=-0.02, E_meas_min=-0.0123, passive_measured=False))
    assert measured == {
        "state": "active",
        "energy": "measured",
        "text": "active: the measured energy went to -12.3 mJ",
    }
    cut = light_of(_status(safety_cut={"t": 3.35, "reason": "|f_c| > 60 N"}))
    assert cut["state"] == "cut" and cut["text"] == "safety cut at t = 3.35 s: |f_c| > 60 N"
    div = light_of(_status(diverged=True, reason="non-finite state"))
    assert div["state"] == "diverged" and "non-finite state" in div["text"]
    html = status_html(_status(diverged=True, reason="speed <v_max>", passive=False))
    assert "DIVERGED" in html and "&lt;v_max&gt;" in html and "#b71c1c" in html


def test_the_wall_colour_follows_the_light() -> None:
    passive = _status(light={"state": "passive", "energy": "measured", "text": ""},
                      passive_measured=True)  # fmt: skip
    assert wall_colour(passive, True, True) == COLOUR_CONTACT
    assert wall_colour(passive, False, True) == COLOUR_FREE
    active = dict(passive, light={"state": "active", "energy": "measured", "text": ""},
                  passive_measured=False)  # fmt: skip
    assert wall_colour(active, True, True) == COLOUR_ACTIVE
    # the measured energy judges: a port energy below -eps alone does not turn the wall red
    assert wall_colour(dict(passive, passive=False, E_c=-1.0), True, True) == COLOUR_CONTACT
    cut_active = dict(active, light={"state": "cut", "energy": "measured", "text": ""})
    assert wall_colour(cut_active, False, True) == COLOUR_ACTIVE
    cut_passive = dict(cut_active, passive_measured=True)
    assert wall_colour(cut_passive, False, True) == COLOUR_CUT
    assert wall_colour(active, True, False) == COLOUR_FREE  # no wall drawn


# ---------------------------------------------------------------------- the energy plot
def test_the_energy_plot_draws_both_energies_from_the_trace(viewer: LiveViewer) -> None:
    rt, plots = viewer.rt, viewer.plots
    rt.submit("reset").result(10)
    rt.submit("run_for", duration=4.0).result(120)  # into contact with the wall
    cols, rows = rt.trace_window(plots.window_s, decimate=plots.decimate)
    t_end = float(rt.trace_window(0.01)[1][-1, 0])  # the last row, undecimated
    assert wait_until(lambda: rt.published["t"] >= t_end, 5.0)  # published after it
    plots._key = (0, -1.0, 0.0)
    plots.update()  # the newest window with the state published after it
    assert plots.plot_E.data[0][-1] == rows[-1, 0]
    t, e_meas, e_c, zero, eps = (np.asarray(a) for a in plots.plot_E.data)
    meas_col = "E_meas" if "E_meas" in cols else "E_hat"
    want_t = rows[:, cols.index("t")]
    assert np.allclose(t, want_t[: len(t)]) and len(t) > 10
    assert np.allclose(e_c, rows[: len(t), cols.index("E_c")] * 1e3)
    assert np.allclose(e_meas, rows[: len(t), cols.index(meas_col)] * 1e3)
    assert np.abs(e_c).max() > 0.0  # the wall was touched: the energies moved
    assert np.all(zero == 0.0)
    st = rt.published
    judged = "measured" if light_of(st)["energy"] == "measured" else "port"
    eps_j = st.get("eps_meas", st["eps"]) if judged == "measured" else st["eps"]
    assert np.allclose(eps, -eps_j * 1e3)
    labels = [s["label"] for s in plots.plot_E.series]
    assert labels[1:3] == [ENERGY_LABELS["E_meas"], ENERGY_LABELS["E_c"]]
    assert "measured" in labels[1] and "port" in labels[2] and "simulation only" in labels[2]
    title = plots.plot_E.title
    assert title == energy_title(st) and "stays above 0" not in title
    assert ("E_meas (measured)" if judged == "measured" else "E_c (port)") in title


def test_the_png_draws_both_energies() -> None:
    cols = ["t", "f_c", "E_c", "E_meas", "x0", "x1", "x2", "x_d0", "x_d1", "x_d2",
            "e_o0", "e_o1", "e_o2"]  # fmt: skip
    rows = np.zeros((50, len(cols)))
    rows[:, 0] = np.arange(50) * 1e-3
    rows[:, 3] = -np.linspace(0, 0.01, 50)
    png = trace_png(cols, rows, 0.02, energy_title({"light": {"state": "active",
                    "energy": "measured", "text": ""}, "eps": 1e-5}))  # fmt: skip
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------- refused values
def _bad(lo: float, hi: float) -> float:
    """A value outside [lo, hi]: below when lo is finite, else above."""
    return lo - 5.0 if math.isfinite(lo) else hi + 5.0


def test_every_slider_puts_a_refused_value_back(viewer: LiveViewer) -> None:
    """Typing a value out of its range into any slider's box: "Not applied" names the
    parameter and its range, and the field shows the session's value again."""
    c = viewer.controls
    params = viewer.rt.published["params"]
    for key, spec in c.specs.items():
        table = TABLE[spec.param]
        bad = _bad(table.lo, table.hi)
        handle = c.sliders[key]
        want = spec.value(params)
        handle.value = bad  # as the browser's number box sends it
        event = Event()
        c._slider_cb(key)(event)
        assert event.client.notes, key
        title, body = event.client.notes[0]
        assert title == "Not applied" and spec.param in body and "range" in body, (key, body)
        assert wait_until(lambda h=handle, w=want: h.value == w, 5.0), (key, handle.value, want)
    assert viewer.rt.published["params"] == params  # nothing was applied


ECHO_S = 0.3
"""The clamp-echo window in these tests [s] (the page's is longer: a loaded browser's blur)."""


def test_k_e_minus_5_reverts_and_its_clamp_is_not_applied(
    viewer: LiveViewer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """-5 typed into k_e's box: refused, the box shows the session's k_e at once; the browser
    then clamps -5 to the slider's 0 when the box loses focus, an echo that is not applied; a
    0 chosen afterwards is."""
    monkeypatch.setattr(actions_module, "ECHO_S", ECHO_S)
    rt, c = viewer.rt, viewer.controls
    k_e = rt.published["params"]["k_e"]
    assert k_e > 0.0
    c.sliders["k_e"].value = -5.0
    event = Event()
    c._slider_cb("k_e")(event)
    assert event.client.notes[0][0] == "Not applied" and "k_e" in event.client.notes[0][1]
    assert c.sliders["k_e"].value == k_e  # put back in the callback
    c.sliders["k_e"].value = 0.0  # the box's clamp on blur
    c._slider_cb("k_e")(Event())
    assert c.sliders["k_e"].value == k_e
    c._slider_cb("k_e")(Event())  # the browser may send its clamp twice
    assert c.sliders["k_e"].value == k_e
    rt.submit("step", n=1).result(10)  # a command after: the echo was not queued before it
    assert rt.published["params"]["k_e"] == k_e
    time.sleep(ECHO_S)
    c.sliders["k_e"].value = 0.0  # a person's 0, later
    c._slider_cb("k_e")(Event())
    assert wait_until(lambda: rt.published["params"]["k_e"] == 0.0, 5.0)
    rt.submit("set_params", k_e=k_e).result(10)
    assert wait_until(lambda: c.sliders["k_e"].value == k_e, 5.0)


def test_every_plant_field_puts_a_refused_value_back(viewer: LiveViewer) -> None:
    plant = viewer.plant
    meta = plant_fields()
    for name, handle in plant.handles.items():
        if meta[name].get("choices"):
            continue  # a dropdown: only valid choices
        want = handle.value
        lo, hi = meta[name]["range"]
        handle.value = _bad(float(lo), float(hi))
        event = Event()
        plant._field_cb(name)(event)
        assert event.client.notes and name in event.client.notes[0][1], name
        assert wait_until(lambda h=handle, w=want: h.value == w, 5.0), (name, handle.value)


def test_a_refusal_after_the_command_left_marks_its_controls() -> None:
    """A command the runtime refuses later (its future fails) marks the controls that sent it
    and says "Not applied" with the reason; a failure of another kind says "Failed"."""

    class _Runtime:
        def __init__(self, exc: BaseException) -> None:
            self.exc = exc

        def submit_command(self, cmd: Any) -> Future[Any]:
            fut: Future[Any] = Future()
            fut.set_exception(self.exc)
            return fut

    act = Actions(_Runtime(ParamError("controller", "not available here")))  # type: ignore[arg-type]
    event = Event()
    act.submit(event, "set_params", controls=("controller",), controller="impedance")
    assert event.client.notes == [("Not applied", "controller: not available here")]
    assert act.take_refused("controller") and not act.take_refused("controller")
    act = Actions(_Runtime(RuntimeError("boom")))  # type: ignore[arg-type]
    event = Event()
    act.touch("k_e")
    act.submit(event, "set_params", controls=("k_e",), k_e=100.0)
    assert event.client.notes == [("Failed", "boom")]
    assert not act.busy("k_e")  # the refused control is synced at once
    assert act.take_refused("k_e")


def test_a_plant_field_set_back_to_the_profile_drops_its_override(viewer: LiveViewer) -> None:
    """The session keeps the overrides of its own profile unless sent: a field put back to the
    profile's value on the page is sent, and the session's plant then shows no override."""
    rt, plant = viewer.rt, viewer.plant
    base = plant._values("able", {})
    plant.dd_profile.value = "able"
    plant._on_profile(Event())
    plant.handles["delay"].value = base["delay"] + 1
    plant.apply(Event())
    assert wait_until(lambda: rt.published["plant_set"] == {"delay": base["delay"] + 1}, 20.0)
    assert wait_until(lambda: plant._shown[1] == {"delay": base["delay"] + 1}, 5.0)
    plant.handles["delay"].value = base["delay"]
    plant.apply(Event())
    assert wait_until(lambda: rt.published["plant"] == "able" and not rt.published["plant_set"])
    assert wait_until(lambda: "**able** plant." in plant.md.content, 5.0)
    rt.submit("set_options", plant="ideal").result(20)
    assert wait_until(lambda: rt.published["plant"] == "ideal")


def test_a_value_beyond_the_sliders_range_is_shown_not_clamped(
    viewer: LiveViewer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """k_e = 20000 N/m from the API (inside the parameter's range, beyond the slider's): the
    slider widens to show it rather than its end (which would be another k_e)."""
    monkeypatch.setattr(actions_module, "ECHO_S", ECHO_S)
    rt, c = viewer.rt, viewer.controls
    k_e = rt.published["params"]["k_e"]
    hi = c.sliders["k_e"].max
    assert hi < 20000.0 <= TABLE["k_e"].hi
    rt.submit("set_params", k_e=20000.0).result(10)
    assert wait_until(lambda: c.sliders["k_e"].value == 20000.0, 5.0)
    assert c.sliders["k_e"].max >= 20000.0
    rt.submit("set_params", k_e=k_e).result(10)
    assert wait_until(lambda: c.sliders["k_e"].value == k_e, 5.0)
    # typed into the box: taken, the slider widened at once, its clamp on blur dropped
    time.sleep(ECHO_S)
    c.sliders["k_e"].max = hi
    c.sliders["k_e"].value = 30000.0
    c._slider_cb("k_e")(Event())
    assert c.sliders["k_e"].max >= 30000.0
    assert wait_until(lambda: rt.published["params"]["k_e"] == 30000.0, 5.0)
    c.sliders["k_e"].value = hi  # the box's clamp to the old end, sent before the widening
    c._slider_cb("k_e")(Event())
    assert c.sliders["k_e"].value == 30000.0
    rt.submit("step", n=1).result(10)
    assert rt.published["params"]["k_e"] == 30000.0
    rt.submit("set_params", k_e=k_e).result(10)
    assert wait_until(lambda: c.sliders["k_e"].value == k_e, 5.0)
