"""Calibrate the ``able`` plant profile on the bare device (docs/device.md, "Calibration").

    python benchmarks/calibrate.py              # the staged search (26 s on 2 cores)
    python benchmarks/calibrate.py --check      # only the four checks of the chosen profile
    python benchmarks/calibrate.py --jobs 1

Target (the paper's observations on the bare device only, never the damping elements):

A. Fig. 4b: the bare wall (element none) at k_e = 2500 N/m, t_f = 5 s is NOT passive on the
   measured energy E_meas (eq. 27 on the encoders, what the paper plotted), and with a margin:
   at 2000 N/m neither (A2), so the bare boundary lies clearly below 2500 N/m;
B. Fig. 5: square path, t_f 5 s, k_e 1000 N/m: e_o < 1 deg, x-y error < 1 cm, no divergence
   and no safety cut;
C. Fig. 6: square path, t_f 2 s, k_e 1000 N/m: x-y < 1 cm, e_o < 2 deg (the same);
D. Fig. 7: square path, t_f 2 s, k_e 1500 N/m: stable (the same).

(B-D with the paper's varying virtual mass m_d = 0.14 kg, as in the paper's figures.)

Search: the fixed values (sensors, cuffs, accelerometer) sit inside their published ranges
(docs/device.md); the swept ones are the loop delay d, the current-loop lag tau_a, the
transmission stiffness k_j with its damping c_j, and the Coulomb friction f_coulomb, each over
its published range. Candidates are ordered from the mildest device (least delay and lag,
stiffest transmission, most friction) to the harshest; A is run on each in that order, and
B-D on those that pass A. The first candidate passing all five is chosen. If none does, the
script prints the candidate that came closest (passes B-D with the lowest bare-wall E_c margin)
and says so.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hule_viz.config import SessionConfig  # noqa: E402
from hule_viz.plant_config import PLANT_PROFILES, PlantConfig, make_plant_config  # noqa: E402
from hule_viz.presets import build_session  # noqa: E402

FIXED: dict[str, Any] = {
    name: PLANT_PROFILES["able"].get(name, getattr(PlantConfig(), name))
    for name in (
        "compliant_joints", "k_cuff", "c_cuff", "fs_cutoff_hz", "fs_delay", "fs_noise",
        "accel_estimator", "accel_noise", "accel_bias", "v_stribeck", "z_presliding",
    )
}  # fmt: skip
"""Values not swept (each inside its published range, docs/device.md)."""

SWEEP: dict[str, list[Any]] = {
    "delay": [1, 2],
    "tau_a": [1e-4, 3e-4],
    "k_j": [10000.0, 5000.0, 3000.0, 2000.0],
    "c_j": [3.0, 1.0],
    "f_coulomb": [0.01, 0.005],
}
"""Swept values, mildest first (published ranges, docs/device.md)."""

CHECKS: dict[str, dict[str, Any]] = {
    "A": {"scenario": "wall", "t_f": 5.0, "k_e": 2500.0, "element": "none"},
    "A2": {"scenario": "wall", "t_f": 5.0, "k_e": 2000.0, "element": "none"},
    "B": {"scenario": "square", "t_f": 5.0, "k_e": 1000.0, "element": "mass"},
    "C": {"scenario": "square", "t_f": 2.0, "k_e": 1000.0, "element": "mass"},
    "D": {"scenario": "square", "t_f": 2.0, "k_e": 1500.0, "element": "mass"},
}


def run_check(plant: dict[str, Any], check: str) -> dict[str, Any]:
    """Run one check on the plant ``plant`` (overrides of the ideal defaults)."""
    c = CHECKS[check]
    cfg = SessionConfig(
        scenario=c["scenario"], t_f=c["t_f"], plant=make_plant_config("ideal", plant)
    )
    cfg.env.k_e = c["k_e"]
    cfg.env.element = c["element"]
    s = build_session(cfg)
    r = s.run()
    err = r.get("max_err", {})
    out = {
        "passive": bool(r["passive_measured"]),
        "diverged": bool(r["diverged"]) or r["safety_cut"] is not None,
        "E_margin": float(r["E_meas_min"] / r["eps_meas"]),
        "e_xy_mm": float(err.get("e_pxy_mm", float("nan"))),
        "e_o_deg": float(err.get("e_o_deg", float("nan"))),
        "stability": r["stability"],
    }
    out["ok"] = verdict(check, out)
    return out


def verdict(check: str, r: dict[str, Any]) -> bool:
    """Whether a check's result meets its target (see the module docstring)."""
    if check in ("A", "A2"):
        return not r["passive"]
    if r["diverged"]:
        return False
    if check == "B":
        return r["e_o_deg"] < 1.0 and r["e_xy_mm"] < 10.0
    if check == "C":
        return r["e_o_deg"] < 2.0 and r["e_xy_mm"] < 10.0
    return True


def candidates() -> list[dict[str, Any]]:
    """Every swept combination with the fixed values, mildest first."""
    keys = list(SWEEP)
    out = []
    for values in itertools.product(*(SWEEP[k] for k in keys)):
        out.append({**FIXED, **dict(zip(keys, values, strict=True))})
    harsh = {k: {v: i for i, v in enumerate(SWEEP[k])} for k in keys}
    out.sort(key=lambda p: sum(harsh[k][p[k]] for k in keys))
    return out


def _job(args: tuple[dict[str, Any], str]) -> tuple[str, dict[str, Any]]:
    plant, check = args
    return json.dumps(plant, sort_keys=True), run_check(plant, check)


def search(jobs: int, batch: int) -> dict[str, Any]:
    cands = candidates()
    tried: list[dict[str, Any]] = []
    with ProcessPoolExecutor(jobs) as ex:
        for i in range(0, len(cands), batch):
            chunk = cands[i : i + batch]
            res_a = dict(ex.map(_job, [(p, "A") for p in chunk]))
            res_a2 = dict(
                ex.map(
                    _job, [(p, "A2") for p in chunk if res_a[json.dumps(p, sort_keys=True)]["ok"]]
                )
            )
            for key, r in res_a2.items():
                if not r["ok"]:
                    res_a[key] = {**res_a[key], "ok": False, "A2": r}
            passing = [p for p in chunk if res_a[json.dumps(p, sort_keys=True)]["ok"]]
            for p in chunk:
                key = json.dumps(p, sort_keys=True)
                print(
                    f"A {'pass' if res_a[key]['ok'] else 'fail'} "
                    f"E_min/eps {res_a[key]['E_margin']:8.2f} {_short(p)}",
                    flush=True,
                )
            for p in passing:
                key = json.dumps(p, sort_keys=True)
                res = {"A": res_a[key], **dict(zip("BCD", _ordered(ex, p), strict=True))}
                tried.append({"plant": p, "results": res})
                print(f"  B-D {[res[c]['ok'] for c in 'BCD']} {_short(p)}", flush=True)
                if all(res[c]["ok"] for c in "ABCD"):
                    res["A2"] = res_a2[key]
                    return {"chosen": p, "results": res, "reached": True}
    best = min(
        (t for t in tried if all(t["results"][c]["ok"] for c in "BCD")),
        key=lambda t: t["results"]["A"]["E_margin"],
        default=None,
    )
    return {"chosen": best and best["plant"], "results": best and best["results"], "reached": False}


def _ordered(ex: ProcessPoolExecutor, plant: dict[str, Any]) -> list[dict[str, Any]]:
    return [r for _, r in ex.map(_job, [(plant, c) for c in "BCD"])]


def _short(p: dict[str, Any]) -> str:
    return " ".join(f"{k}={p[k]:g}" for k in SWEEP)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--check", action="store_true", help="only check the committed able profile")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--json", action="store_true", help="print one JSON object at the end")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.check:
        plant = dict(PLANT_PROFILES["able"])
        names = ["A", "A2", "B", "C", "D"]
        with ProcessPoolExecutor(args.jobs) as ex:
            res = dict(zip(names, [r for _, r in ex.map(_job, [(plant, c) for c in names])],
                           strict=True))  # fmt: skip
        out = {"chosen": plant, "results": res, "reached": all(r["ok"] for r in res.values())}
    else:
        out = search(args.jobs, batch=2 * args.jobs)
    out["seconds"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"\n{'reached' if out['reached'] else 'NOT reached'} in {out['seconds']:.0f} s")
    if out["chosen"]:
        print("values:", json.dumps(out["chosen"], sort_keys=True))
        for c, r in out["results"].items():
            print(
                f"  {c} {CHECKS[c]}: {'ok' if r['ok'] else 'FAIL'} passive={r['passive']} "
                f"diverged={r['diverged']} E_min/eps={r['E_margin']:.2f} "
                f"x-y={r['e_xy_mm']:.1f} mm e_o={r['e_o_deg']:.2f} deg ({r['stability']})"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
