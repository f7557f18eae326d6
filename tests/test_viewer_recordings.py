"""The page's Recordings tab shows an interrupted recording as recoverable, with its command."""

from __future__ import annotations

from pathlib import Path

from hule_viz.config import SessionConfig
from hule_viz.recording import list_recordings, record_run, status
from hule_viz.server.viewer.recordings_panel import recordings_markdown


def test_an_interrupted_recording_is_listed_as_recoverable(tmp_path: Path) -> None:
    assert "No recordings" in recordings_markdown([], tmp_path)
    cfg = SessionConfig(controller="impedance", t_f=0.2, t_reg=0.2).validate()
    path, _ = record_run(cfg, tmp_path / "done.mcap", duration=0.5)
    data = path.read_bytes()
    cut = tmp_path / "killed.mcap.partial"  # what a killed writer leaves: no footer yet
    cut.write_bytes(data[: len(data) - 200])
    assert status(cut).state == "recoverable"
    text = recordings_markdown(list_recordings(tmp_path, include_interrupted=True), tmp_path)
    lines = {line.split("`")[1]: line for line in text.splitlines() if line.startswith("- ")}
    assert set(lines) == {"done.mcap", "killed.mcap.partial"}
    assert lines["done.mcap"].endswith(": complete")
    assert "interrupted, recoverable" in lines["killed.mcap.partial"]
    assert f"hule-viz recover {cut}" in lines["killed.mcap.partial"]


class _Gui:
    def add_markdown(self, content: str) -> object:
        return type("Md", (), {"content": content})()

    def add_button(self, _label: str) -> object:
        return type("Button", (), {"on_click": lambda self, fn: fn})()


def test_a_student_s_tab_lists_their_recordings_only_and_their_jobs_count(tmp_path: Path) -> None:
    from hule_viz.server.classroom.quotas import Allowance, StudentUse
    from hule_viz.server.viewer.recordings_panel import RecordingsPanel

    cfg = SessionConfig(controller="impedance", t_f=0.2, t_reg=0.2).validate()
    for name in ("ada.mcap", "bob.mcap"):
        record_run(cfg, tmp_path / name, duration=0.1)
    use = StudentUse()
    use.add("recordings", "key-ada", "ada")
    ada = Allowance(use, "key-ada", jobs=1)
    srv = type("Srv", (), {"gui": _Gui()})()
    listed = RecordingsPanel(srv, tmp_path, only=ada.recordings).text()
    assert "`ada.mcap`" in listed and "bob.mcap" not in listed
    assert "bob.mcap" in RecordingsPanel(srv, tmp_path).text()  # the teacher's page: all

    class Jobs:  # the server's job manager: job-1 runs, job-0 is done, job-9 forgotten
        def get(self, jid: str) -> object:
            if jid == "job-9":
                raise KeyError(jid)
            return type("Job", (), {"active": jid == "job-1"})()

    use.add("jobs", "key-ada", "job-0")
    use.add("jobs", "key-ada", "job-9")
    assert ada.job_refusal(Jobs()) is None
    ada.job_started("job-1")  # one from her API token or her page: the next is refused
    refusal = ada.job_refusal(Jobs())
    assert refusal is not None and "job-1 is still running" in refusal
    assert Allowance(use, "key-bob").job_refusal(Jobs()) is None
