"""The friction callback's builds step the same numbers: compiled and kept on disk per MuJoCo
build, loaded from there, compiled in memory, and in Python without numba's JIT.

Each run is its own process (MuJoCo has one passive-force callback per process), with the
project's cache in a temporary folder: the first compiles and stores the callback, the second
loads it (numba's cache hit), and one whose cache cannot be written compiles in memory.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

_RUN = """
import numpy as np
from hule_viz.model import load_model
from hule_viz.plant_config import PlantConfig
from hule_viz.sim import friction
from hule_viz.sim.plant import Plant
p = Plant(load_model("paddle"), PlantConfig(counts_per_rev=0, f_coulomb=0.0005))
for _ in range(50):
    p.sample()
    p.advance(np.array([0.3]))
print(getattr(friction.callback(), "cache_hits", -1))
print(repr(float(p.d.userdata[-1])), repr(float(p.d.qvel[0])))
"""


def _run(cache: Path, jit: bool = True) -> tuple[int, list[str]]:
    env = {
        **os.environ,
        "HULE_VIZ_CACHE": str(cache),
        "NUMBA_DISABLE_JIT": "0" if jit else "1",
    }
    run = subprocess.run(
        [sys.executable, "-c", _RUN], env=env, capture_output=True, text=True, timeout=300,
        check=True,
    )  # fmt: skip
    hits, numbers = run.stdout.strip().splitlines()
    return int(hits), numbers.split()


def test_the_callback_is_compiled_once_then_loaded_and_steps_the_same(tmp_path: Path) -> None:
    first = _run(tmp_path / "cache")
    stored = list((tmp_path / "cache" / "friction").glob("lugre_cb_*.py"))
    assert len(stored) == 1 and "O_QVEL = " in stored[0].read_text()
    assert first[0] == 0  # compiled (and stored)
    again = _run(tmp_path / "cache")
    assert again[0] == 1  # numba's cache hit: nothing compiled
    blocked = tmp_path / "a file"
    blocked.write_text("")  # the cache folder cannot be made: compiled in memory
    memory = _run(blocked)
    assert memory[0] == 0
    assert first[1] == again[1] == memory[1]
    assert float(first[1][0]) > 0.0  # the bristles hold the push


def test_the_python_friction_callback_equals_the_compiled_one(tmp_path: Path) -> None:
    """Without numba's JIT the callback runs in Python (slow): the same numbers to the bit."""
    python, compiled = (_run(tmp_path / "cache", jit)[1] for jit in (False, True))
    assert python == compiled
    assert float(python[0]) > 0.0  # the bristles hold the push
