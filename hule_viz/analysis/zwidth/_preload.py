"""Imported by the sweep's fork server (:mod:`.workers`) to warm it up, once, before any
worker is forked from it: the imports a trial needs, the compiled kernels (loaded on their first
call) and the pre-contact snapshot of the default trial (:func:`.trial.precontact_session`,
kept in this process and so in every worker). Importing it anywhere else costs that warm-up;
nothing but the fork server does.

A failure here only costs the workers their warm start (each then loads what it needs), so it
is logged, never raised: the fork server must come up.
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)


def _warm() -> None:
    from .settings import ZwidthSettings
    from .trial import precontact_session

    precontact_session(ZwidthSettings().resolved())


try:
    _warm()
except Exception:  # pragma: no cover - diagnosed by the log, the workers start cold instead
    log.exception("the Z-width workers' warm-up failed; they load on demand")
