"""The server's memory as pages join and leave (issue 14's soak, ``benchmarks/soak.py``): the
trace rings commit their memory when made, nothing of a page is kept once it has left (ours or
Viser's), and the viewer's updates run in Viser's event-loop thread (docs/page.md)."""

from __future__ import annotations

import asyncio
import contextlib
import copy
import gc
import io
import os
import sys
import threading
import weakref
from collections.abc import Iterator
from typing import Any

import pytest
import viser
from _net import free_port, wait_until

from hule_viz.config import SessionConfig
from hule_viz.server.clients import ClientSessions
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.runtime.ring import Ring
from hule_viz.server.viewer import LiveViewer
from hule_viz.session import Session

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _shmem_kib() -> int:
    """Resident shared memory of this process [KiB]."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("RssShmem:"):
                return int(line.split()[1])
    raise AssertionError("no RssShmem in /proc/self/status")


@contextlib.contextmanager
def _page(url: str) -> Iterator[Any]:
    """A page without a browser: Viser counts it as connected once its camera arrives."""
    import msgspec
    from viser import _messages
    from websockets.sync.client import connect

    camera = _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.78, -0.72, 0.02), fov=1.0, near=0.01, far=100.0,
        image_height=800, image_width=1280, look_at=(0.16, 0.02, -0.27),
        up_direction=(0.0, 0.0, 1.0),
    )  # fmt: skip
    protocol = f"viser-v{viser.__version__}"
    with connect(url.replace("http://", "ws://"), subprotocols=[protocol], max_size=None) as ws:  # type: ignore[list-item]
        ws.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
        yield ws


NO_CONNECTION = {"clients": 0, "client_states": 0, "cursors": 0}


def _viser_connections(server: viser.ViserServer) -> dict[str, int]:
    ws = server._websock_server
    return {
        "clients": len(server.get_clients()),
        "client_states": len(ws._client_state_from_id),
        "cursors": len(ws._broadcast_buffer.generator_cursors),
    }


@contextlib.contextmanager
def _server() -> Iterator[viser.ViserServer]:
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        yield server
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


@linux
def test_a_ring_commits_its_pages_when_made_and_a_forked_reader_maps_them() -> None:
    before = _shmem_kib()
    ring = Ring(1 << 14, 52)  # 6.5 MiB
    kib = ring.nbytes // 1024
    assert _shmem_kib() - before >= 0.95 * kib  # resident now, not as the loop fills it
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # a forked process does not inherit the page table of a shared mapping
        try:
            start = _shmem_kib()
            pages = ring.prefault()
            os.write(w, f"{start} {_shmem_kib()} {pages}".encode())
        finally:
            os._exit(0)
    os.close(w)
    start, end, pages = (int(v) for v in os.read(r, 100).split())
    os.close(r)
    os.waitpid(pid, 0)
    assert pages == -(-ring.nbytes // os.sysconf("SC_PAGE_SIZE"))
    assert end - start >= 0.95 * kib


@pytest.fixture(scope="module")
def shared() -> Iterator[tuple[viser.ViserServer, LiveViewer]]:
    rt = LiveRuntime(Session(SessionConfig().validate(), live=True), realtime=False)
    rt.start()
    with _server() as server:
        v = LiveViewer(rt, server, zwidth_model="paddle")
        v.start()
        yield server, v
        v.stop()
    rt.stop()


def test_the_viewer_updates_the_page_in_vissers_event_loop(
    shared: tuple[viser.ViserServer, LiveViewer],
) -> None:
    server, v = shared
    loop = server.get_event_loop()
    seen: list[bool] = []
    update = v.overlays.update

    def spy(snap: Any, status: Any = None) -> None:
        try:
            seen.append(asyncio.get_running_loop() is loop)
        except RuntimeError:
            seen.append(False)
        update(snap, status)

    v.overlays.update = spy  # type: ignore[method-assign]
    try:
        assert wait_until(lambda: len(seen) >= 5)
    finally:
        v.overlays.update = update  # type: ignore[method-assign]
    assert all(seen)
    assert v.on_viser_loop(lambda a, b: a + b, 2, 3) == 5
    with pytest.raises(ZeroDivisionError):
        v.on_viser_loop(lambda: 1 / 0)


def test_pages_that_leave_leave_nothing_in_the_shared_server(
    shared: tuple[viser.ViserServer, LiveViewer],
) -> None:
    server, v = shared
    url = f"http://127.0.0.1:{server.get_port()}"
    buffer = server._websock_server._broadcast_buffer
    with _page(url):  # the first page, and the session past its first second
        assert wait_until(lambda: len(server.get_clients()) == 1 and v.rt.published["t"] > 1.0)
    assert wait_until(lambda: _viser_connections(server) == NO_CONNECTION)
    buffered = len(buffer.message_from_id)
    threads = threading.active_count()
    for _ in range(5):
        with _page(url):
            assert wait_until(lambda: len(server.get_clients()) == 1)
    assert wait_until(lambda: _viser_connections(server) == NO_CONNECTION)
    # the shared page's updates replace the messages they update: a join keeps none
    assert len(buffer.message_from_id) - buffered < 5
    assert wait_until(lambda: threading.active_count() <= threads)


def test_per_client_registries_are_empty_after_browsers_leave() -> None:
    cfg = SessionConfig().validate()
    with _server() as server:
        manager = ClientSessions(
            server, lambda: Session(copy.deepcopy(cfg), live=True), max_clients=2, grace_s=0.0,
            start_paused=True, runtime_kw={"process": False},
            viewer_kw={"zwidth_model": "paddle"},
        )  # fmt: skip
        manager.start()
        pages: list[weakref.ref[LiveViewer]] = []

        def built() -> LiveViewer | None:
            with manager._lock:
                return next((s.viewer for s in manager._slots.values() if s.viewer), None)

        try:
            for k in range(3):
                with _page(f"http://127.0.0.1:{server.get_port()}"):
                    assert wait_until(lambda: built() is not None)
                    pages.append(weakref.ref(built()))  # type: ignore[arg-type]
                    assert len(manager.sessions()) == 1, k
                assert wait_until(lambda: not manager.sessions())
            assert manager._by_client == {} and manager._waiting == {}
            assert wait_until(lambda: _viser_connections(server) == NO_CONNECTION)
            gc.collect()
            assert [p() for p in pages] == [None, None, None]  # each page and its handles freed
        finally:
            manager.stop()
