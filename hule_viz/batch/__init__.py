"""Lockstep batches of trials: N sessions stepped together, bit for bit as serially.

:func:`run_sessions` is ``session.run()`` for many sessions at once (many control periods of
all of them in one compiled call that also calls MuJoCo, or one compiled call per period and
MuJoCo on a thread pool); see :mod:`hule_viz.batch.engine`.
"""

from __future__ import annotations

from hule_viz.batch.engine import BatchOutcome, run_sessions
from hule_viz.batch.support import unsupported_reason

__all__ = ["BatchOutcome", "run_sessions", "unsupported_reason"]
