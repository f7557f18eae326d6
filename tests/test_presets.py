"""Presets that keep their word: every preset runs headless to its scenario's end and shows its
``expect`` on the plant it names (assets/presets.json)."""

from __future__ import annotations

import pytest

from hule_viz.errors import ParamError
from hule_viz.plant_config import PLANT_PROFILES
from hule_viz.presets import (
    EXPECT_KEYS,
    check_expect,
    get_preset,
    load_presets,
    preset_config,
    run_preset,
)

PRESETS = load_presets()


def test_every_preset_names_its_plant_and_what_it_shows() -> None:
    ids = [p["id"] for p in PRESETS]
    assert len(ids) == len(set(ids))
    for p in PRESETS:
        assert p["name"] and p["explain"] and isinstance(p["params"], dict), p["id"]
        assert p["plant"] in PLANT_PROFILES, p["id"]
        assert p["expect"] and set(p["expect"]) <= set(EXPECT_KEYS), p["id"]
        assert preset_config(p).plant.profile == p["plant"]
    assert any(p["plant"] == "ideal" and "perfect device" in p["name"] for p in PRESETS)


def test_unknown_preset_is_refused_with_the_valid_ids() -> None:
    with pytest.raises(ParamError) as exc:
        get_preset("nope")
    assert exc.value.name == "preset" and "default" in str(exc.value)


def test_check_expect_reports_a_broken_promise() -> None:
    preset = {"expect": {"passive": True, "diverged": False}}
    assert check_expect(preset, {"passive": True, "diverged": False}) == []
    assert check_expect(preset, {"passive": False, "diverged": False}) == [
        "passive: expected True, got False"
    ]


@pytest.mark.parametrize("preset", PRESETS, ids=[p["id"] for p in PRESETS])
def test_preset_keeps_its_word(preset: dict[str, object]) -> None:
    summary = run_preset(preset)
    assert check_expect(preset, summary) == [], summary


def _first_contact(session: object) -> float:
    tr = session.trace  # type: ignore[attr-defined]
    return float(tr["t"][tr["delta"] > 0.0][0])


def test_unstable_wall_text_measured_energy_below_zero_before_the_cut() -> None:
    """'Unstable wall' says: within about 0.15 s of touching, the force passes the safety
    layer's 60 N and the drives are cut; before the cut E_meas goes below zero while the port
    energy E_c stays above."""
    from hule_viz.presets import preset_session

    s = preset_session("unstable_wall")
    r = s.run()
    cut = r["safety_cut"]
    assert cut is not None and not r["diverged"]
    assert 0.0 < cut["t"] - _first_contact(s) < 0.175
    assert cut["reason"].startswith("|f_c|") and "> 60 N" in cut["reason"]
    rows = s.cut_row
    E_meas = s.trace["E_meas"][:rows]
    assert E_meas.min() < -r["eps_meas"] and r["E_meas_min"] < 0.0
    assert r["passive"] and r["E_c_min"] >= -r["eps"]  # the port energy stays above zero


def test_damping_and_mass_presets_text() -> None:
    """'Virtual damping': cut sooner than the bare wall, E_meas above zero; 'Too much mass':
    the force limit trips."""
    bare = run_preset("unstable_wall")["safety_cut"]
    damp = run_preset("virtual_damping")
    assert damp["safety_cut"]["t"] < bare["t"] and damp["E_meas_min"] >= -damp["eps_meas"]
    heavy = run_preset("too_much_mass")
    assert heavy["safety_cut"]["reason"].startswith("|f_c|")
    assert "> 60 N" in heavy["safety_cut"]["reason"]
