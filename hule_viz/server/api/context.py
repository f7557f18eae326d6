"""What every route of the HTTP API shares: the sessions, the job manager, the recordings."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends, Request

from hule_viz.config import SessionConfig
from hule_viz.server.api.adapter import Sessions
from hule_viz.server.jobs import JobManager

__all__ = ["ApiContext", "Ctx", "get_context", "principal_of"]


@dataclass
class ApiContext:
    """The state of one API app (``app.state.ctx``).

    Args:
        sessions: the live and headless sessions by id.
        jobs: the background job manager (shared with the live page when served together).
        recordings_dir: where recordings are written and listed.
        zwidth: the Z-width sweep function (``hule_viz.analysis.zwidth.run_zwidth``).
        max_sessions: headless sessions kept at once.
        base: the configuration a new headless session starts from.
        room: the classroom (``hule-viz serve --classroom``; None: no tokens).
    """

    sessions: Sessions
    jobs: JobManager
    recordings_dir: Path
    zwidth: Callable[..., dict[str, Any]]
    max_sessions: int
    base: SessionConfig
    room: Any = None


def principal_of(request: Request) -> Any:
    """The token holder the API's gate found (a classroom Principal), or None."""
    return getattr(request.state, "principal", None)


def get_context(request: Request) -> ApiContext:
    """The app's :class:`ApiContext` (a FastAPI dependency)."""
    ctx: ApiContext = request.app.state.ctx
    return ctx


Ctx = Annotated[ApiContext, Depends(get_context)]
"""A route parameter that receives the app's :class:`ApiContext`."""
