"""06 - A panel of your own on the live page: a tab, a readout, a button.

What it teaches:

- the live page is a :class:`hule_viz.server.viewer.LiveViewer` on a Viser server, driving a
  :class:`hule_viz.server.runtime.LiveRuntime` (the 1 kHz loop around a session); the page
  never touches the session, it sends commands (:mod:`hule_viz.commands`) and reads what the
  runtime publishes;
- ``viewer.panel.add_tab(...)`` adds a tab beside Traces, Subsystems, Lessons; anything with a
  ``sync(state)`` method appended to ``viewer.panels`` is updated from the published state
  (``t``, ``E_c``, ``f_c``, ``params``, ... : :meth:`LiveRuntime.state`);
- a button's callback submits a command (here: a stiffer wall), validated at once.

The script builds the page on a free loopback port, runs the session 2 s fast-forward, presses
its own button, and prints what the tab shows; open the printed address in a browser while it
waits to see the tab (``--wait SECONDS``).

Run: ``python examples/06_custom_panel.py [OUTDIR] [--wait SECONDS]`` (a few seconds).
"""

from __future__ import annotations

import contextlib
import io
import socket
import sys
import time
from typing import Any

import viser

from hule_viz import Session, SessionConfig
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer import LiveViewer


class EnergyTab:
    """A markdown readout of the wall's energy, and a button that doubles k_e."""

    def __init__(self, gui: Any, rt: LiveRuntime) -> None:
        self.text = gui.add_markdown("waiting for the session")
        self.button = gui.add_button("Double the wall's stiffness")
        self.button.on_click(lambda _event: self.stiffer(rt))

    @staticmethod
    def stiffer(rt: LiveRuntime) -> None:
        k_e = rt.state()["params"]["k_e"]
        rt.submit("set_params", k_e=2.0 * k_e).result(timeout=10)

    def sync(self, st: dict[str, Any]) -> None:
        self.text.content = (f"t = {st['t']:.2f} s, E_c = {st['E_c'] * 1e3:+.3f} mJ, "
                             f"k_e = {st['params']['k_e']:g} N/m")  # fmt: skip


def main(wait_s: float) -> None:
    rt = LiveRuntime(Session(SessionConfig(scenario="wall", t_f=1.0), live=True),
                     realtime=False, start_paused=True)  # fmt: skip
    rt.start()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    viewer = LiveViewer(rt, server)
    with viewer.panel.add_tab("Energy", viser.Icon.BOLT):
        tab = EnergyTab(server.gui, rt)
    viewer.panels.append(tab)
    viewer.start()
    try:
        print(f"page on http://127.0.0.1:{port} with the tab 'Energy'")
        rt.submit("run_for", duration=2.0).result(timeout=120)
        tab.stiffer(rt)  # what a click on the button does
        deadline = time.monotonic() + 10.0
        while "k_e = 2000" not in tab.text.content and time.monotonic() < deadline:
            time.sleep(0.05)
        print(f"the tab shows: {tab.text.content}")
        time.sleep(wait_s)
    finally:
        viewer.stop()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        rt.stop()
    print("page stopped")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(float(args[args.index("--wait") + 1]) if "--wait" in args else 0.0)
