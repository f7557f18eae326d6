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

import contextlib
import logging
import os
import signal

from .workers import NICE_ENV, lower_priority

log = logging.getLogger(__name__)


def _warm() -> None:
    from .settings import ZwidthSettings
    from .trial import precontact_session

    precontact_session(ZwidthSettings().resolved())


signal.signal(signal.SIGINT, signal.SIG_IGN)
with contextlib.suppress(ValueError):  # set by .workers; anything else: its own level
    lower_priority(int(os.environ.get(NICE_ENV, "0")))
try:
    _warm()
except Exception:  # pragma: no cover - diagnosed by the log, the workers start cold instead
    log.exception("the Z-width workers' warm-up failed; they load on demand")
