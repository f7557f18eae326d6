"""Where a Z-width trial's time goes besides the physics, in one process (docs/zwidth.md, "Speed").

    python benchmarks/trial_overhead.py [--repeats 5]

Branches trials of the paper's grid from the pre-contact snapshot (b_e = 30 Ns/m at 12 kN/m,
m_d = 0.56 kg at 2 kN/m, b_e = 0 at 20 kN/m) and times, per trial, best of ``--repeats``:
the branch's copy (``trial_session``), the lockstep engine's run (``run_sessions``) and, of it,
the compiled periods (``hule_viz.batch.fused.periods``) and the engine's Python around them,
then the verdicts a sweep reads (``hule_viz.verdicts.judge``) against the whole summary
(``summarize``, with the tracking RMS). Wall time [ms] with ``time.perf_counter``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

TRIALS = (("damping", 30.0, 12000.0), ("mass", 0.56, 2000.0), ("damping", 0.0, 20000.0))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="runs per trial (best is printed)")
    args = ap.parse_args()

    import hule_viz.batch.fused as fz
    from hule_viz.analysis.zwidth import ZwidthSettings
    from hule_viz.analysis.zwidth.trial import precontact_session, trial_session
    from hule_viz.batch import run_sessions
    from hule_viz.verdicts import judge, summarize

    s = ZwidthSettings().resolved()
    base, info = precontact_session(s)
    inner = fz.periods
    spent = [0.0]

    def timed(*a: Any) -> Any:
        t = time.perf_counter()
        try:
            return inner(*a)
        finally:
            spent[0] += time.perf_counter() - t

    fz.periods = timed
    load0 = os.getloadavg()[0]
    print(f"snapshot at t = {info['t_snapshot']:.3f} s; best of {args.repeats} per trial [ms]")
    head = ("trial", "copy", "engine", "periods", "python", "judge", "summary", "rows")
    print("{:>26s} {:>7s} {:>8s} {:>8s} {:>7s} {:>7s} {:>8s} {:>6s}".format(*head))
    for el, v, k in TRIALS:
        best: dict[str, float] = {}
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            x = trial_session(s, el, v, k, base)
            t1 = time.perf_counter()
            spent[0] = 0.0
            run_sessions([x])
            t2 = time.perf_counter()
            judge(x)
            t3 = time.perf_counter()
            summarize(x)
            t4 = time.perf_counter()
            got = {
                "copy": t1 - t0, "engine": t2 - t1, "periods": spent[0],
                "python": t2 - t1 - spent[0], "judge": t3 - t2, "summary": t4 - t3,
            }  # fmt: skip
            best = {n: min(best.get(n, 1e9), 1e3 * t) for n, t in got.items()}
        print(
            f"{el + ' ' + format(v, 'g') + ' @ ' + format(k, 'g'):>26s} {best['copy']:7.2f} "
            f"{best['engine']:8.1f} {best['periods']:8.1f} {best['python']:7.2f} "
            f"{best['judge']:7.2f} {best['summary']:8.2f} {len(x.trace):6d}"
        )
    print(f"load average (1 min) {load0:.1f} before, {os.getloadavg()[0]:.1f} after")
    return 0


if __name__ == "__main__":
    sys.exit(main())
