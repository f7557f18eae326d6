"""03 - Record a session to MCAP, read it without hule_viz, and replay it bit for bit.

What it teaches:

- :func:`hule_viz.recording.record_run` runs a configuration headless while recording it to an
  ``.mcap`` file: the header (software versions, model hash, the whole configuration, seeds) as
  metadata, every command on the ``/events`` topic at the control step it was applied, and the
  trace one message per stored control step on ``/trace`` (float64, bit for bit);
- commands are data (:mod:`hule_viz.commands`): here a stiffer wall and a frozen adaptation
  (``gamma = inf``) applied 2 s into the run, while the handle is in the wall: the spring now
  gives back more energy than it took at the lower stiffness, and E_c goes negative;
- the file is plain MCAP: the ``mcap`` library reads its topics and the trace's numpy dtype
  without hule_viz (Foxglove opens it too, docs/recording.md);
- :func:`hule_viz.recording.replay` rebuilds the session from the header, re-applies the
  commands at their steps and compares every row with the stored one (``exact``: bit for bit);
  a recording that stores every 10th row is still checked on all of them, through their hashes.

Run: ``python examples/03_record_and_replay.py [OUTDIR]`` (a few seconds); writes ``wall.mcap``
and ``wall_every10.mcap`` into OUTDIR (default: a new temporary folder).
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from hule_viz import SessionConfig
from hule_viz.recording import load, record_run, replay


def main(outdir: Path) -> None:
    outdir.mkdir(parents=True, exist_ok=True)
    cfg = SessionConfig(scenario="wall", t_f=1.0).validate()
    events = [(2.0, "set_params", {"k_e": 2500.0, "gamma": math.inf})]
    path, summary = record_run(cfg, outdir / "wall.mcap", duration=3.0, events=events)
    print(f"recorded {path.name} ({path.stat().st_size / 1024:.0f} KiB)")
    print(f"  E_c min {summary['E_c_min'] * 1e3:+.3f} mJ, passive {summary['passive']}")

    rec = load(path)  # hule_viz's reader: header, events, trace
    print(f"  {rec.trace.shape[0]} rows x {len(rec.columns)} columns "
          f"({', '.join(rec.columns[:6])}, ...)")  # fmt: skip
    for ev in rec.events:
        print(f"  event: {ev}")

    with path.open("rb") as f:  # the same file with the mcap library alone
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        dtype = np.dtype(json.loads(meta["hulerec.trace"]["dtype"]))
        topics = Counter(channel.topic for _, channel, _ in reader.iter_messages())
        f.seek(0)
        rows = b"".join(m.data for *_, m in make_reader(f).iter_messages(["/trace"]))
    f_c = np.frombuffer(rows, dtype)["f_c"]
    print(f"  with the mcap library: topics {dict(topics)}, peak f_c {f_c.max():.2f} N")

    res = replay(path)
    print(f"replayed {res.rows} rows in {res.wall_time_s:.2f} s: exact {res.exact}, "
          f"max |error| {res.max_abs_err:g}")  # fmt: skip

    small, _ = record_run(cfg, outdir / "wall_every10.mcap", duration=3.0, events=events,
                          decimate=10)  # fmt: skip
    res10 = replay(small)
    print(
        f"every 10th row stored: {small.stat().st_size / 1024:.0f} KiB, "
        f"{len(load(small).trace)} rows stored, replay of all {res10.rows}: exact {res10.exact}"
    )
    if not (res.passed and res10.passed):
        raise SystemExit("a replay differs from its recording: " + "; ".join(res.messages))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="hule_viz_")))
