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
        on_command: called with each command the page sends (not the refused ones): the
            holder's last activity and the audit log.
    """

    def __init__(
        self,
        runtime: Any,
        locked: Callable[[], bool],
        on_command: Callable[[Any], None] | None = None,
    ) -> None:
        self._rt = runtime
        self._locked = locked
        self._on_command = on_command

    def submit_command(self, cmd: Any) -> Any:
        if self._locked():
            raise ParamError(
                "locked", "the teacher has locked the controls of this sandbox for now"
            )
        fut = self._rt.submit_command(cmd)
        if self._on_command is not None:
            self._on_command(cmd)
        return fut

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rt, name)
