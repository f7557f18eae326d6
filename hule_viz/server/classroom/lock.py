"""A live runtime seen through the teacher's lock: the page's commands are refused while locked."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hule_viz.errors import ParamError

__all__ = ["LockableRuntime"]


class LockableRuntime:
    """Delegates everything to ``runtime``; :meth:`submit_command` raises
    :class:`~hule_viz.errors.ParamError` ("locked: ...") while ``locked()`` is true, so the
    page shows "Not applied" and puts its controls back to the session's values.

    Args:
        runtime: the :class:`~hule_viz.server.runtime.LiveRuntime`.
        locked: whether the teacher has locked this sandbox's controls now.
    """

    def __init__(self, runtime: Any, locked: Callable[[], bool]) -> None:
        self._rt = runtime
        self._locked = locked

    def submit_command(self, cmd: Any) -> Any:
        if self._locked():
            raise ParamError(
                "locked", "the teacher has locked the controls of this sandbox for now"
            )
        return self._rt.submit_command(cmd)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rt, name)
