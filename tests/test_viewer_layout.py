"""The page's panel layout follows its window: one column when the scene gets thin, two again
when the window has room, and no flip-flop on one window size."""

from __future__ import annotations

from typing import Any

from hule_viz.server.viewer.layout import COLUMN_WIDTH, PanelLayout


class _Handle:
    def __init__(self, log: list[str], name: str) -> None:
        self.log, self.name = log, name

    def dock_right(self) -> None:
        self.log.append(f"{self.name} right")

    def dock_left(self) -> None:
        self.log.append(f"{self.name} left")

    def dock_below(self, anchor: Any) -> None:
        self.log.append(f"{self.name} below {anchor.name}")

    def set_width(self, w: float) -> None:
        self.log.append(f"{self.name} {w:g}")


class _Gui:
    def __init__(self, log: list[str]) -> None:
        self.log = log

    @property
    def main_panel(self) -> _Handle:
        return _Handle(self.log, "main")


def test_narrow_then_wide_with_the_cost_measured() -> None:
    log: list[str] = []
    lay = PanelLayout(_Gui(log), _Handle(log, "tabs"))
    assert log == ["main right", "main 400", "tabs left", "tabs 440"] and not lay.narrow
    lay.observe(1036, 768)  # 1366 x 768 at two columns: stays
    assert not lay.narrow
    log.clear()
    lay.observe(121, 1180)  # a portrait tablet: one column
    assert lay.narrow and log == ["main right", f"main {COLUMN_WIDTH}", "tabs below main"]
    lay.observe(121, 1180)  # a reading from before the layout applied: ignored
    lay.observe(460, 1180)  # the column gone: it cost 339 px
    assert lay._cost == 339.0
    lay.observe(820, 820)  # turned to landscape: two columns would leave 481 / 820 < 0.6
    assert lay.narrow
    log.clear()
    lay.observe(1560, 1080)  # a big window: two columns keep 1221 / 1080
    assert not lay.narrow and log == ["main right", "main 400", "tabs left", "tabs 440"]


def test_a_shared_page_without_a_camera_keeps_two_columns() -> None:
    log: list[str] = []
    lay = PanelLayout(_Gui(log), _Handle(log, "tabs"), camera=None)
    assert log[-2:] == ["tabs left", "tabs 440"] and not lay.narrow
    lay.observe(0, 0)  # no size yet: nothing
    assert not lay.narrow
