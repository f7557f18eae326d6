"""The live page's shipped Z-width maps: both elements on the ideal and the able plant, judged
on the energy the page's light judges, under the key the page's Z-width tab looks up.

    python benchmarks/page_zwidth_maps.py --write [--workers 2]    # into assets/zwidth/cache
    python benchmarks/page_zwidth_maps.py --plant able              # a scratch cache

For each plant it runs ``hule-viz zwidth --elements damping,mass --plant P --energy E
--no-cache --workers N --json`` (E: the light's energy of a default session on that plant,
:func:`hule_viz.server.viewer.status.light_of`), with ``--cache-dir assets/zwidth/cache`` when
``--write`` is given (else a scratch folder), then checks that the tab's lookup
(:func:`hule_viz.server.viewer.zwidth_maps.find_map`) finds each map for that plant's default
session. Prints, per plant and element, the energy, the wall time [s], the trial count and the
k_max [N/m] per element value. Run it after any change to a module of the Z-width code hash
(docs/zwidth.md, "Regenerating the shipped results"): ``tests/test_viewer_zwidth.py`` fails on
a stale able map.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ELEMENTS = ("damping", "mass")
CLI = "import sys; from hule_viz.cli import main; sys.exit(main(sys.argv[1:]))"
"""``hule-viz`` run by this interpreter."""


def _default_state(plant: str) -> tuple[Any, dict[str, Any]]:
    """(config, published-like status) of a default session on ``plant``."""
    from hule_viz.config import SessionConfig
    from hule_viz.plant_config import make_plant_config
    from hule_viz.session import Session, session_status

    cfg = SessionConfig()
    cfg.plant = make_plant_config(plant)
    cfg = cfg.validate()
    st = {**session_status(Session(cfg)), "plant": plant, "plant_set": {}}
    return cfg, st


def page_maps(plant: str, workers: int, cache_dir: Path) -> dict[str, Any]:
    """Compute ``plant``'s maps into ``cache_dir``; the figures and the lookup's check."""
    from hule_viz.analysis import zwidth
    from hule_viz.server.viewer.status import light_of
    from hule_viz.server.viewer.zwidth_maps import find_map, target_of

    cfg, st = _default_state(plant)
    energy = light_of(st)["energy"]
    cmd = [
        sys.executable, "-c", CLI, "zwidth", "--elements", ",".join(ELEMENTS),
        "--plant", plant, "--energy", energy, "--cache-dir", str(cache_dir), "--no-cache",
        "--workers", str(workers), "--json",
    ]  # fmt: skip
    t0 = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    results = json.loads(out.stdout)["results"]
    rows: dict[str, Any] = {}
    for el in ELEMENTS:
        r = results[el]
        st_el = dict(st, params=dict(st["params"], element=el))
        target = target_of(st_el, energy, zwidth.PAPER_VALUES[el])
        env = {"HULE_VIZ_CACHE": str(cache_dir.parent)}  # the lookup reads cache_dir first
        old = {k: os.environ.get(k) for k in env}
        os.environ.update(env)
        try:
            view = find_map(target, zwidth.PAPER_VALUES[el], cfg)
        finally:
            for k, v in old.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        rows[el] = {
            "energy": energy,
            "trials": r.get("physical_trials"),
            "k_max": {p["value"]: p["k_max"] for p in r["points"]},
            "found_by_the_tab": view is not None
            and view.curve == sorted((p["value"], p["k_max"]) for p in r["points"]),
            "cache_file": r.get("cache_file"),
        }
    return {"plant": plant, "wall_s": wall, "elements": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", choices=("ideal", "able", "both"), default="both")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--write", action="store_true", help="into assets/zwidth/cache")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    plants = ("ideal", "able") if args.plant == "both" else (args.plant,)
    with tempfile.TemporaryDirectory() as tmp:
        folder = ROOT / "assets" / "zwidth" / "cache" if args.write else Path(tmp) / "zwidth"
        res = [page_maps(p, args.workers, folder) for p in plants]
    if args.json:
        print(json.dumps(res))
        return
    for r in res:
        print(f"{r['plant']}: {r['wall_s']:.1f} s wall")
        for el, row in r["elements"].items():
            pts = ", ".join(f"{v:g}: {k:.0f}" for v, k in row["k_max"].items())
            print(f"  {el} ({row['energy']} energy, {row['trials']} trials, found by the tab: "
                  f"{row['found_by_the_tab']}): {pts}")  # fmt: skip
    if not all(row["found_by_the_tab"] for r in res for row in r["elements"].values()):
        sys.exit("a map is not where the page's Z-width tab looks")


if __name__ == "__main__":
    main()
