"""Z-width sweeps: the search, the pre-contact snapshot, the cache, the CLI, the figures."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pytest

from hule_viz.analysis import zwidth
from hule_viz.analysis.zwidth import Searcher, TrialResult, ZwidthSettings, cache, trial
from hule_viz.params import ParamError


def _result(k: float, passive: bool, stable: bool) -> TrialResult:
    return TrialResult(
        element="damping", value=1.0, k_e=k, passive=passive, stable=stable, E_c_min=0.0,
        E_spring_peak=0.0, eps=0.0, diverged=False, reason="", wall_time_s=0.0,
    )  # fmt: skip


def _drive(x: Searcher, k_pass: float, k_stab: float, limit: int = 100) -> int:
    n = 0
    while not x.done:
        reqs = x.requests()
        assert reqs, "a searcher that is not done must ask for something"
        for k in reqs:
            x.tell(_result(k, k < k_pass, k < k_stab))
            n += 1
        assert n < limit
    return n


@pytest.mark.parametrize("k_pass, k_stab", [(1234.0, 5678.0), (50_000.0, 300.0), (5.0, 2e5)])
def test_searcher_brackets_both_thresholds_to_2_percent(k_pass: float, k_stab: float) -> None:
    s = ZwidthSettings(model="paddle").resolved()
    x = Searcher("damping", 1.0, s)
    for c in ("passive", "stable"):
        x.activate(c, None)
    _drive(x, k_pass, k_stab)
    res = x.result()
    for key, k_true in (("k_max", k_pass), ("k_max_stable", k_stab)):
        lo, hi = res[f"{key}_bracket"]
        if k_true <= s.k_floor:
            assert res[key] == 0.0
        elif k_true > zwidth.K_CAP:
            assert res[key] == zwidth.K_CAP
        else:
            assert lo < k_true <= hi and hi / lo - 1.0 <= s.rel_tol
            assert res[key] == lo


def test_a_good_prediction_needs_few_trials() -> None:
    s = ZwidthSettings(model="paddle", criteria=("passive",)).resolved()
    x = Searcher("damping", 1.0, s)
    x.activate("passive", 1000.0)
    assert _drive(x, 1030.0, 1.0) <= 4


def test_searcher_records_interval_violations() -> None:
    """Verdicts that contradict the final bracket (from the other criterion's trials) are
    listed; they do not move the bracket."""
    s = ZwidthSettings().resolved()  # hule7: every trial gives both verdicts
    x = Searcher("damping", 1.0, s)
    x.activate("passive", None)
    x.activate("stable", None)
    # passive below 1500 N/m and again in [3000, 3500); stable below 3200 N/m
    n = 0
    while not x.done:
        for k in x.requests():
            x.tell(_result(k, k < 1500.0 or 3000.0 <= k < 3500.0, k < 3200.0))
            n += 1
        assert n < 100
    res = x.result()
    lo, hi = res["k_max_bracket"]
    assert lo < 1500.0 <= hi
    assert res["k_max_anomalies"] and all(3000.0 <= k < 3500.0 for k in res["k_max_anomalies"])
    assert "k_max_stable_anomalies" not in res


def test_search_does_not_depend_on_the_order_trials_finish() -> None:
    """Both criteria's trials in flight at once, answered in every order: the same k_e asked
    and the same results (the next value's prediction is taken from them)."""
    s = ZwidthSettings(model="paddle").resolved()

    def oracle(k: float) -> TrialResult:
        return _result(k, k < 2345.0, k < 4321.0)

    outcomes = set()
    for order in ("fifo", "lifo", "stable_first"):
        x = Searcher("damping", 1.0, s)
        x.activate("passive", 1800.0)
        x.activate("stable", 5000.0)
        flying: list[tuple[float, frozenset[str]]] = []
        asked: list[float] = []
        while not x.done:
            for k, need in x.requests().items():
                if all(k != f[0] for f in flying):
                    flying.append((k, need))
                    asked.append(k)
            if order == "fifo":
                k, _ = flying.pop(0)
            elif order == "lifo":
                k, _ = flying.pop()
            else:
                flying.sort(key=lambda f: "stable" not in f[1])
                k, _ = flying.pop(0)
            x.tell(oracle(k))
        res = x.result()
        outcomes.add((res["k_max"], res["k_max_stable"], tuple(sorted(set(asked)))))
    assert len(outcomes) == 1, outcomes


def test_prediction() -> None:
    assert zwidth.predict([]) is None
    assert zwidth.predict([100.0]) == 100.0
    assert zwidth.predict([100.0, 150.0]) == pytest.approx(225.0)
    assert zwidth.predict([100.0, 1000.0]) == pytest.approx(2000.0)  # ratio clipped at 2
    assert zwidth.predict([100.0, 0.0]) == 0.0


def test_parse_values() -> None:
    assert zwidth.parse_values("paper", "damping") == [5.0 * i for i in range(13)]
    assert zwidth.parse_values(None, "mass")[-1] == pytest.approx(1.68)
    assert len(zwidth.parse_values("paper", "mass")) == 13
    assert zwidth.parse_values("0:10:5", "damping") == [0.0, 5.0, 10.0]
    assert zwidth.parse_values("0.5,2", "damping") == [0.5, 2.0]
    for bad in ("1:0:1", "a:b:c", "-1", "0:1:0"):
        with pytest.raises(ParamError, match="values"):
            zwidth.parse_values(bad, "damping")


def test_pre_contact_snapshot_gives_the_same_trial_as_a_full_run() -> None:
    """A deep copy of the whole Session just before contact, resumed, equals a full run."""
    from hule_viz.session import Session

    s = ZwidthSettings().resolved()
    base, info = zwidth.precontact_session(s)
    assert info["contact_free"] and 2.0 < info["t_snapshot"] < 4.0
    resumed = copy.deepcopy(base, trial.share_robot(base))
    full = Session(trial.session_config(s), channels=False)
    for sess in (resumed, full):
        trial.apply_element(sess, "damping", 5.0, 20000.0)
    a, b = resumed.run(), full.run()
    for key in ("passive", "stable", "E_c_min", "eps", "f_max", "diverged"):
        assert a[key] == b[key], key
    np.testing.assert_array_equal(resumed.trace.table(), full.trace.table())


@pytest.fixture
def tmp_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty writable cache and no bundled results."""
    monkeypatch.setenv("HULE_VIZ_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(cache, "bundled_dir", lambda: tmp_path / "bundled")
    return tmp_path


def test_paddle_sweep_matches_the_closed_forms_and_caches(tmp_cache: Path) -> None:
    """k_max within 10 % of 2B/T (E_c port), k_max_stable within 10 % of 2(b + B)/T."""
    r = zwidth.run_zwidth("damping", [0.5, 2.0], model="paddle", interval_points=0)
    assert r["cache"] == "miss" and r["model"] == "paddle" and r["element"] == "damping"
    for p in r["points"]:
        assert p["k_max"] == pytest.approx(p["k_passivity"], rel=0.10), p
        assert p["k_max_stable"] == pytest.approx(p["k_stability"], rel=0.10), p
    again = zwidth.run_zwidth("damping", [0.5, 2.0], model="paddle", interval_points=0)
    assert again["cache"] == "hit" and again["points"] == r["points"]


def test_results_do_not_depend_on_the_number_of_workers(tmp_cache: Path) -> None:
    s = ZwidthSettings(model="paddle", rel_tol=0.05, criteria=("passive",))
    one = zwidth.run_sweeps(s, {"damping": [1.0, 2.0]}, workers=1)["damping"]["points"]
    two = zwidth.run_sweeps(s, {"damping": [1.0, 2.0]}, workers=2)["damping"]["points"]
    assert one == two


def test_cli_json_keys_and_outputs(tmp_cache: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hule_viz.cli import main

    out = tmp_cache / "out"
    argv = ["zwidth", "--model", "paddle", "--element", "damping", "--values", "1:1:1"]
    assert main([*argv, "--out", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ("element", "model", "points", "eps", "wall_time_s"):
        assert key in r
    p = r["points"][0]
    for key in ("value", "k_max", "k_max_stable", "k_stability", "k_passivity"):
        assert key in p
    assert {Path(f).suffix for f in r["files"].values()} == {".json", ".csv", ".png"}
    assert all(Path(f).stat().st_size > 0 for f in r["files"].values())
    assert main(argv) == 0  # the table, from the cache
    assert "k_passivity" in capsys.readouterr().out


def test_bad_input_names_the_parameter() -> None:
    with pytest.raises(ParamError, match="element"):
        zwidth.run_zwidth("springs")
    with pytest.raises(ParamError, match="workers"):
        zwidth.run_zwidth("mass", workers=0)
    with pytest.raises(ParamError, match="t_f"):
        zwidth.run_zwidth("mass", t_f=0.0)


def test_load_zwidth_curve_reads_the_default_cache(tmp_cache: Path) -> None:
    assert zwidth.load_zwidth_curve("mass") is None
    key = zwidth.params_key(ZwidthSettings(), "mass", zwidth.PAPER_VALUES["mass"])
    points = [{"value": v, "k_max": 100.0 * i} for i, v in enumerate(zwidth.PAPER_VALUES["mass"])]
    zwidth.cache_store(key, {"points": points})
    curve = zwidth.load_zwidth_curve("mass")
    assert curve is not None and len(curve) == 13 and curve[1] == (0.14, 100.0)
    assert zwidth.load_zwidth_curve("nonsense") is None


def test_plots_write_pngs(tmp_path: Path) -> None:
    from hule_viz.analysis.plots import plot_contact, plot_zwidth
    from hule_viz.config import SessionConfig
    from hule_viz.session import Session

    def fake(el: str, unit: str, scale: float) -> dict[str, object]:
        pts = [
            {"value": scale * i, "k_max": 1000.0 + 100 * i, "k_max_stable": 2000.0 + 50 * i}
            for i in range(5)
        ]
        return {"element": el, "model": "hule7", "controller": "vdc", "t_f": 5.0, "unit": unit,
                "param": "x", "points": pts, "critical_value": 4 * scale,
                "eps": {"fraction": 0.02, "min_J": 1e-5}}  # fmt: skip

    png = plot_zwidth({"damping": fake("damping", "Ns/m", 5), "mass": fake("mass", "kg", 0.1)},
                      tmp_path / "z.png")  # fmt: skip
    assert png.stat().st_size > 10_000
    session = Session(SessionConfig(scenario="wall", t_reg=0.0, t_f=0.5))
    session.run(0.3)
    assert plot_contact(session, tmp_path / "c.png").stat().st_size > 10_000
    assert not math.isnan(session.wall.E_c)


# the hule_viz modules a trial imports whose source is NOT in the cache key, and why
_UNHASHED = {
    "hule_viz": "the package's __init__: no numbers",
    "hule_viz._jit": "numba's switch and cache folder",
    "hule_viz._cptr": "typed pointers for compiled code: no arithmetic",
    "hule_viz.errors": "exceptions",
    "hule_viz.resources": "where files live",
    "hule_viz.jsonable": "JSON conversion",
    "hule_viz.commands": "the command model: a trial is built from its configuration",
    "hule_viz.analysis": "the package's __init__",
    "hule_viz.analysis.zwidth": "the package's __init__",
    "hule_viz.analysis.zwidth.settings": "its values are in the key (params_key)",
    "hule_viz.analysis.zwidth.search": "which k_e are tried: SEARCH_VERSION",
    "hule_viz.analysis.zwidth.scheduler": "which k_e are tried: SEARCH_VERSION",
    "hule_viz.analysis.zwidth.checks": "which k_e are tried: SEARCH_VERSION",
    "hule_viz.analysis.zwidth.cache": "the key itself",
    "hule_viz.analysis.zwidth.eps": "a study of its own",
    "hule_viz.analysis.zwidth.executor": "where trials run",
    "hule_viz.analysis.zwidth.workers": "where trials run",
    "hule_viz.analysis.zwidth.report": "the output's form",
    "hule_viz.analysis.zwidth.sweep": "the cache's use",
}
# ... and the packages (with every submodule)
_UNHASHED_PACKAGES = {
    "hule_viz.batch": "equal to the serial path to the bit (tests/test_batch.py)",
}


def _under(module: str, names: Iterable[str]) -> bool:
    return any(module == n or module.startswith(n + ".") for n in names)


def test_every_module_with_a_trials_numbers_is_in_the_cache_key() -> None:
    """A cached result is served while the code hash holds: every module a trial runs must be in
    it, or be listed above with its reason (the verdicts' module was once missing), and every
    name in the key must be a module (a renamed one would silently drop out)."""
    from hule_viz.analysis.zwidth.cache import CODE_MODULES, _sources

    assert [m for m in CODE_MODULES if not _sources(m)] == []
    code = (
        "import sys\n"
        "from hule_viz.analysis.zwidth import ZwidthSettings, batched, trial\n"
        "s = ZwidthSettings().resolved()\n"
        "batched.run_trials(s, [('mass', 0.28, 3000.0, frozenset({'passive'}))])\n"
        "trial.run_trial(s, 'damping', 10.0, 3000.0, frozenset({'passive', 'stable'}))\n"
        "print(' '.join(m for m in sys.modules if m.startswith('hule_viz')))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    hashed = [*CODE_MODULES, *_UNHASHED_PACKAGES]
    loose = [m for m in out.stdout.split() if m not in _UNHASHED and not _under(m, hashed)]
    assert loose == [], f"modules a trial runs but the cache key ignores: {loose}"


@pytest.mark.parametrize("element", ["damping", "mass", "tdpa"])
def test_the_shipped_results_are_this_codes(element: str) -> None:
    """The bundled cache answers the paper's grids (and TDPA's) with this code: a change to a
    module of the code hash must regenerate them (docs/zwidth.md, "Regenerating the shipped
    results"), or the page and ``hule-viz zwidth`` would recompute them on every machine."""
    s = ZwidthSettings().resolved()
    key = cache.params_key(s, element, zwidth.PAPER_VALUES[element])
    path = cache.cache_path(key, cache.bundled_dir())
    assert path.is_file(), path
    data = json.loads(path.read_text())
    assert data["key"] == json.loads(json.dumps(key))
    assert data["code_hash"] == cache.code_hash(controller=s.controller), "regenerate: " + str(path)
