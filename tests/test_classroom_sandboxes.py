"""Owned sandboxes of :class:`hule_viz.server.clients.ClientSessions` (classroom mode): made at
the join, one per owner, kept without a browser until freed, refused beyond the limit."""

from __future__ import annotations

import contextlib
import copy
import io

import pytest
import viser
from _net import free_port

from hule_viz.config import SessionConfig
from hule_viz.server.clients import ClientSessions
from hule_viz.server.jobs import PoolFullError
from hule_viz.session import Session


def test_owned_sandboxes_are_kept_until_freed() -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    cfg = SessionConfig(t_reg=0.2, t_f=1.0).validate()
    boxes = ClientSessions(
        server, lambda: Session(copy.deepcopy(cfg), live=True), max_clients=2, grace_s=0.0,
        start_paused=True, runtime_kw={"process": False},
    )  # fmt: skip
    try:
        a = boxes.reserve("key-a", "Ada")
        assert boxes.reserve("key-a", "Ada") == a  # one per owner
        b = boxes.reserve("key-b", "Bob")
        assert a != b and set(boxes.runtimes()) == {a, b}
        with pytest.raises(PoolFullError, match="every sandbox is in use"):
            boxes.reserve("key-c", "Cy")
        listed = {s["id"]: (s["owner"], s["label"], s["state"]) for s in boxes.sessions()}
        assert listed == {a: ("key-a", "Ada", "driven"), b: ("key-b", "Bob", "driven")}
        assert boxes.reap(now=1e12) == []  # no browser, no grace: an owned sandbox stays
        rt_a = boxes.get(a)
        assert rt_a is not None and rt_a.running
        assert boxes.free(a) and boxes.get(a) is None and not rt_a.running
        assert not boxes.free(a)
        assert boxes.reserve("key-c", "Cy") not in (a, b)  # the freed place is taken again
    finally:
        boxes.stop()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
