"""Imported by the sweep's fork server (:mod:`.workers`) to warm it up, once, before any
worker is forked from it: the imports a trial needs, the compiled kernels (loaded on their first
call) and the pre-contact snapshot of the default trial (:func:`.trial.precontact_session`,
kept in this process and so in every worker). Importing it anywhere else costs that warm-up;
nothing but the fork server does.

The template first lowers its priority to ``HULE_VIZ_TEMPLATE_NICE`` and ignores Ctrl-C (its
program stops it). A failure of the warm-up only costs the workers their warm start (each then
loads what it needs), so it is logged, never raised: the fork server must come up.
"""

from __future__ import annotations

import logging
import os
import signal

log = logging.getLogger(__name__)


def _lower_priority() -> None:
    try:
        nice = int(os.environ.get("HULE_VIZ_TEMPLATE_NICE", "0"))
        if nice > os.getpriority(os.PRIO_PROCESS, 0):
            os.setpriority(os.PRIO_PROCESS, 0, nice)
    except (ValueError, OSError):  # pragma: no cover - the template runs at its own level
        pass


def _warm() -> None:
    from .settings import ZwidthSettings
    from .trial import precontact_session

    precontact_session(ZwidthSettings().resolved())


signal.signal(signal.SIGINT, signal.SIG_IGN)
_lower_priority()
try:
    _warm()
except Exception:  # pragma: no cover - diagnosed by the log, the workers start cold instead
    log.exception("the Z-width workers' warm-up failed; they load on demand")
