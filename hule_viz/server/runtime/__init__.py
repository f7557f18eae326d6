"""The live runtime: the real-time loop (its own thread or SCHED_FIFO child process), the shared
rings it writes and the command pipe to it.

Modules: :mod:`~.live` (:class:`LiveRuntime`, what the page and the API hold),
:mod:`~.loop` (the loop that owns the session and applies the commands of
:mod:`hule_viz.commands`), :mod:`~.child` (the child process and its pipes), :mod:`~.ring`
(shared-memory rings), :mod:`~.state` (the published state), :mod:`~.sched` (fork and
real-time scheduling).
"""

from hule_viz.server.runtime.live import (
    STATS_TICKS,
    LiveRuntime,
    RuntimeStoppedError,
)
from hule_viz.server.runtime.loop import HandIntent
from hule_viz.server.runtime.ring import Ring
from hule_viz.server.runtime.sched import fork_available, raise_priority

__all__ = [
    "STATS_TICKS",
    "HandIntent",
    "LiveRuntime",
    "Ring",
    "RuntimeStoppedError",
    "fork_available",
    "raise_priority",
]
