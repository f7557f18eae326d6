"""Cost of installing the LuGre friction callback in a new process (docs/device.md).

    python benchmarks/friction_install.py [--runs 3]

Each run is a new process that first builds an ideal session (so numba is initialised and the
controller's kernels are loaded, as in any process that then builds a plant with friction) and
then times ``hule_viz.sim.friction.install()``, with the project's cache in a temporary folder:

* ``first``: an empty cache: the callback is compiled and stored (``friction_cfunc``);
* ``cached``: the same cache again: numba loads the stored machine code;
* ``in memory``: a cache that cannot be written: compiled in memory, as every process did
  before the disk cache.

Prints the minimum, median and maximum [ms] of each over ``--runs`` processes, numba's cache
hits, and the load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

_CHILD = """
import time
from hule_viz.config import SessionConfig
from hule_viz.session import Session
from hule_viz.sim import friction
Session(SessionConfig())
t0 = time.perf_counter()
friction.install()
print(1e3 * (time.perf_counter() - t0), getattr(friction.callback(), "cache_hits", -1))
"""


def _once(cache: Path) -> tuple[float, int]:
    env = {**os.environ, "HULE_VIZ_CACHE": str(cache)}
    out = subprocess.run(
        [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    return float(out[0]), int(out[1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="processes per case")
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    times: dict[str, list[float]] = {"first": [], "cached": [], "in memory": []}
    hits: dict[str, set[int]] = {k: set() for k in times}
    with tempfile.TemporaryDirectory() as tmp:
        blocked = Path(tmp) / "not a folder"
        blocked.write_text("")
        for i in range(args.runs):  # the cases in turn, so that a load change hits them alike
            cache = Path(tmp) / f"cache{i}"
            for case, where in (("first", cache), ("cached", cache), ("in memory", blocked)):
                ms, hit = _once(where)
                times[case].append(ms)
                hits[case].add(hit)
    print(f"friction.install() in a new process, {args.runs} runs each [ms]:")
    for case, ts in times.items():
        print(
            f"  {case:10s} min {min(ts):7.1f}  median {statistics.median(ts):7.1f}  "
            f"max {max(ts):7.1f}   numba cache hits {sorted(hits[case])}"
        )
    print(f"load average (1 min) {load0:.1f} before, {os.getloadavg()[0]:.1f} after")
    return 0


if __name__ == "__main__":
    sys.exit(main())
