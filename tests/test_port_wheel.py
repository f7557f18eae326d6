"""The wheel ships the firmware's sources (setup.py: ``firmware/`` as ``hule_viz._data.firmware``)
so that an installed package builds the simulated device (hule_viz.device.build.firmware_dir
falls back to them). Read from setup.py with ``ast``; nothing is built here (a wheel build takes
minutes: ``python -m pip wheel --no-deps -w DIR .`` then ``python -m zipfile -l``)."""

from __future__ import annotations

import ast
import fnmatch
from pathlib import Path

from hule_viz.device import build

ROOT = Path(__file__).resolve().parents[1]
SOURCE_SUFFIXES = {".c", ".h", ".ino", ".cpp", ".hpp", ".S"}
"""Source files a firmware build could need (build products such as .o or .elf are not)."""


def _literal(name: str) -> object:
    """The literal value of keyword ``name`` of the setup() call, or of the module constant."""
    tree = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    consts = {
        t.id: node.value
        for node in tree.body
        if isinstance(node, ast.Assign)
        for t in node.targets
        if isinstance(t, ast.Name)
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "setup":
            for kw in node.keywords:
                if kw.arg == name:
                    value = kw.value
                    if isinstance(value, ast.Name):
                        value = consts[value.id]
                    return ast.literal_eval(value)
    raise AssertionError(f"setup() has no {name}")


def test_every_firmware_source_is_package_data() -> None:
    package_dir = _literal("package_dir")
    assert isinstance(package_dir, dict)
    assert package_dir["hule_viz._data.firmware"] == "firmware"
    data = _literal("package_data")
    assert isinstance(data, dict)
    patterns = data["hule_viz._data.firmware"]
    files = [
        p.relative_to(ROOT / "firmware").as_posix()
        for p in (ROOT / "firmware").rglob("*")
        if p.is_file() and p.suffix in SOURCE_SUFFIXES
    ]
    assert files
    missed = [f for f in files if not any(fnmatch.fnmatch(f, pat) for pat in patterns)]
    assert missed == []
    # what the builds compile is among them
    needed = {*build.CORE, *build.SIM, *build.HEADERS, "sim/hapkit_sim.c"}
    assert needed <= set(files)
