"""07 - A study file: a grid of Z-width sweeps written as data, run, and checked by theory.

What it teaches:

- a study (TOML or JSON, :mod:`hule_viz.analysis.zwidth.study`) names the damping element, its
  values, the fixed settings (``[base]``), the factors to vary (``[grid]``: any parameter of
  the table or ``plant.<field>``) and the search (``[search]``); ``hule-viz study FILE`` runs
  it from the command line, and every point is validated before the first trial;
- each point is one cached Z-width sweep: the largest wall stiffness k_e that stays passive
  (``k_max``, the E_c test of eq. 27) and stable (``k_max_stable``);
- on the 1-DoF paddle the stable limit has a closed form, K = (b + B) / (T (1/2 + d)) for
  physical damping b, virtual damping B, sample period T and a delay of d samples
  (docs/theory.md#closed-forms): the study's bisection lands within its 5 % tolerance of it.

Run: ``python examples/07_study_file.py [OUTDIR]`` (about half a minute); writes the study
file, its CSV and figure, and the sweeps' cache into OUTDIR (default: a new temporary folder).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from hule_viz.analysis import paddle
from hule_viz.analysis.zwidth.study import load_study, run_study, write_study

STUDY = """\
name = "paddle_delay"
element = "damping"
values = [0, 0.5]          # virtual damping B [Ns/m]
[base]
model = "paddle"           # the 1-DoF paddle, m = 0.2 kg, b = 1 Ns/m
[grid]
delay = [0, 1]             # loop delay d [samples]
[search]
rel_tol = 0.05             # bisect k_e to 5 %
"""


def main(outdir: Path) -> None:
    outdir.mkdir(parents=True, exist_ok=True)
    path = outdir / "paddle_delay.toml"
    path.write_text(STUDY)
    study = load_study(path)
    print(f"study {study.name}: {len(study.points)} points x {len(study.elements)} element")
    rows = run_study(study, cache_dir=outdir / "cache", workers=1)
    files = write_study(study, rows, outdir)
    b, T = paddle.paddle_params().b, 1e-3
    print(f"{'d':>2} {'B [Ns/m]':>9} {'k_max':>9} {'k_max_stable':>13} {'formula':>9} {'error':>7}")
    for r in rows:
        formula = paddle.k_stability(b, r["value"], T, r["delay"])
        err = r["k_max_stable"] / formula - 1.0
        print(f"{r['delay']:>2} {r['value']:>9g} {r['k_max']:>9.1f} {r['k_max_stable']:>13.1f} "
              f"{formula:>9.1f} {err:>+7.1%}")  # fmt: skip
    print("K in N/m; wrote " + ", ".join(Path(f).name for f in files.values()))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="hule_viz_")))
