"""01 - Wall energy: which damping element keeps the contact passive (Fig. 4b-c, eq. 27-33).

What it teaches:

- the virtual environment's energy E_c(t) = int f_c v dt (eq. 27) is in the trace (``E_c``,
  from the force actually held against the true motion; docs/theory.md#e_c-bookkeeping);
  a trial is passive while min E_c >= -eps, with eps stated in the summary;
- the damping elements of the wall (``cfg.env.element``): ``none`` (a bare spring, eq. 28),
  ``damping`` (b_e v, eq. 31 n = 2), ``mass`` (the varying virtual mass m_e a, eq. 29) and
  ``tdpa`` (a passivity observer and controller, not in the paper);
- plotting trace channels with matplotlib (a ``Figure`` saved to PNG, no window).

The paper's contact (Fig. 4b-c): at k_e = 2500 N/m no element and b_e = 5 Ns/m generate
energy and m_d = 0.14 kg keeps E_c >= 0. The script runs the three elements at that stiffness
and at 20 kN/m, with a 1 s approach instead of 5 s, so that the table can be set against the
claim (the README's results section says where and why this simulation differs).

Run: ``python examples/01_wall_energy.py [OUTDIR]`` (about 20 s); writes ``wall_energy.png``
into OUTDIR (default: a new temporary folder) and prints the table.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from matplotlib.figure import Figure

from hule_viz.config import SessionConfig
from hule_viz.params import Element
from hule_viz.session import Session

ELEMENTS: dict[str, tuple[Element, float, float]] = {  # label -> (element, b_e [Ns/m], m_d [kg])
    "none": ("none", 0.0, 0.0),
    "b_e = 5 Ns/m": ("damping", 5.0, 0.0),
    "m_d = 0.14 kg": ("mass", 0.0, 0.14),
}


STIFFNESSES = (2500.0, 20000.0)
"""Wall stiffness k_e [N/m]: the paper's Fig. 4b-c, and one near this simulation's limit."""


def main(outdir: Path) -> None:
    outdir.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(11, 4), layout="constrained")  # no pyplot: no window, no backend
    axes = fig.subplots(1, len(STIFFNESSES))
    print(f"{'k_e [N/m]':>9} {'element':<15} {'passive':>7} {'E_c min [mJ]':>13} "
          f"{'E_c end [mJ]':>13} {'f_max [N]':>9}  stability")  # fmt: skip
    for ax, k_e in zip(axes, STIFFNESSES, strict=True):
        for label, (element, b_e, m_d) in ELEMENTS.items():
            cfg = SessionConfig(scenario="wall", t_f=1.0)
            cfg.env.k_e, cfg.env.element, cfg.env.b_e, cfg.env.m_d = k_e, element, b_e, m_d
            session = Session(cfg.validate())
            r = session.run()
            print(f"{k_e:>9g} {label:<15} {r['passive']!s:>7} {r['E_c_min'] * 1e3:>+13.3f} "
                  f"{r['E_c_end'] * 1e3:>+13.3f} {r['f_max']:>9.2f}  {r['stability']}")  # fmt: skip
            ax.plot(session.trace["t"], session.trace["E_c"] * 1e3, label=label)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set(xlabel="t [s]", ylabel="E_c [mJ]", title=f"k_e = {k_e:g} N/m")
        ax.legend()
    fig.suptitle("Energy absorbed by the virtual wall, E_c (eq. 27)")
    out = outdir / "wall_energy.png"
    fig.savefig(out, dpi=100, bbox_inches="tight")
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="hule_viz_")))
