"""The page's Recordings tab: the recordings on disk, interrupted ones shown as recoverable.

It lists the folder the API records into (``hule-viz serve``'s working folder ``recordings/``
by default): finished ``.mcap`` / ``.hulerec`` files, and the ``.partial`` files a killed writer
left, each with its state from :func:`hule_viz.recording.status` ("recoverable": the command
that makes a valid recording of everything up to the last complete chunk is printed beside it;
docs/recording.md).
"""

from __future__ import annotations

import html
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hule_viz.recording import DEFAULT_DIR, list_recordings
from hule_viz.recording.store import recording_id

__all__ = ["RecordingsPanel", "recordings_markdown"]

_STATE_TEXT = {
    "complete": "complete",
    "in_progress": "being written",
    "recoverable": "**interrupted, recoverable**",
    "unrecoverable": "interrupted, nothing recoverable",
}


def recordings_markdown(items: list[dict[str, Any]], directory: Path) -> str:
    """Markdown of :func:`list_recordings` items (``include_interrupted=True``)."""
    if not items:
        return f"No recordings in `{html.escape(str(directory))}` yet."
    lines = [f"Recordings in `{html.escape(str(directory))}` (newest first):", ""]
    for it in items:
        state = str(it.get("state", "complete"))
        text = _STATE_TEXT.get(state, html.escape(state))
        mb = float(it.get("size_bytes", 0)) / 1e6
        line = f"- `{html.escape(str(it['file']))}` ({mb:.2f} MB): {text}"
        if state == "recoverable":
            line += f"; `hule-viz recover {html.escape(str(directory / str(it['file'])))}`"
        if it.get("message"):
            line += f" ({html.escape(str(it['message']))})"
        if it.get("error"):
            line += f" (unreadable: {html.escape(str(it['error']))})"
        lines.append(line)
    return "\n".join(lines)


class RecordingsPanel:
    """The Recordings tab of the page (built inside the tab's context)."""

    def __init__(
        self,
        srv: Any,
        directory: str | Path = DEFAULT_DIR,
        only: Callable[[], set[str]] | None = None,
    ) -> None:
        self.directory = Path(directory)
        self.only = only
        """The ids of the recordings listed (a student's own; None: every one)."""
        gui = srv.gui
        self.md = gui.add_markdown(self.text())
        button = gui.add_button("Refresh the list")
        button.on_click(lambda _event: self.refresh())

    def text(self) -> str:
        """The list as markdown, read from disk now."""
        items = list_recordings(self.directory, include_interrupted=True)
        if self.only is not None:
            mine = self.only()
            items = [it for it in items if recording_id(str(it["file"])) in mine]
        return recordings_markdown(items, self.directory)

    def refresh(self) -> None:
        """Read the folder again."""
        self.md.content = self.text()
