"""10 - A classroom preset is data that keeps its word: run it, check what it promises.

What it teaches:

- a preset (``assets/presets.json``, :mod:`hule_viz.presets`) is a named configuration (the
  plant profile and the parameters), the text the page shows beside it (``explain``) and what
  a run of it must show (``expect``: passive or not, stable or not, ...);
- :func:`hule_viz.presets.run_preset` runs one headless to its scenario's end, as
  ``hule-viz run --preset ID --json`` does, and :func:`hule_viz.presets.check_expect` lists
  every promise the run did not keep (``tests/test_presets.py`` checks them all);
- the same wall on two devices: the paper's Fig. 4b bare wall of 2500 N/m on the ABLE-like
  device (``able``) and on a perfect one (``ideal``).

Run: ``python examples/10_presets.py`` (about half a minute: two 9 s runs).
"""

from __future__ import annotations

from hule_viz.presets import check_expect, get_preset, run_preset

PRESETS = ("unstable_wall", "perfect_device")


def main() -> None:
    for preset_id in PRESETS:
        preset = get_preset(preset_id)
        summary = run_preset(preset)
        print(f"{preset_id}: {preset['name']} (plant {preset['plant']})")
        print(f"  expect {preset['expect']}")
        shown = {key: summary.get(key) for key in preset["expect"]}
        print(f"  the run {shown}")
        broken = check_expect(preset, summary)
        print("  kept its word" if not broken else f"  BROKEN: {'; '.join(broken)}")
        if broken:
            raise SystemExit(f"preset {preset_id} did not show what it says")


if __name__ == "__main__":
    main()
