"""Where the bundled data lives: the MJCF models, the assets, and the writable caches.

The repository keeps ``models/`` and ``assets/`` at its top level. A wheel ships both inside
the package as ``hule_viz/_data/models`` and ``hule_viz/_data/assets`` (``pyproject.toml``
maps them there), so an installed copy finds them through :mod:`importlib.resources`; a
source checkout or an editable install reads the top-level folders directly.

Writable results (Z-width caches computed by a user) never go into the installed package:
:func:`cache_dir` is ``$HULE_VIZ_CACHE`` or the user's cache folder; the bundled caches are
read-only seeds that are looked up after it.
"""

from __future__ import annotations

import os
from functools import cache
from importlib import resources
from pathlib import Path

__all__ = ["asset_path", "assets_dir", "cache_dir", "model_path", "models_dir"]


@cache
def _data_root() -> Path:
    """The folder that holds ``models/`` and ``assets/`` for this installation."""
    checkout = Path(__file__).resolve().parent.parent
    if (checkout / "models").is_dir() and (checkout / "assets").is_dir():
        return checkout
    bundled = Path(str(resources.files("hule_viz") / "_data"))
    if (bundled / "models").is_dir():
        return bundled
    raise FileNotFoundError(
        f"hule_viz data not found: neither {checkout}/models nor {bundled}/models exists "
        "(a broken installation: reinstall the package)"
    )


def models_dir() -> Path:
    """Folder of the MJCF models (``models/``)."""
    return _data_root() / "models"


def assets_dir() -> Path:
    """Folder of the assets (``assets/``: presets, tuned gains, bundled Z-width results)."""
    return _data_root() / "assets"


def model_path(name: str) -> Path:
    """Path of ``models/<name>`` (``name`` with its extension, e.g. ``"hule7.xml"``)."""
    return models_dir() / name


def asset_path(*parts: str) -> Path:
    """Path of ``assets/<parts...>`` (e.g. ``asset_path("gains", "vdc.json")``)."""
    return assets_dir().joinpath(*parts)


def cache_dir(*parts: str) -> Path:
    """Writable cache folder ``$HULE_VIZ_CACHE/<parts>`` (default ``~/.cache/hule_viz``).

    Created on demand. Bundled read-only results are under :func:`asset_path`.
    """
    root = os.environ.get("HULE_VIZ_CACHE")
    base = (
        Path(root)
        if root
        else (Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hule_viz")
    )
    path = base.joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path
