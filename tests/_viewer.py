"""A live viewer on a headless runtime, and GUI events as a browser's would be (viewer tests)."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from typing import Any

import viser
from _net import free_port

from hule_viz.config import SessionConfig
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer import LiveViewer
from hule_viz.session import Session


class Client:
    """A browser client whose notifications and downloads are kept."""

    def __init__(self) -> None:
        self.files: list[tuple[str, bytes]] = []
        self.notes: list[tuple[str, str]] = []

    def send_file_download(self, name: str, content: bytes, **kw: Any) -> None:
        self.files.append((name, content))

    def add_notification(self, title: str, body: str, **kw: Any) -> None:
        self.notes.append((title, body))


class Event:
    """A GUI event as a browser's would be, whose notifications are kept."""

    client_id = 1

    def __init__(self) -> None:
        self.client = Client()


@contextlib.contextmanager
def live_viewer(*, start: bool) -> Iterator[LiveViewer]:
    """A LiveViewer on a paused, non-real-time runtime of the default session (VDC, the wall in
    front); ``start`` runs the viewer thread (its sync puts refused values back)."""
    session = Session(SessionConfig().validate(), live=True)
    rt = LiveRuntime(session, realtime=False, start_paused=True)
    rt.start()
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    v = LiveViewer(rt, server)
    if start:
        v.start()
    try:
        yield v
    finally:
        if start:
            v.stop()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        rt.stop()
