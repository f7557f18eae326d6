"""Re-judge the paper's claims on the ``able`` plant beside ``ideal`` (docs/judged.md).

Reruns every result of docs/judged.md through the public command line and prints its tables
(Markdown). Sections (all by default, in this order; each can be run alone):

- ``fig4bc``: Fig. 4b-c, the wall at k_e = 2500 N/m, t_f = 5 s, element none / b_e = 5 /
  m_d = 0.14, both profiles (``hule-viz run ... --plot``), and for the unstable runs the
  order in which the trace's channels start to grow (which channel goes first);
- ``table1``: Table I (``hule-viz compare [--plant able] --json``) and the passivity of its
  task (``hule-viz run --scenario square ...``);
- ``ablation``: the able plant with one non-ideality removed at a time (a diagnosis);
- ``fig4a``: the paper's Z-width grid, damping and mass, both profiles (``hule-viz zwidth``)
  and the figure ``docs/figures/judged_zwidth.png``;
- ``tdpa``: the TDPA sweep, both profiles;
- ``one_factor``: ``hule-viz study studies/one_factor.toml`` (figure
  ``docs/figures/one_factor.png``), the ranking table and ``docs/figures/one_factor_ranking.png``;
- ``spot``: the single runs the text quotes (dampers on a 10 N/m wall, TDPA, friction, lag).

Usage::

    python benchmarks/judge.py                      # everything (~12 min on 2 cores)
    python benchmarks/judge.py fig4bc table1        # some sections
    python benchmarks/judge.py --reuse              # print the tables from the last outputs

Outputs (JSON, CSV, traces) go to ``--work`` (default ``build/judged``); figures to
``docs/figures``. Z-width sweeps use the user cache (``--no-cache`` recomputes them).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np
from _judge_common import (
    FIG,
    PROFILES,
    ROOT,
    _close,
    _cmd,
    _f,
    _k,
    _read_trace,
    growth_order,
)
from _judge_plots import _plot_fig4a, _plot_fig4bc, _plot_one_factor

ELEMENTS_4BC = ("none", "damping", "mass")
SECTIONS = ("fig4bc", "table1", "ablation", "fig4a", "tdpa", "one_factor", "spot")


# --- Fig. 4b-c ------------------------------------------------------------------------------


def fig4bc(work: Path, reuse: bool) -> dict:
    res = {}
    for plant in PROFILES:
        for el in ELEMENTS_4BC:
            args = ["run", "--scenario", "wall", "--tf", "5", "--ke", "2500", "--element", el,
                    "--be", "5", "--md", "0.14", "--plant", plant,
                    "--plot", str(FIG / f"judged_contact_{plant}_{el}.png"),
                    "--out", str(work / f"trace_{plant}_{el}.csv"), "--json"]  # fmt: skip
            r = _cmd(args, work / f"run_{plant}_{el}.json", reuse)
            if r is not None and (r.get("diverged") or r.get("safety_cut")):
                r["growth"] = growth_order(work / f"trace_{plant}_{el}.csv")
            res[(plant, el)] = r
    _plot_fig4bc(work, FIG / "judged_fig4bc.png")
    print("\n### Fig. 4b-c: the wall at k_e = 2500 N/m, t_f = 5 s\n")
    print(
        "(E_meas: eq. 27 on the measured penetration the wall force is computed from and the "
        "commanded force, what the device's encoders see and the paper plots; E_c: the same "
        "integral on the TRUE handle motion, the port energy only a simulation has)\n"
    )
    print(
        "| profile | element | passive, measured | passive, port | stable "
        "| E_meas min / end [mJ] | eps_meas [mJ] | E_c min / end [mJ] | eps [mJ] | F_max [N] "
        "| end |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    label = {"none": "none", "damping": "b_e = 5 Ns/m", "mass": "m_d = 0.14 kg"}
    for (plant, el), r in res.items():
        if r is None:
            print(f"| {plant} | {label[el]} | failed | | | | | | | | |")
            continue
        cut = r.get("safety_cut")
        end = (f"diverged at t = {r['sim_time_s']:.3f} s ({r['diverge_reason']})"
               if r["diverged"] else r["stability"])  # fmt: skip
        if cut:
            end = f"safety cut at t = {cut['t']:.3f} s ({cut['reason']})"
        print(
            f"| {plant} | {label[el]} | {_f(r['passive_measured'])} | {_f(r['passive'])} "
            f"| {_f(r['stable'])} | {1e3 * r['E_meas_min']:.1f} / {1e3 * r['E_meas_end']:.1f} "
            f"| {1e3 * r['eps_meas']:.2f} | {1e3 * r['E_c_min']:.2f} / {1e3 * r['E_c_end']:.1f} "
            f"| {1e3 * r['eps']:.2f} | {r['f_max']:.1f} | {end} |"
        )
    div = {k: r for k, r in res.items() if r and r.get("growth", {}).get("first_contact")}
    if div:
        print(
            "\n### Unstable runs: what grows first (ms after first contact; a channel 'grows' "
            "when its 10 ms peak-to-peak exceeds 10x its value over the first 10 ms of "
            "contact)\n"
        )
        print(
            "| run | first 6 channels to grow | first saturated torques [ms] "
            "| ptp motor-side / true penetration (last 30 ms) |"
        )
        print("| --- | --- | --- | --- |")
        for (plant, el), r in div.items():
            g = r["growth"]
            order = sorted(g["grow"].items(), key=lambda kv: kv[1])[:6]
            sat = sorted(g["saturation"].items(), key=lambda kv: kv[1][0])[:3]
            print(
                f"| {plant} {el} | {', '.join(f'{k} {1e3 * v:.0f}' for k, v in order)} "
                f"| {', '.join(f'{k} {1e3 * v[0]:.0f} (+-{v[1]:g} N m)' for k, v in sat)} "
                f"| {g['ptp_delta_over_true']:.1f} |"
            )
            mh = {k: v for k, v in g["grow"].items() if k.startswith("m_hat")}
            if mh:
                k0 = min(mh, key=mh.get)
                print(
                    f"|  | (first NAL estimate to grow: {k0} at {1e3 * mh[k0]:.0f} ms; "
                    f"rendered until {1e3 * (g['end'] - g['first_contact']):.0f} ms after "
                    "contact) | | |"
                )
    return res


# --- why able goes unstable: each non-ideality removed from able alone (a diagnosis) ---

REMOVALS = (
    ("(able as is)", []),
    ("delay = 0", ["delay=0"]),
    ("tau_a = 0", ["tau_a=0"]),
    ("k_j = 0 (rigid drives)", ["k_j=0"]),
    ("f_coulomb = 0", ["f_coulomb=0"]),
    ("k_cuff = 0 (rigid cuffs)", ["k_cuff=0"]),
    ("ideal force sensor", ["fs_cutoff_hz=0", "fs_delay=0", "fs_noise=0"]),
)
ABLATION_WALLS = (("none", "2500"), ("damping", "500"))


def ablation(work: Path, reuse: bool) -> dict:
    res = {}
    for el, ke in ABLATION_WALLS:
        for name, sets in REMOVALS:
            args = ["run", "--scenario", "wall", "--tf", "5", "--ke", ke, "--element", el,
                    "--be", "5", "--plant", "able", "--json"]  # fmt: skip
            for kv in sets:
                args += ["--plant-set", kv]
            tag = "_".join(kv.replace("=", "") for kv in sets) or "able"
            res[(el, name)] = _cmd(args, work / f"ablate_{el}_{ke}_{tag}.json", reuse)
    print("\n### Able with one non-ideality removed (diagnosis only; not a profile)\n")
    print("(passive: on the measured energy / on the port energy; active: the measured energy "
          "went below -eps_meas; cut: the safety layer cut the drives)\n")
    print("| removed | none, 2500 N/m | b_e = 5 Ns/m, 500 N/m |")
    print("| --- | --- | --- |")

    def cell(r: dict | None) -> str:
        if r is None:
            return "failed"
        if r["diverged"]:
            return f"diverges at {r['sim_time_s']:.2f} s"
        cut = r.get("safety_cut")
        if cut:
            active = "active, " if not r["passive_measured"] else ""
            return f"{active}cut at {cut['t']:.2f} s"
        return (
            f"passive {_f(r['passive_measured'])} / {_f(r['passive'])}, stable "
            f"{_f(r['stable'])} (E_meas min {1e3 * r['E_meas_min']:.2f} mJ, eps_meas "
            f"{1e3 * r['eps_meas']:.2f} mJ)"
        )

    for name, _ in REMOVALS:
        print(f"| {name} | " + " | ".join(cell(res[(el, name)]) for el, _ in ABLATION_WALLS) + " |")
    return res


# --- Table I --------------------------------------------------------------------------------


def table1(work: Path, reuse: bool) -> dict:
    res = {}
    for plant in PROFILES:
        args = ["compare", "--json"] + (["--plant", plant] if plant != "ideal" else [])
        res[plant] = _cmd(args, work / f"compare_{plant}.json", reuse)
    print("\n### Table I (square path, t_f = 2 s, k_e = 1000 N/m, m_d = 0.14 kg; RMS)\n")
    print(
        "| controller | profile | e_pz [mm] | e_pxy [mm] | e_o [deg] | F_max [N] | tau [N m] "
        "| contact transitions | stable | passive |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    keys = ("e_pz_mm", "e_pxy_mm", "e_o_deg", "f_max", "tau")

    def _rows(d: dict | None) -> list[dict]:  # the table's rows, then the paper's-gains VDC
        if not d:
            return []
        extra = [{**x, "controller": f"{x['controller']} (paper's gains)"}
                 for x in d.get("extra_rows", [])]  # fmt: skip
        return [*d["rows"], *extra]

    ctrls = [r["controller"] for r in _rows(res["ideal"])]
    for c in ctrls:
        paper = None
        for plant in PROFILES:
            r = next((x for x in _rows(res[plant]) if x["controller"] == c), None)
            if r is None:
                continue
            paper = r.get("paper") or paper
            print(
                f"| {c} | {plant} | "
                + " | ".join(_f(r[k]) for k in keys)
                + f" | {r['contact_transitions']} | {_f(r['stable'])} | {_f(r['passive'])} |"
            )
        if paper:
            print(f"| {c} | paper | " + " | ".join(_f(paper[k]) for k in keys) + " | | | |")
    print(
        "\nPassivity of the Table I task, VDC + NAL with the paper's gains (hule-viz run --scenario"
        " square --tf 2 --ke 1000 --element mass --md 0.14 --plant PROFILE --json):\n"
    )
    print(
        "| profile | passive | stable | E_c min [mJ] | eps [mJ] | E_c end [mJ] | contact entries |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for plant in PROFILES:
        r = _cmd(["run", "--scenario", "square", "--tf", "2", "--ke", "1000", "--element", "mass",
                  "--md", "0.14", "--plant", plant, "--json"],
                 work / f"square_{plant}.json", reuse)  # fmt: skip
        if r:
            print(
                f"| {plant} | {_f(r['passive'])} | {_f(r['stable'])} | {1e3 * r['E_c_min']:.2f} "
                f"| {1e3 * r['eps']:.2f} | {1e3 * r['E_c_end']:.2f} | {r['contact_entries']} |"
            )
    for plant in PROFILES:
        d = res[plant]
        if d and d.get("ranking"):
            diff = [k for k, v in d["ranking"].items() if v["differs"]]
            print(
                f"\n{plant}: ranking differs from the paper's in: {', '.join(diff) or 'none'}"
                f" (ours: "
                + "; ".join(f"{k} {'<'.join(v['ours'])}" for k, v in d["ranking"].items())
                + ")"
            )
    return res


# --- Fig. 4a and TDPA -----------------------------------------------------------------------


def _zwidth(
    work: Path, reuse: bool, plant: str, element: str, no_cache: bool, energy: str = "port"
) -> dict | None:
    tag = f"zw_{plant}_{element}" + ("" if energy == "port" else f"_{energy}")
    args = [
        "zwidth",
        "--element",
        element,
        "--values",
        "paper",
        "--workers",
        "2",
        "--plant",
        plant,
        "--energy",
        energy,
        "--out",
        str(work / tag),
        "--json",
    ]
    if no_cache:
        args.insert(-1, "--no-cache")
    return _cmd(args, work / f"{tag}.json", reuse)


def fig4a(work: Path, reuse: bool, no_cache: bool) -> dict:
    res = {(p, e): _zwidth(work, reuse, p, e, no_cache)
           for p in PROFILES for e in ("damping", "mass")}  # fmt: skip
    meas = {(p, e): _zwidth(work, reuse, p, e, no_cache, "measured")
            for p in PROFILES for e in ("damping", "mass")}  # fmt: skip
    print("\n### Fig. 4a: k_max [N/m] per element value (paper grid, t_f = 5 s)\n")
    print(
        "(passive: the passivity boundary on the measured energy E_meas / on the port energy "
        "E_c; a trial that ends in a safety cut is neither passive nor stable)\n"
    )
    for el, param, unit in (("damping", "b_e", "Ns/m"), ("mass", "m_d", "kg")):
        print(
            f"\n| {param} [{unit}] | ideal passive, measured / port | ideal stable "
            "| able passive, measured / port | able stable |"
        )
        print("| --- | --- | --- | --- | --- |")
        pts = {p: {q["value"]: q for q in (res[(p, el)] or {}).get("points", [])} for p in PROFILES}
        mpts = {p: {q["value"]: q for q in (meas[(p, el)] or {}).get("points", [])}
                for p in PROFILES}  # fmt: skip
        for v in sorted(set().union(*(pts[p].keys() for p in PROFILES))):
            cells = []
            for p in PROFILES:
                q, m = pts[p].get(v), mpts[p].get(v)
                both = f"{_k(m['k_max']) if m else '-'} / {_k(q['k_max']) if q else '-'}"
                cells += [both, _k(q["k_max_stable"]) if q else "-"]
            print(f"| {v:g} | " + " | ".join(cells) + " |")
        print(
            "\n| profile | critical value (k_max = 0 from) "
            "| mean passive k_max over the grid [N/m] "
            "| trials | wall [s] | cache |"
        )
        print("| --- | --- | --- | --- | --- | --- |")
        for p in PROFILES:
            r = res[(p, el)]
            if r:
                mean = float(np.mean([q["k_max"] or 0.0 for q in r["points"]]))
                crit = "none (k_max > 0 throughout the grid)"
                if r["critical_source"].startswith("first"):
                    crit = f"{r['critical_value']:g} {unit}"
                print(
                    f"| {p} | {crit} | {mean:.0f} | {r['trials']} | {r['wall_time_s']:.0f} "
                    f"| {r['cache']} |"
                )
    _plot_fig4a(res, FIG / "judged_zwidth.png")
    return res


def tdpa(work: Path, reuse: bool, no_cache: bool) -> dict:
    res = {p: _zwidth(work, reuse, p, "tdpa", no_cache) for p in PROFILES}
    print("\n### TDPA: k_max [N/m] per saturation value (paper grid of the tdpa element)\n")
    r0 = next((r for r in res.values() if r), None)
    if r0 is None:
        return res
    print(
        f"| {r0['param']} [{r0['unit']}] "
        "| ideal passive | ideal stable | able passive | able stable |"
    )
    print("| --- | --- | --- | --- | --- |")
    pts = {p: {q["value"]: q for q in (res[p] or {}).get("points", [])} for p in PROFILES}
    for v in sorted(set().union(*(pts[p].keys() for p in PROFILES))):
        cells = []
        for p in PROFILES:
            q = pts[p].get(v)
            cells += [_k(q["k_max"]), _k(q["k_max_stable"])] if q else ["-", "-"]
        print(f"| {v:g} | " + " | ".join(cells) + " |")
    return res


# --- one-factor study -----------------------------------------------------------------------


def one_factor(work: Path, reuse: bool, no_cache: bool) -> list[dict]:
    import csv

    out = work / "one_factor"
    csv_path = out / "one_factor.csv"
    if not (reuse and csv_path.exists()):
        args = ["study", "studies/one_factor.toml", "--workers", "2", "--out", str(out), "--json"]
        if no_cache:
            args.insert(-1, "--no-cache")
        _cmd(args, work / "one_factor.json", False)
    if not csv_path.exists():
        print("one_factor: no CSV", file=sys.stderr)
        return []
    shutil.copyfile(out / "one_factor.png", FIG / "one_factor.png")
    with csv_path.open() as fh:
        rows = list(csv.DictReader(fh))
    factors = [
        c
        for c in rows[0]
        if c
        not in (
            "point",
            "element",
            "param",
            "unit",
            "value",
            "k_max",
            "k_max_stable",
            "trials",
            "cache",
        )
    ]
    by_point: dict[str, dict] = {}
    for r in rows:
        pt = by_point.setdefault(
            r["point"],
            {"factor": next((f"{f} = {r[f]}" for f in factors if r[f] != ""), "?"), "k": {}},
        )
        pt["k"][(r["element"], float(r["value"]))] = (
            float(r["k_max"]) if r["k_max"] else None,
            float(r["k_max_stable"]) if r["k_max_stable"] else None,
        )
    print("\n### One factor at a time from the ideal plant: k_max passive / stable [N/m]\n")
    cols = [("damping", 0.0), ("damping", 20.0), ("mass", 0.14), ("mass", 0.28)]
    print("| factor | b_e = 0 | b_e = 20 | m_d = 0.14 | m_d = 0.28 | mass above damping? |")
    print("| --- | --- | --- | --- | --- | --- |")
    for pt in by_point.values():
        k = pt["k"]
        cells = [" / ".join(_k(x) for x in k.get(c, (None, None))) for c in cols]
        verdicts = []
        for i, crit in enumerate(("passive", "stable")):
            vals = [k.get(c, (None, None))[i] for c in cols]
            if None in vals:
                verdicts.append(f"{crit}: -")
                continue
            b0, b20, m1, m2 = vals
            if min(m1, m2) > b20 * 1.05 and max(m1, m2) > b0 * 1.05:
                v = "yes"
            elif _close(min(m1, m2), b20) and _close(max(m1, m2), b0):
                v = "tie"
            else:
                v = "no"
            verdicts.append(f"{crit}: {v}")
        print(f"| {pt['factor']} | " + " | ".join(cells) + f" | {'; '.join(verdicts)} |")
    _plot_one_factor(by_point, cols, FIG / "one_factor_ranking.png")
    print(
        "\n('mass above damping': both m_d values above k_max at b_e = 20 and at least one above"
        " the bare wall b_e = 0, each by more than the search's 5 % resolution; 'tie': within it)"
    )
    return rows


# --- spot checks quoted in docs/judged.md -------------------------------------------------

SPOT = (
    ("able, b_e = 10 Ns/m on a 10 N/m wall", ["--ke", "10", "--element", "damping", "--be", "10",
                                             "--plant", "able"]),
    ("able, b_e = 60 Ns/m on a 10 N/m wall", ["--ke", "10", "--element", "damping", "--be", "60",
                                             "--plant", "able"]),
    ("able, b_e = 5 Ns/m on a 100 N/m wall", ["--ke", "100", "--element", "damping", "--be", "5",
                                             "--plant", "able"]),
    ("able, tdpa (alpha_max 200 Ns/m), 2500 N/m", ["--ke", "2500", "--element", "tdpa",
                                                  "--plant", "able"]),
    *((f"ideal + f_coulomb 1 %, bare, {k} N/m", ["--ke", str(k), "--element", "none", "--plant",
                                                 "ideal", "--plant-set", "f_coulomb=0.01"])
      for k in (1750, 2500, 3500, 5000)),
    ("ideal + tau_a 0.4 ms, m_d = 0.28 kg, 50 kN/m", ["--ke", "50000", "--element", "mass",
                                                     "--md", "0.28", "--plant", "ideal",
                                                     "--plant-set", "tau_a=0.0004"]),
)  # fmt: skip


def spot(work: Path, reuse: bool) -> dict:
    res = {}
    for i, (name, args) in enumerate(SPOT):
        extra = []
        if "tdpa" in args:
            extra = ["--out", str(work / "trace_able_tdpa.csv")]
        res[name] = _cmd(["run", "--scenario", "wall", "--tf", "5", *args, *extra, "--json"],
                         work / f"spot_{i}.json", reuse)  # fmt: skip
    print("\n### Spot checks (hule-viz run --scenario wall --tf 5 ...)\n")
    print("| run | passive, measured / port | stable | verdict | E_meas / E_c min [mJ] "
          "| F_max [N] |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, r in res.items():
        if r is None:
            print(f"| {name} | failed | | | | |")
            continue
        how = f"diverged at {r['sim_time_s']:.2f} s" if r["diverged"] else r["stability"]
        print(
            f"| {name} | {_f(r['passive_measured'])} / {_f(r['passive'])} | {_f(r['stable'])} "
            f"| {how} | {1e3 * r['E_meas_min']:.2f} / {1e3 * r['E_c_min']:.2f} "
            f"| {r['f_max']:.1f} |"
        )
    tr = work / "trace_able_tdpa.csv"
    if tr.exists():
        c = _read_trace(tr)
        t0 = c["t"][np.nonzero(c["f_c"] > 0)[0][0]]
        neg = np.nonzero((c["t"] >= t0) & (c["E_meas"] < 0))[0]
        act = np.nonzero((c["t"] >= t0) & (c["f_damp"] != 0))[0]
        print(
            f"\nable tdpa at 2500 N/m: E_meas first < 0 at "
            f"{1e3 * (c['t'][neg[0]] - t0):.0f} ms after "
            f"contact, TDPA force first non-zero at {1e3 * (c['t'][act[0]] - t0):.0f} ms"
            if len(neg) and len(act)
            else ""
        )
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sections", nargs="*", help=f"some of {', '.join(SECTIONS)} (default: all)")
    ap.add_argument("--work", type=Path, default=ROOT / "build" / "judged")
    ap.add_argument("--reuse", action="store_true", help="print from the last outputs in --work")
    ap.add_argument("--no-cache", action="store_true", help="recompute the Z-width sweeps")
    a = ap.parse_args(argv)
    sections = a.sections or list(SECTIONS)
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        ap.error(f"unknown section(s) {bad}; valid: {', '.join(SECTIONS)}")
    a.work.mkdir(parents=True, exist_ok=True)
    FIG.mkdir(parents=True, exist_ok=True)
    for s in sections:
        if s == "fig4bc":
            fig4bc(a.work, a.reuse)
        elif s == "table1":
            table1(a.work, a.reuse)
        elif s == "ablation":
            ablation(a.work, a.reuse)
        elif s == "fig4a":
            fig4a(a.work, a.reuse, a.no_cache)
        elif s == "tdpa":
            tdpa(a.work, a.reuse, a.no_cache)
        elif s == "one_factor":
            one_factor(a.work, a.reuse, a.no_cache)
        elif s == "spot":
            spot(a.work, a.reuse)
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
