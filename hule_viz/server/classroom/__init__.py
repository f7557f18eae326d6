"""A classroom on a LAN: who may do what, and nothing open to strangers.

One concept per module: :mod:`.roles` (teacher, student, projector; a principal),
:mod:`.tokens` (bearer tokens), :mod:`.join` (the join code and the lockout of guessing
addresses), :mod:`.hosts` (the server's own names: the Host and Origin checks, the LAN URLs),
:mod:`.limits` (request-body cap, per-token rate limits), :mod:`.quotas` (what one student may
use), :mod:`.audit` (who changed what, JSON lines), :mod:`.access` (the route table: which role
may call which route), :mod:`.guard` (the ASGI middleware of the API that applies them),
:mod:`.viser_guard` (the same checks on Viser's HTTP and websocket, and the share tunnel
refused), :mod:`.qr` (the join URL's QR code), :mod:`.push` (a preset or a lesson step as
commands), :mod:`.room` (:class:`Classroom`: the state tying them together).
"""

from hule_viz.server.classroom.hosts import HostPolicy, lan_addresses
from hule_viz.server.classroom.roles import Principal, Role
from hule_viz.server.classroom.room import Classroom

__all__ = ["Classroom", "HostPolicy", "Principal", "Role", "lan_addresses"]
