"""Cached sweep results, keyed by every parameter that affects them.

A result is stored as ``<model>_<element>_<hash>.json`` holding the key (settings, values, the
trial's SessionConfig, the model file's hash, the search version), the code hash (a SHA-256 of
the simulation's source: a change there invalidates results) and the result.

Where: results a user computes go to the writable cache (:func:`hule_viz.resources.cache_dir`,
``$HULE_VIZ_CACHE/zwidth``); the results shipped with the package are read from
``assets/zwidth/cache`` (:func:`hule_viz.resources.asset_path`) after it. A developer can name
another folder (``hule-viz zwidth --cache-dir assets/zwidth/cache`` writes into a checkout's
assets); it is then the first read and the one written.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hule_viz import resources
from hule_viz.jsonable import to_json

from .settings import PAPER_VALUES, SEARCH_VERSION, ZwidthSettings
from .trial import session_config

__all__ = [
    "CODE_MODULES",
    "bundled_dir",
    "cache_dir",
    "cache_load",
    "cache_path",
    "cache_store",
    "code_hash",
    "load_zwidth_curve",
    "params_key",
    "read_dirs",
]

log = logging.getLogger(__name__)

CODE_MODULES = (
    "hule_viz.config", "hule_viz.plant_config", "hule_viz.params", "hule_viz.model",
    "hule_viz.trace", "hule_viz.session", "hule_viz.sim", "hule_viz.control", "hule_viz.verdicts",
    "hule_viz.analysis.metrics", "hule_viz.analysis.zwidth.trial",
    "hule_viz.analysis.zwidth.batched",
)  # fmt: skip
"""Modules (a package: every ``*.py`` file directly in it) whose source is part of the code
hash: the simulation, its verdicts and the trial (its element, snapshot and result). Paddle
sweeps add ``hule_viz.analysis.paddle``. Left out on purpose: the lockstep engine
(:mod:`hule_viz.batch`, equal to the serial path to the bit: ``tests/test_batch.py``), the
search (a change in which k_e are tried bumps :data:`.settings.SEARCH_VERSION`) and modules
without numbers in them; ``tests/test_zwidth.py`` checks what a trial imports against this
list, and that every name here is a module."""

_CONTROLLER_MODULES = {
    "vdc": "vdc.py", "impedance": "impedance.py", "nabic": "nabic.py", "mfai": "mfai.py",
    "render": "render.py",
}  # fmt: skip
"""The module of each controller: the others' modules are left out of a sweep's code hash."""


def _sources(module: str) -> list[tuple[str, Path]]:
    """(name relative to the ``hule_viz`` package, file) of a module or a package's modules."""
    try:
        spec = importlib.util.find_spec(module)
    except ModuleNotFoundError:
        return []
    if spec is None or spec.origin is None:
        return []
    rel = module.split(".")[1:]
    origin = Path(spec.origin)
    if spec.submodule_search_locations:  # a package: its own files, not its sub-packages
        return [("/".join([*rel, p.name]), p) for p in sorted(origin.parent.glob("*.py"))]
    return [("/".join(rel[:-1] + [origin.name]), origin)]


def code_hash(paddle: bool = False, controller: str = "") -> str:
    """SHA-256 (16 hex digits) over the simulation's source files, found by module name.

    paddle: include ``hule_viz.analysis.paddle`` (paddle sweeps); controller: leave the
    modules of the other controllers out.
    """
    skip = {
        f"control/{f}" for c, f in _CONTROLLER_MODULES.items() if controller and c != controller
    }
    modules = (*CODE_MODULES, "hule_viz.analysis.paddle") if paddle else CODE_MODULES
    h = hashlib.sha256()
    for module in modules:
        for name, path in _sources(module):
            if name in skip:
                continue
            h.update(name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def params_key(s: ZwidthSettings, element: str, values: Sequence[float]) -> dict[str, Any]:
    """Every parameter that affects a sweep's result (the cache key before hashing)."""
    from hule_viz.model import model_file_hash

    s = s.resolved()
    cfg = session_config(s)
    settings = dataclasses.asdict(s)
    del settings["session"]  # the resolved configuration below holds it
    del settings["early_stop"]  # exact: the same results either way
    return {
        "settings": settings,
        "element": element,
        "values": [float(v) for v in values],
        "session": cfg.to_dict(),
        "model_file": model_file_hash(s.model),
        "search_version": SEARCH_VERSION,
    }


def key_hash(key: dict[str, Any]) -> str:
    """20 hex digits of the key's SHA-256 (the file name's last part)."""
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]


def bundled_dir() -> Path:
    """The read-only results shipped with the package (``assets/zwidth/cache``)."""
    return resources.asset_path("zwidth", "cache")


def cache_dir() -> Path:
    """The writable cache folder of Z-width results (``$HULE_VIZ_CACHE/zwidth``)."""
    return resources.cache_dir("zwidth")


def read_dirs(write_dir: Path | None = None) -> list[Path]:
    """Folders looked up, first wins: ``write_dir`` (or the writable cache), then the bundled."""
    first = Path(write_dir) if write_dir is not None else cache_dir()
    bundled = bundled_dir()
    return [first] if first.resolve() == bundled.resolve() else [first, bundled]


def cache_path(key: dict[str, Any], folder: Path | None = None) -> Path:
    """The file of ``key`` in ``folder`` (default: the writable cache)."""
    k = key["settings"]
    return (folder or cache_dir()) / f"{k['model']}_{key['element']}_{key_hash(key)}.json"


def _code_hash_for(key: dict[str, Any]) -> str:
    st = key["settings"]
    return code_hash(paddle=st["model"] == "paddle", controller=st["controller"])


def cache_load(
    key: dict[str, Any], *, strict: bool = True, write_dir: Path | None = None
) -> dict[str, Any] | None:
    """The cached result of ``key`` or None (strict: only if the code hash matches too)."""
    want = json.loads(json.dumps(key))
    for folder in read_dirs(write_dir):
        path = cache_path(key, folder)
        if not path.is_file():
            continue
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            log.warning("unreadable Z-width cache file %s", path)
            continue
        if data.get("key") != want:
            continue
        if data.get("code_hash") != _code_hash_for(key):
            if strict:
                continue
            log.warning("Z-width cache %s was computed by another version of the simulation", path)
        result: dict[str, Any] = data["result"]
        return result
    return None


def cache_store(key: dict[str, Any], result: dict[str, Any], folder: Path | None = None) -> Path:
    """Write ``result`` under ``key`` into ``folder`` (default: the writable cache)."""
    path = cache_path(key, folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial")
    data = {"key": key, "code_hash": _code_hash_for(key), "result": to_json(result)}
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)
    return path


def load_zwidth_curve(element: str) -> list[tuple[float, float]] | None:
    """(value, k_max [N/m]) of the cached sweep with the default settings, or None.

    Default settings: model hule7, the default controller, t_f = 5 s, the paper's grid. A cache
    computed by an older version of the simulation code is still returned (with a warning).
    """
    if element not in PAPER_VALUES:
        return None
    try:
        key = params_key(ZwidthSettings(), element, PAPER_VALUES[element])
    except (OSError, ValueError):
        return None
    result = cache_load(key, strict=False)
    if result is None:
        return None
    return [(float(p["value"]), float(p["k_max"])) for p in result["points"]]
