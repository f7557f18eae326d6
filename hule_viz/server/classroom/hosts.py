"""The server's own names and addresses: the Host and Origin checks, and the LAN URLs.

A request whose ``Host`` header is not one of these names is refused (DNS rebinding: a
stranger's name pointed at this machine). A state-changing request, and every websocket,
whose ``Origin`` is another site is refused (a page a student opens elsewhere cannot drive the
server from their browser).
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import socket
from dataclasses import dataclass
from urllib.parse import urlsplit

__all__ = ["LOOPBACK_NAMES", "HostPolicy", "is_loopback", "lan_addresses", "split_host"]

log = logging.getLogger(__name__)

LOOPBACK_NAMES: frozenset[str] = frozenset({"localhost", "127.0.0.1", "::1"})
"""The names a loopback server answers to."""


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` keeps the server on this machine (127.0.0.0/8, ::1, localhost)."""
    if host in ("localhost",):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _usable(addr: str) -> bool:
    try:
        ip = ipaddress.ip_address(addr.split("%", 1)[0])
    except ValueError:
        return False
    return not (ip.is_loopback or ip.is_link_local or ip.is_multicast or ip.is_unspecified)


def lan_addresses() -> list[str]:
    """This machine's IPv4 and IPv6 addresses other than loopback and link-local, IPv4 first
    (what a student's laptop on the room's network can reach it at)."""
    found: list[str] = []
    try:
        import psutil

        for addrs in psutil.net_if_addrs().values():
            for a in addrs:
                if a.family in (socket.AF_INET, socket.AF_INET6):
                    found.append(str(a.address).split("%", 1)[0])
    except Exception:  # psutil missing: the addresses the host name resolves to
        try:
            for info in socket.getaddrinfo(socket.gethostname(), None):
                found.append(str(info[4][0]))
        except OSError:
            pass
    out = list(dict.fromkeys(a for a in found if _usable(a)))
    return sorted(out, key=lambda a: (":" in a, a))


def split_host(value: str) -> str:
    """The host of a ``Host`` header value (``name:port``, ``[v6]:port``), lower case, without a
    trailing dot."""
    v = value.strip().lower()
    if v.startswith("["):
        v = v[1:].split("]", 1)[0]
    elif v.count(":") == 1:
        v = v.split(":", 1)[0]
    return v.rstrip(".")


@dataclass(frozen=True)
class HostPolicy:
    """The names this server answers to.

    Args:
        names: host names and addresses (lower case, IPv6 without brackets).
    """

    names: frozenset[str]

    @classmethod
    def for_bind(cls, host: str, extra: tuple[str, ...] = ()) -> HostPolicy:
        """The names of a server bound to ``host``: loopback names always; for a wildcard or
        LAN bind also the machine's host names and LAN addresses; ``extra`` names (a reverse
        proxy's) on top."""
        names = set(LOOPBACK_NAMES)
        h = split_host(host) if host else "0.0.0.0"
        if not is_loopback(h):
            if h not in ("0.0.0.0", "::", ""):
                names.add(h)
            else:
                names.update(a.lower() for a in lan_addresses())
            hn = socket.gethostname().lower()
            names.update({hn, f"{hn}.local"})
            with contextlib.suppress(OSError):
                names.add(socket.getfqdn().lower())
        names.update(split_host(e) for e in extra)
        return cls(frozenset(n for n in names if n))

    def host_ok(self, value: str | None) -> bool:
        """Whether a ``Host`` header names this server (a missing one is refused)."""
        return bool(value) and split_host(str(value)) in self.names

    def origin_ok(self, value: str | None) -> bool:
        """Whether an ``Origin`` header is this server's own site (http or https, any of its
        names; "null" and other sites are refused)."""
        if not value:
            return False
        try:
            parts = urlsplit(str(value).strip())
        except ValueError:
            return False
        host = (parts.hostname or "").rstrip(".")
        return parts.scheme in ("http", "https") and host in self.names

    def describe(self) -> str:
        """The names, for a refusal's message."""
        return ", ".join(sorted(self.names))
