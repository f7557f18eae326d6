"""The header of a recording: versions, model hash, configuration, seeds, columns, units.

The header says what a bit-for-bit replay needs (software versions and platform, the model
file's SHA-256, the full configuration at the start and the random seed) and, once the
recording is finished, how many rows it has and their SHA-256.
"""

from __future__ import annotations

import platform
import sys
from typing import Any

import numpy as np

from hule_viz import __version__
from hule_viz.config import SessionConfig, apply_params
from hule_viz.model import model_file_hash
from hule_viz.params import live_params
from hule_viz.recording.format import ATOL, FORMAT, FORMAT_VERSION, RTOL, channel_units, from_json
from hule_viz.recording.format import utc_now as _utc_now
from hule_viz.session import SCENARIO_GEOMETRY, Session
from hule_viz.trace import Trace

__all__ = ["config_from_state", "make_header", "model_hash", "platform_info", "software_versions"]


def software_versions() -> dict[str, str]:
    """Versions that decide whether a replay can be bit-for-bit."""
    out = {"hule_viz": __version__, "python": platform.python_version()}
    out["numpy"] = np.__version__
    for name, module in (("mujoco", "mujoco"), ("pinocchio", "pinocchio"), ("scipy", "scipy")):
        try:
            out[name] = str(__import__(module).__version__)
        except (ImportError, AttributeError):
            out[name] = "absent"
    return out


def platform_info() -> dict[str, str]:
    """Operating system, machine and byte order (a bit-for-bit replay needs the same)."""
    return {"system": platform.system(), "machine": platform.machine(), "byteorder": sys.byteorder}


def model_hash(name: str) -> str | None:
    """SHA-256 of the model's MJCF file without its comments
    (:func:`~hule_viz.model.model_file_hash`), or None when it cannot be read."""
    try:
        return model_file_hash(name)
    except (OSError, ValueError):
        return None


def make_header(
    cfg: SessionConfig,
    trace: Trace,
    t0: float,
    *,
    source: str,
    decimate: int,
    intent: dict[str, Any] | None,
    runtime: bool,
) -> dict[str, Any]:
    """The header fields known at the start (the writer completes them at the stop).

    ``format``, ``format_version``; ``complete``; ``driver`` ("runtime": the live loop, which
    keeps ``hand_intent`` across resets; "session": stepped by the caller); ``source``;
    ``software`` and ``platform`` (the versions that bit-for-bit replay needs); ``model``
    (name, file, sha256 of the MJCF without its comments); ``config`` (the full SessionConfig
    at the start);
    ``seeds``; ``control_period_s`` [s]; ``columns``, ``units``; ``trace_decimate``; after
    the stop: ``rows`` (all), ``rows_stored``, ``trace_sha256`` (of all rows as float64
    little-endian), ``events``, ``end``; timestamps (UTC, ISO 8601) and ``wall_time_s`` [s];
    ``tolerance`` of a non-exact check.
    """
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "complete": False,
        "driver": "runtime" if runtime else "session",
        "source": source,
        "software": software_versions(),
        "platform": platform_info(),
        "model": {
            "name": cfg.model,
            "file": f"models/{cfg.model}.xml",
            "sha256": model_hash(cfg.model),
        },
        "config": cfg.to_dict(),
        "seeds": {"session": int(cfg.seed)},
        "hand_intent": intent,
        "control_period_s": float(cfg.plant.T),
        "columns": list(trace.columns),
        "units": channel_units(trace.channels),
        "trace_decimate": decimate,
        "started_utc": _utc_now(),
        "start_time_s": t0,
        "tolerance": {"rtol": RTOL, "atol": ATOL},
    }


def config_from_state(session: Session, state: dict[str, Any]) -> SessionConfig:
    """The configuration of a loop running in a child process: the parent's copy from the
    fork, with the live parameters the child published (the only ones commands change).

    ``z_e`` stays None (the scenario's default) when the published wall is exactly there.
    """
    published = from_json(dict(state.get("params") or {}))
    names = live_params()
    values = {k: v for k, v in published.items() if k in names and k != "z_e"}
    cfg = apply_params(session.cfg, values)
    if "z_e" in published and published["z_e"] is not None:
        z_e = float(published["z_e"])
        geo = SCENARIO_GEOMETRY.get(cfg.scenario)
        default = None
        if geo is not None:
            default = float(np.asarray(session.wall.n) @ session.x_start) - geo["wall_below"]
        cfg = apply_params(cfg, {"z_e": None if z_e == default else z_e})
    return cfg
