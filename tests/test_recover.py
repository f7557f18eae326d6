"""MCAP recordings: a killed writer recovered, bad input refused clearly, the file's layout."""

from __future__ import annotations

import hashlib
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from hule_viz.cli import main as cli_main
from hule_viz.config import SessionConfig
from hule_viz.recording import (
    Recorder,
    RecordingError,
    list_recordings,
    load,
    record_run,
    recover,
    replay,
    status,
)
from hule_viz.recording.convert import convert
from hule_viz.recording.mcapfmt import MAGIC
from hule_viz.session import Session

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).parent / "data"

KILLED_WRITER = textwrap.dedent(
    """
    import sys, time
    from hule_viz.config import SessionConfig
    from hule_viz.recording import Recorder
    from hule_viz.session import Session
    s = Session(SessionConfig(controller="impedance"))
    rec = Recorder(sys.argv[1])
    rec.start("killed", s, source="cli")
    print("recording", flush=True)
    last = 0.0
    while True:
        if rec.rows and rec.rows % 700 == 0:
            rec.apply("set_params", k_e=1000.0 + rec.rows % 1400)
        if not s.step():
            rec.apply("reset")
        now = time.monotonic()
        if now - last > 0.02:
            print(rec.rows, flush=True)
            last = now
    """
)


def short_cfg() -> SessionConfig:
    return SessionConfig(controller="impedance", t_f=0.2, t_reg=0.2).validate()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mcap") / "short.mcap"
    record_run(short_cfg(), path, duration=1.0,
               events=[(0.3, "set_params", {"k_e": 2500.0}), (0.6, "reset", {})])  # fmt: skip
    return path


# ---------------------------------------------------------------------------- the kill
def test_a_killed_writer_is_recovered_up_to_the_last_second(tmp_path: Path) -> None:
    delay = random.uniform(1.5, 4.0)
    proc = subprocess.Popen(
        [sys.executable, "-c", KILLED_WRITER, str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    seen: list[tuple[float, int]] = []  # (when this process read it, rows the child had)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "recording"
        t0 = time.monotonic()
        while time.monotonic() - t0 < delay:
            seen.append((time.monotonic(), int(proc.stdout.readline())))
    finally:
        proc.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        proc.wait()
    # under load this process reads the child's counts late: the pipe still holds the last ones
    assert proc.stdout is not None
    backlog = proc.stdout.read()
    complete = backlog[: backlog.rfind("\n") + 1].split()
    last_printed = int(complete[-1]) if complete else seen[-1][1]
    partial = tmp_path / "killed.mcap.partial"
    assert not (tmp_path / "killed.mcap").exists()
    with pytest.raises(RecordingError, match=r"incomplete.*hule-viz recover"):
        load(partial)
    assert status(partial).state == "recoverable"
    listed = list_recordings(tmp_path, include_interrupted=True)
    assert [(i["file"], i["state"]) for i in listed] == [("killed.mcap.partial", "recoverable")]

    res = recover(partial)
    must = max(rows for t, rows in seen if t <= killed - 1.0)
    note = f"killed after {delay:.2f} s: {res.rows} rows recovered, {must} were made 1 s before"
    assert must <= res.rows <= last_printed + 2000, note
    rec = load(res.path)
    h = rec.header
    assert h["recovered"]["from"] == partial.name and h["recovered"]["rows"] == res.rows
    assert f"row {res.rows}" in h["recovered"]["ends_at"]
    assert h["rows"] == h["rows_stored"] == len(rec.trace) == res.rows
    # every row is there and matches the SHA-256 of its block
    assert sum(b["rows"] for b in rec.blocks) == res.rows
    for b in rec.blocks:
        rows = rec.trace[b["first_row"] : b["first_row"] + b["rows"]]
        assert hashlib.sha256(rows.astype("<f8").tobytes()).hexdigest() == b["sha256"], note
    # and the commands before the last row are there too
    changes = [e["step"] for e in rec.events if e["kind"] == "set_params"]
    assert changes == list(range(700, res.rows, 700)), note
    out = replay(res.path)
    assert out.exact and out.rows == res.rows, (note, out.messages)
    assert cli_main(["replay", str(res.path), "--check"]) == 0
    assert status(res.path).state == "complete"


def test_a_recording_being_written_is_in_progress(tmp_path: Path) -> None:
    s = Session(short_cfg())
    rec = Recorder(tmp_path)
    rec.start("now", s)
    s.run(0.05)
    partial = tmp_path / "now.mcap.partial"
    assert status(partial).state == "in_progress"
    with pytest.raises(RecordingError, match="being recorded now"):
        recover(partial)
    path = rec.stop()
    assert status(path).state == "complete" and status(path).rows == 50


# ---------------------------------------------------------------------------- bad input
def test_a_truncated_recording_names_the_file_and_can_be_recovered(
    recorded: Path, tmp_path: Path
) -> None:
    data = recorded.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) - 300])
    with pytest.raises(RecordingError, match=f"{cut}.*incomplete"):
        load(cut)
    assert status(cut).state == "recoverable"
    res = recover(cut)
    assert res.path == tmp_path / "cut.recovered.mcap" and res.rows == 1000
    assert replay(res.path).exact


def test_corrupt_foreign_and_empty_files_give_a_clear_error(
    recorded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = bytearray(recorded.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(data))
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        w.add_message(w.register_channel("/x", "json", sid), 0, b"{}", 0)
        w.finish()
    text = tmp_path / "notes.mcap"
    text.write_text("just some notes\n")
    empty = tmp_path / "empty.hulerec"
    empty.write_bytes(b"")
    cases = [(bad, "corrupt|incomplete"), (foreign, "not a hule_viz recording"),
             (text, "not a recording"), (empty, "empty file"),
             (tmp_path / "missing.mcap", "no such file")]  # fmt: skip
    for path, why in cases:
        with pytest.raises(RecordingError, match=why):
            load(path)
        assert cli_main(["replay", str(path), "--check"]) == 2
        err = capsys.readouterr().err
        assert str(path) in err and "Traceback" not in err
    assert status(foreign).state == "not_a_recording"
    assert status(text).state == "not_a_recording"
    for path, why in ((text, "never a recording"), (foreign, "not a hule_viz recording"),
                      (recorded, "complete recording: nothing to recover")):  # fmt: skip
        assert cli_main(["recover", str(path)]) == 2
        assert why in capsys.readouterr().err


def test_an_unfinished_zip_recording_is_unrecoverable(tmp_path: Path) -> None:
    partial = tmp_path / "old.hulerec.partial"
    partial.write_bytes(b"PK\x03\x04" + bytes(100))
    assert status(partial).state == "unrecoverable"
    with pytest.raises(RecordingError, match="cannot be recovered"):
        recover(partial)


# ---------------------------------------------------------------------------- the format
def _proto_fields(data: bytes) -> list[tuple[int, int | bytes]]:
    """(field number, value) of one protobuf message (varint and length-delimited only)."""
    out, i = [], 0
    while i < len(data):
        key, i = _varint(data, i)
        if key & 7 == 0:
            value, i = _varint(data, i)
            out.append((key >> 3, value))
        else:
            n, i = _varint(data, i)
            out.append((key >> 3, data[i : i + n]))
            i += n
    return out


def _varint(data: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = data[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def test_the_file_is_mcap_with_schemas_foxglove_reads(recorded: Path) -> None:
    with open(recorded, "rb") as f:
        assert f.read(8) == MAGIC
        f.seek(0)
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.chunk_indexes
    assert all(c.compression == "zstd" for c in summary.chunk_indexes)
    topics = {c.topic: (c.message_encoding, summary.schemas[c.schema_id])
              for c in summary.channels.values()}  # fmt: skip
    assert topics["/events"][0] == "json" and topics["/events"][1].encoding == "jsonschema"
    enc, schema = topics["/trace"]
    assert enc == "protobuf" and schema.encoding == "protobuf"
    assert schema.name == "hule_viz.TraceRow"
    # the schema is a FileDescriptorSet: one file, package hule_viz, message TraceRow with a
    # double field (type 1) per column, numbered from 1
    (file,) = [v for k, v in _proto_fields(schema.data) if k == 1]
    parts = _proto_fields(file)  # type: ignore[arg-type]
    assert (2, b"hule_viz") in parts and (12, b"proto3") in parts
    (message,) = [v for k, v in parts if k == 4]
    fields = [dict(_proto_fields(v)) for k, v in _proto_fields(message) if k == 2]  # type: ignore[arg-type]
    columns = load(recorded).columns
    assert [f[1].decode() for f in fields] == columns  # type: ignore[union-attr]
    assert [f[3] for f in fields] == list(range(1, len(columns) + 1))
    assert {f[5] for f in fields} == {1}
    h = load(recorded).header
    assert h["format_version"] == 2 and h["complete"] is True
    assert summary.statistics is not None
    assert summary.statistics.channel_message_counts


ONE_LINER = """
import json, sys, numpy as np, pandas as pd
from mcap.reader import make_reader
r = make_reader(open(sys.argv[1], "rb"))
dt = [json.loads(m.metadata["dtype"]) for m in r.iter_metadata() if m.name == "hulerec.trace"][0]
df = pd.DataFrame(np.frombuffer(b"".join(m.data for *_, m in r.iter_messages(["/trace"])), dt))
assert not any(name.startswith("hule_viz") for name in sys.modules)
df.to_pickle(sys.argv[2])
"""


def test_the_documented_one_liner_loads_the_trace_into_pandas(
    recorded: Path, tmp_path: Path
) -> None:
    doc = (ROOT / "docs" / "recording.md").read_text()
    code = ONE_LINER.strip().splitlines()
    for line in code[1:5]:
        assert line.replace("sys.argv[1]", '"run.mcap"') in doc
    out = tmp_path / "df.pkl"
    subprocess.run([sys.executable, "-c", ONE_LINER, str(recorded), str(out)], check=True,
                   cwd=tmp_path)  # fmt: skip
    import pandas as pd

    df = pd.read_pickle(out)
    rec = load(recorded)
    assert list(df.columns) == rec.columns
    assert np.array_equal(df.to_numpy().view("<u8"), rec.trace.view("<u8"))


@pytest.mark.parametrize("name", ["stable_contact", "unstable_wall", "square_path"])
def test_a_converted_hulerec_replays_as_the_original(name: str, tmp_path: Path) -> None:
    src = DATA / f"{name}.hulerec"
    out = convert(src, tmp_path / f"{name}.mcap")
    old, new = load(src), load(out)
    assert new.header["converted_from"] == src.name and new.header["format_version"] == 2
    assert np.array_equal(old.trace.view("<u8"), new.trace.view("<u8"))
    assert old.events == new.events and old.columns == new.columns
    a, b = replay(src), replay(out)
    assert (a.exact, a.rows, a.max_abs_err, a.summary) == (
        b.exact,
        b.rows,
        b.max_abs_err,
        b.summary,
    )


def test_every_row_is_stored_bit_for_bit_and_events_are_commands(recorded: Path) -> None:
    rec = load(recorded)
    s = Session(short_cfg())
    rows = []
    for i in range(1000):
        if i == 300:
            s.set_params(k_e=2500.0)
        if i == 600:
            s.reset()
        s.step()
        rows.append(s.trace.row.copy())
    assert np.array_equal(np.array(rows).view("<u8"), rec.trace.view("<u8"))
    assert [(e["kind"], e["step"]) for e in rec.events] == [
        ("run_for", 0), ("set_params", 300), ("reset", 600)]  # fmt: skip


def test_a_decimated_recording_recovers_and_replays_by_its_blocks(tmp_path: Path) -> None:
    path, _ = record_run(short_cfg(), tmp_path / "d.mcap", duration=1.0, decimate=10,
                         events=[(0.4, "set_params", {"k_e": 2500.0})])  # fmt: skip
    rec = load(path)
    assert rec.header["rows"] == 1000 and len(rec.trace) == 100
    assert replay(path).exact
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap.partial"
    cut.write_bytes(data[: len(data) - 200])
    res = recover(cut)
    h = load(res.path).header
    assert h["trace_sha256"] is None and h["rows"] == res.rows == 1000  # blocks carry the hashes
    assert replay(res.path).exact
    # a different history is caught block by block (only the hashes of all rows can: the
    # stored rows of the first 400 agree)
    changed = load(res.path)
    (ev,) = [e for e in changed.events if e["kind"] == "set_params"]
    ev["payload"]["k_e"] = 2600.0
    out = replay(changed)
    assert not out.exact and any("blocks differ" in m for m in out.messages)
