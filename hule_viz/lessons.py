"""The lesson course (``assets/lessons.json``): a question, a preset to run, what to watch, and
an answer that says what the simulation does, checked by its ``expect``.

A lesson is ``{"id", "title", "preset", "question", "watch", "answer", "expect"}`` with optional
``"set"`` (parameter overrides on top of the preset, any name of :data:`hule_viz.params.TABLE`
with a place in the configuration), ``"duration"`` [s] (default: the scenario's end),
``"then"`` (a second run: ``{"set", "expect", "text"}``, the change the student makes next and
what it shows) and ``"sweep"`` (``{"param", "values"}``: the run repeated for each value; it
shows ``passive_max``, the largest value whose run stayed passive (eq. 27), ``passive_count``
and ``passive_by_value``). A lesson measured by code of its own names it as ``"runner":
"hule_viz.<module>:<function>"`` (called with no argument, it returns what the lesson shows,
and ``expect`` is checked against that; e.g. the device port's "Your cable's delay").

``preset`` names a preset of the lessons file's own ``"presets"`` section or, failing that, of
``assets/presets.json`` (:mod:`hule_viz.presets`). A lesson preset has the presets' schema
(``params``, ``plant``, ``plant_set``, ``hand``, ``expect``), its ``params`` may hold any
configuration parameter (``model`` too: the 1-DoF paddle of docs/theory.md#closed-forms), and
``push`` [N] presses the device into the wall with a constant force (the paddle has no hand).

What a run shows (:func:`run_lesson`): the summary's ``passive``, ``passive_measured``,
``stable``, ``diverged``, ``safety_cut`` (whether the drives were cut), ``E_c_min``, ``E_c_end``,
``E_meas_min``, ``E_meas_end`` [J], ``f_max`` [N], ``contact_entries``, and, for the VDC
controller, from its trace channels (:mod:`hule_viz.control.telemetry`): ``vpf_max`` [W]
(largest |vpf_i| in contact),
``vpf_peak_link`` (the link whose flow is largest on average in contact), ``m_hat_moved`` [kg]
(largest change of a link-mass estimate), ``imp_res_mean`` [N] (eq. 20 residual in contact);
with a hand target, ``K_felt`` [N/m]: the handle force along the pull over the handle's
displacement from its desired position, averaged over the last 0.5 s (the stiffness eq. 20
renders). ``expect`` maps these to a boolean, a number (equal) or ``{"lt", "le", "gt", "ge"}``.
"""

from __future__ import annotations

import copy
import importlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz.config import SessionConfig, apply_params, params_of
from hule_viz.control.telemetry import ChannelWriter, controller_channels
from hule_viz.errors import ParamError
from hule_viz.jsonable import to_json
from hule_viz.presets import build_session, get_preset, load_presets
from hule_viz.resources import asset_path
from hule_viz.session import Session

__all__ = [
    "LESSON_KEYS",
    "check_lesson",
    "course_markdown",
    "get_lesson",
    "lesson_config",
    "lesson_preset",
    "lesson_session",
    "lesson_session_config",
    "lesson_setup",
    "load_lesson_file",
    "load_lessons",
    "run_lesson",
]

LESSON_KEYS: tuple[str, ...] = ("id", "title", "preset", "question", "watch", "answer", "expect")
"""Keys every lesson has (the ``hule-viz lessons --json`` schema)."""

_OPS = {
    "lt": lambda a, b: a < b,
    "le": lambda a, b: a <= b,
    "gt": lambda a, b: a > b,
    "ge": lambda a, b: a >= b,
}


def load_lesson_file(path: Path | None = None) -> dict[str, Any]:
    """The lessons file as read (``{"about", "presets", "lessons"}``).

    Raises:
        OSError, ValueError: the file is missing or not valid JSON.
    """
    p = path or asset_path("lessons.json")
    data: dict[str, Any] = json.loads(p.read_text(encoding="utf-8"))
    return data


def load_lessons(path: Path | None = None) -> list[dict[str, Any]]:
    """Every lesson in course order (each with all of :data:`LESSON_KEYS`).

    Raises:
        ParamError: a lesson lacks a key or names no known preset.
    """
    data = load_lesson_file(path)
    lessons = [dict(lesson) for lesson in data["lessons"]]
    own = {pr["id"] for pr in data.get("presets", [])}
    shared = {pr["id"] for pr in load_presets()}
    for lesson in lessons:
        missing = [k for k in LESSON_KEYS if k not in lesson]
        if missing:
            raise ParamError("lesson", f"lesson {lesson.get('id')!r} lacks {missing}")
        if lesson["preset"] not in own | shared:
            raise ParamError(
                "preset", f"lesson {lesson['id']!r}: unknown preset {lesson['preset']!r}"
            )
    return lessons


def get_lesson(lesson_id: str, path: Path | None = None) -> dict[str, Any]:
    """The lesson ``lesson_id``; ParamError naming ``lesson`` and the valid ids."""
    lessons = load_lessons(path)
    for lesson in lessons:
        if lesson["id"] == lesson_id:
            return lesson
    valid = ", ".join(lesson["id"] for lesson in lessons)
    raise ParamError("lesson", f"unknown lesson {lesson_id!r}; valid: {valid}")


def _as_lesson(lesson: Mapping[str, Any] | str, path: Path | None) -> dict[str, Any]:
    return get_lesson(lesson, path) if isinstance(lesson, str) else dict(lesson)


def lesson_preset(lesson: Mapping[str, Any] | str, path: Path | None = None) -> dict[str, Any]:
    """The preset a lesson runs: from the lessons file's ``presets``, else presets.json."""
    ls = _as_lesson(lesson, path)
    for pr in load_lesson_file(path).get("presets", []):
        if pr["id"] == ls["preset"]:
            return dict(pr)
    return get_preset(str(ls["preset"]))


def lesson_config(
    preset: Mapping[str, Any], overrides: Mapping[str, Any] | None = None
) -> SessionConfig:
    """The SessionConfig of a lesson preset (any configuration parameter in ``params``; its
    ``plant`` and ``plant_set``) with ``overrides`` applied on top."""
    values: dict[str, Any] = {"plant": str(preset.get("plant", "ideal"))}
    if preset.get("plant_set"):
        values["plant_set"] = dict(preset["plant_set"])
    cfg = apply_params(SessionConfig(), {**values, **dict(preset.get("params", {}))})
    return apply_params(cfg, dict(overrides or {})) if overrides else cfg


def lesson_session_config(
    lesson: Mapping[str, Any] | str, *, then: bool = False, path: Path | None = None
) -> SessionConfig:
    """The configuration the page applies for a lesson: its preset, its ``set`` and, with
    ``then``, the ``then`` step's ``set``."""
    ls = _as_lesson(lesson, path)
    over = dict(ls.get("set", {}))
    if then:
        over.update(ls.get("then", {}).get("set", {}))
    return lesson_config(lesson_preset(ls, path), over)


def lesson_setup(lesson: Mapping[str, Any] | str, path: Path | None = None) -> dict[str, Any]:
    """What the page (or an API client) applies for a lesson, JSON-ready: ``{"id", "title",
    "preset", "params"`` (every configuration parameter, :func:`hule_viz.config.params_of`),
    ``"then_params"`` (the same after the ``then`` step, or None), ``"hand"`` (``{"offset"
    [m] from the hand's start, "stiffness" [N/m]}`` or None), ``"push"`` [N] (0: none; a
    constant force into the wall, ``plant.set_push(-push * wall.n)``), ``"duration"`` [s] or
    None (the scenario's end)``}``."""
    ls = _as_lesson(lesson, path)
    pr = lesson_preset(ls, path)
    then = params_of(lesson_session_config(ls, then=True, path=path)) if "then" in ls else None
    out = {
        "id": ls["id"],
        "title": ls["title"],
        "preset": ls["preset"],
        "params": params_of(lesson_session_config(ls, path=path)),
        "then_params": then,
        "hand": pr.get("hand") or None,
        "push": float(pr.get("push") or 0.0),
        "duration": ls.get("duration"),
    }
    return to_json(out)  # type: ignore[no-any-return]


def lesson_session(
    lesson: Mapping[str, Any] | str,
    *,
    then: bool = False,
    overrides: Mapping[str, Any] | None = None,
    path: Path | None = None,
) -> Session:
    """A headless Session ready to run the lesson (hand target and push applied)."""
    ls = _as_lesson(lesson, path)
    pr = lesson_preset(ls, path)
    cfg = lesson_session_config(ls, then=then, path=path)
    if overrides:
        cfg = apply_params(cfg, dict(overrides))
    session = build_session(cfg)
    hand = pr.get("hand")
    if hand:
        target = session.x_start + np.asarray(hand.get("offset", (0.0, 0.0, 0.0)), dtype=float)
        session.set_hand_target(target, float(hand.get("stiffness", 300.0)))
    if pr.get("push"):
        session.plant.set_push(-float(pr["push"]) * session.wall.n)
    return session


def _run(
    session: Session, duration: float | None, hand: Mapping[str, Any] | None
) -> dict[str, Any]:
    """Step ``session`` (recording its controller's channels) and measure what it shows."""
    names = controller_channels(session.controller)
    writer = ChannelWriter(names, session.controller)
    T = session.cfg.plant.T
    t_stop = session.t_end if duration is None else session.plant.time + duration
    steps = max(0, round((t_stop - session.plant.time) / T))
    rows = np.zeros((steps, len(names)))
    done = 0
    for k in range(steps):
        if not session.step():
            break
        writer.write(rows[k])
        done += 1
    rows = rows[:done]
    summary = session.summary()
    shows: dict[str, Any] = {
        k: summary[k]
        for k in (
            "passive", "passive_measured", "stable", "diverged", "E_c_min", "E_c_end",
            "E_meas_min", "E_meas_end", "f_max", "contact_entries",
        )
    }  # fmt: skip
    shows["safety_cut"] = summary["safety_cut"] is not None
    tr = session.trace
    contact = tr["f_c"][: len(rows)] > 0.0 if len(tr) else np.zeros(0, dtype=bool)
    if "vpf_1" in names and len(rows):
        vpf = rows[:, [names.index(c) for c in names if c.startswith("vpf_") and c[4:].isdigit()]]
        m_hat = rows[:, [names.index(c) for c in names if c.startswith("m_hat_")]]
        res = rows[:, names.index("imp_res")]
        if contact.any():
            shows["vpf_max"] = float(np.abs(vpf[contact]).max())
            shows["vpf_peak_link"] = int(np.argmax(np.abs(vpf[contact]).mean(axis=0))) + 1
            shows["imp_res_mean"] = float(res[contact].mean())
        shows["m_hat_moved"] = float(np.abs(m_hat[-1] - m_hat[0]).max())
    if hand and len(tr) > 10:
        u = np.asarray(hand.get("offset", (0.0, 0.0, 0.0)), dtype=float)
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        last = tr["t"] >= tr["t"][-1] - 0.5
        disp = float(((tr["x"][last] - tr["x_d"][last]) @ u).mean())
        force = float((tr["f_h"][last] @ u).mean())
        shows["K_felt"] = force / disp if abs(disp) > 1e-9 else math.inf
    return shows


def check_lesson(expect: Mapping[str, Any], shows: Mapping[str, Any]) -> list[str]:
    """What differs between ``expect`` and what a run ``shows`` (empty: the lesson holds)."""
    out = []
    for key, want in expect.items():
        if key not in shows:
            out.append(f"{key}: not shown by this run")
            continue
        got = shows[key]
        if isinstance(want, bool):
            if bool(got) != want:
                out.append(f"{key}: expected {want}, got {got}")
        elif isinstance(want, Mapping):
            for op, bound in want.items():
                if op not in _OPS:
                    out.append(f"{key}: unknown comparison {op!r} (valid: {', '.join(_OPS)})")
                elif got is None or not _OPS[op](got, bound):
                    out.append(f"{key}: expected {op} {bound}, got {got}")
        elif got != want:
            out.append(f"{key}: expected {want}, got {got}")
    return out


def run_lesson(lesson: Mapping[str, Any] | str, path: Path | None = None) -> dict[str, Any]:
    """Run a lesson headless: ``{"id", "shows", "expect", "differs"}`` and, for a ``then``
    step, ``"then": {"shows", "expect", "differs"}``; for a ``sweep``, ``shows`` holds
    ``passive_max`` and ``passive_by_value``."""
    ls = _as_lesson(lesson, path)
    if "runner" in ls:  # measured by its own code: what it shows, checked against its expect
        shows = _runner(str(ls["runner"]))()
        return {"id": ls["id"], "shows": shows, "expect": ls["expect"],
                "differs": check_lesson(ls["expect"], shows)}  # fmt: skip
    pr = lesson_preset(ls, path)
    duration = ls.get("duration")
    if "sweep" in ls:
        param, values = ls["sweep"]["param"], list(ls["sweep"]["values"])
        by_value = {}
        for v in values:
            s = lesson_session(ls, overrides={param: v}, path=path)
            by_value[str(v)] = bool(_run(s, duration, pr.get("hand"))["passive"])
        passed = [v for v in values if by_value[str(v)]]
        shows: dict[str, Any] = {
            "passive_max": max(passed) if passed else None,
            "passive_count": len(passed),
            "passive_by_value": by_value,
        }
    else:
        shows = _run(lesson_session(ls, path=path), duration, pr.get("hand"))
    out: dict[str, Any] = {
        "id": ls["id"],
        "shows": shows,
        "expect": ls["expect"],
        "differs": check_lesson(ls["expect"], shows),
    }
    if "then" in ls:
        then = ls["then"]
        shows2 = _run(lesson_session(ls, then=True, path=path), duration, pr.get("hand"))
        out["then"] = {
            "set": then.get("set", {}),
            "shows": shows2,
            "expect": then["expect"],
            "differs": check_lesson(then["expect"], shows2),
        }
    return out


def _runner(name: str) -> Any:
    """The function ``"hule_viz.<module>:<function>"`` names (imported when a lesson runs)."""
    module, _, func = name.partition(":")
    if not (module.startswith("hule_viz.") and func):
        raise ParamError("runner", f"{name!r}: must be 'hule_viz.<module>:<function>'")
    return getattr(importlib.import_module(module), func)


def course_markdown(path: Path | None = None) -> str:
    """``docs/lessons.md``: the course as the lessons file has it (a test keeps them equal)."""
    data = load_lesson_file(path)
    lines = [
        "# Lessons",
        "",
        "<!-- generated from assets/lessons.json by hule_viz.lessons.course_markdown(); "
        "tests/test_lessons.py checks it -->",
        "",
        str(data.get("about", "")),
        "",
        "Run one: `hule-viz lessons --check ID` (what it shows against its expect); list them: "
        "`hule-viz lessons --json`.",
        "",
    ]
    for k, ls in enumerate(load_lessons(path), 1):
        pr = lesson_preset(ls, path)
        params = {**pr.get("params", {}), **ls.get("set", {})}
        lines += [
            f"## {k}. {ls['title']}",
            "",
            f"*Lesson `{ls['id']}`, preset `{ls['preset']}`"
            + (f" (plant `{pr['plant']}`)" if pr.get("plant") else "")
            + ".* Parameters: "
            + ", ".join(f"`{key}={_fmt(v)}`" for key, v in params.items())
            + (f"; push {pr['push']:g} N" if pr.get("push") else "")
            + (f"; hand target offset {pr['hand']['offset']} m" if pr.get("hand") else "")
            + "."
            + (f" Measured by `{ls['runner']}`." if "runner" in ls else ""),
            "",
            f"**Question.** {ls['question']}",
            "",
            f"**Watch.** {ls['watch']}",
            "",
            f"**Answer.** {ls['answer']}",
            "",
        ]
        if "then" in ls:
            lines += [f"**Then.** {ls['then']['text']}", ""]
        checked = f"Checked: `{json.dumps(ls['expect'])}`"
        if "then" in ls:
            checked += f", then `{json.dumps(ls['then']['expect'])}`"
        lines += [checked, ""]
    return "\n".join(lines).rstrip() + "\n"


def _fmt(v: Any) -> str:
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return json.dumps(copy.deepcopy(v)) if isinstance(v, (list, dict)) else str(v)
