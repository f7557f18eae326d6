"""The HTTP API (FastAPI; OpenAPI and a try-it page at ``/docs``).

Modules: :mod:`.schemas` (request and response bodies), :mod:`.errors` (the one mapping from
exceptions to status codes), :mod:`.adapter` (live and headless sessions behind one protocol),
:mod:`.traces` (trace answers), ``routes_*`` (the endpoints, one router per family),
:mod:`.application` (:func:`create_app`), :mod:`.server` (:class:`ApiServer`, uvicorn in a
thread), :mod:`.ownership` (what a student's token may see and use), :mod:`.pages` and
:mod:`.pages_html` (the classroom's join form and dashboard). The gate every request passes
(Host, Origin, body size, tokens and roles, rate limits) is
:mod:`hule_viz.server.classroom.guard`. The endpoint list is in :mod:`.application`.
"""

from hule_viz.server.api.adapter import LIVE_ID, ApiSession
from hule_viz.server.api.application import create_app
from hule_viz.server.api.errors import ApiError, NotFound
from hule_viz.server.api.server import ApiServer

__all__ = ["LIVE_ID", "ApiError", "ApiServer", "ApiSession", "NotFound", "create_app"]
