"""08 - The batch path: many trials stepped together, the same verdicts as one at a time.

What it teaches:

- :func:`hule_viz.batch.run_sessions` is ``session.run()`` for many sessions at once: the
  trials of a Z-width search (the same approach into the wall, each with its own k_e) run in
  lockstep, many control periods in one compiled call that also steps MuJoCo;
- it batches what it supports (the paper's VDC with its compiled kernels, the wall's
  elements) and runs every other session on the serial path, saying why
  (:func:`hule_viz.batch.unsupported_reason`; here the classical impedance controller);
- afterwards each session holds the trace and verdicts a serial run leaves: the example runs
  the same trials serially and compares them (``session.summary()``, every trace column).

Run: ``python examples/08_batch.py`` (a few seconds).
"""

from __future__ import annotations

import time

import numpy as np

from hule_viz import Session, SessionConfig
from hule_viz.batch import run_sessions, unsupported_reason

K_E = (2000.0, 8000.0, 20000.0, 30000.0)
"""Wall stiffnesses of the trials [N/m] (bare wall, element none)."""


def trials(controller: str = "vdc") -> list[Session]:
    out = []
    for k_e in K_E:
        cfg = SessionConfig(scenario="wall", t_f=1.0, controller=controller)
        cfg.env.k_e, cfg.env.element = k_e, "none"
        out.append(Session(cfg.validate(), channels=False))  # sweeps record no channels
    return out


def main() -> None:
    batch, serial = trials(), trials()
    t0 = time.perf_counter()
    outcomes = run_sessions(batch, threads=1)
    t_batch = time.perf_counter() - t0
    t0 = time.perf_counter()
    for s in serial:
        s.stop_on_cut = True  # as run_sessions sets it: a trial ends at a safety cut
        s.run()
    t_serial = time.perf_counter() - t0
    print(f"{len(K_E)} trials: batched in {t_batch:.2f} s ({outcomes[0].mode} mode), "
          f"serially in {t_serial:.2f} s")  # fmt: skip
    worst = 0.0
    for k_e, b, s, o in zip(K_E, batch, serial, outcomes, strict=True):
        rb, rs = b.summary(), s.summary()
        a, c = b.trace.table(), s.trace.table()
        rel = np.max(np.abs(a - c) / np.maximum(np.abs(c), 1e-12)) if a.shape == c.shape else 1.0
        worst = max(worst, float(rel))
        print(f"k_e {k_e:>7g} N/m: batched {o.batched}, passive {rb['passive']} / {rs['passive']}"
              f", stable {rb['stable']} / {rs['stable']} (batch / serial)")  # fmt: skip
    print(f"largest relative difference over every trace value: {worst:.1e}")
    print(f"an impedance trial runs serially: {unsupported_reason(trials('impedance')[0])}")


if __name__ == "__main__":
    main()
