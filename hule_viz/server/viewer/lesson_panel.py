"""The Lessons tab: the course of :func:`hule_viz.lessons.load_lessons`, one lesson at a time.

Each lesson shows its title, question and what to watch; **Apply** puts the live session on the
lesson's preset through the command model (model and plant first when they differ: the live
session switches between the exoskeleton and the 1-DoF paddle, docs/theory.md#closed-forms;
then the live parameters, the person's pull, reset, play), as the presets folder does;
**Next step** applies the lesson's ``then`` change; **Run headless** runs the lesson as
``hule-viz lessons`` checks it (:func:`hule_viz.lessons.run_lesson`, in a background thread of
this process) and shows what it showed beside the lesson's ``expect``; **Show the answer**
reveals the answer. Parameters the live session cannot change while it runs (for example
``t_reg``) are named when the lesson sets them otherwise.
"""

from __future__ import annotations

import html
import json
import logging
import os
import threading
from typing import Any

import numpy as np
import viser

from hule_viz.lessons import lesson_setup, load_lessons, run_lesson
from hule_viz.params import live_params
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer.actions import Actions
from hule_viz.server.viewer.hand import HandPanel

__all__ = ["LessonPanel", "lesson_markdown"]

log = logging.getLogger(__name__)

RUN_NICE = 10
"""Niceness of the thread running a lesson headless (the page's own threads come first)."""


def lesson_markdown(lesson: dict[str, Any], index: int, count: int) -> str:
    """The lesson's title, question and what to watch, as Markdown."""
    return (
        f"**Lesson {index + 1} of {count}: {lesson['title']}**\n\n"
        f"*Question.* {lesson['question']}\n\n"
        f"*Watch.* {lesson['watch']}"
    )


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return json.dumps(v)
    return str(v)


class LessonPanel:
    """The lesson course, built in the current GUI container.

    Args:
        runtime: the live runtime the lessons are applied to.
        server: the Viser server (or a client handle: its ``gui``).
        actions: command submission.
        hand: the hand panel a lesson with a pull drives (None: no pull).
        lessons: the course (default :func:`hule_viz.lessons.load_lessons`).
    """

    def __init__(
        self,
        runtime: LiveRuntime,
        server: Any,
        actions: Actions,
        hand: HandPanel | None,
        lessons: list[dict[str, Any]] | None = None,
    ) -> None:
        self.rt = runtime
        self.act = actions
        self.hand = hand
        self.lessons = load_lessons() if lessons is None else lessons
        self.index = 0
        self._runs: dict[str, dict[str, Any]] = {}
        self._running: threading.Thread | None = None
        gui = server.gui
        self.md = gui.add_markdown(" ")
        self.bg_nav = gui.add_button_group("Lesson", ("Previous", "Next"))
        self.b_apply = gui.add_button("Apply the lesson", icon=viser.Icon.SCHOOL, color="blue")
        self.b_then = gui.add_button("Next step", icon=viser.Icon.ARROW_RIGHT)
        self.b_run = gui.add_button("Run headless and check", icon=viser.Icon.PLAYER_PLAY)
        self.md_note = gui.add_markdown(" ")
        self.md_run = gui.add_markdown(" ")
        self.cb_answer = gui.add_checkbox("Show the answer", False)
        self.md_answer = gui.add_markdown(" ")
        self.bg_nav.on_click(lambda _e: self.go(self.index + (1 if self.bg_nav.value == "Next"
                                                              else -1)))  # fmt: skip
        self.b_apply.on_click(lambda e: self.apply(e, then=False))
        self.b_then.on_click(lambda e: self.apply(e, then=True))
        self.b_run.on_click(lambda _e: self.run_headless())
        self.cb_answer.on_update(lambda _e: self._show())
        self._show()

    @property
    def lesson(self) -> dict[str, Any]:
        """The lesson shown."""
        return self.lessons[self.index]

    def go(self, index: int) -> None:
        """Show lesson ``index`` (clamped to the course), answer hidden."""
        self.index = max(0, min(len(self.lessons) - 1, int(index)))
        self.cb_answer.value = False  # type: ignore[misc]
        self._show()

    def _show(self) -> None:
        if not self.lessons:
            self.md.content = "No lessons found."
            return
        ls = self.lesson
        setup = lesson_setup(ls)
        self.md.content = lesson_markdown(ls, self.index, len(self.lessons))
        then = ls.get("then")
        self.b_then.visible = bool(then)
        if then:
            self.b_then.label = "Next step: " + ", ".join(
                f"{k} = {_fmt(v)}" for k, v in then.get("set", {}).items()
            )
        self.md_note.content = self._note(setup)
        self.md_run.content = self._run_text(ls["id"])
        answer = str(ls["answer"])
        if then and then.get("text"):
            answer += f"\n\n*Then.* {then['text']}"
        self.md_answer.content = answer if self.cb_answer.value else " "

    def _note(self, setup: dict[str, Any]) -> str:
        p = setup["params"]
        fixed = self._fixed_differences(p)
        model = str(p.get("model", "hule7"))
        parts = [f"Preset **{setup['preset']}**, model **{model}**, plant **{p['plant']}**."]
        if model != str(self.rt.published["model"]):
            parts.append(f"Apply switches the live session to the {model} model.")
        if setup.get("hand"):
            parts.append("The person's hand pulls toward a target (drag it in the scene).")
        if fixed:
            parts.append(
                "The live session keeps " + ", ".join(fixed) + " (set when the server started); "
                "the headless run uses the lesson's."
            )
        return " ".join(parts)

    def _fixed_differences(self, p: dict[str, Any]) -> list[str]:
        """Configuration parameters the lesson sets that the live session cannot change now."""
        cfg = self.rt.config()  # the live session's, as published
        live = set(live_params())
        skip = {"plant", "plant_set", "model", "hand_target", "stiffness", *live}
        out = []
        for name, value in p.items():
            if name in skip or cfg is None or not hasattr(cfg, name):
                continue
            mine = getattr(cfg, name)
            if _fmt(mine) != _fmt(value):
                out.append(f"{name} = {_fmt(mine)} (lesson: {_fmt(value)})")
        return out

    def apply(self, event: Any, *, then: bool) -> None:
        """Put the live session on the lesson (``then``: after its next step); reset, play."""
        setup = lesson_setup(self.lesson)
        p = setup["then_params"] if then and setup.get("then_params") else setup["params"]
        model = str(p.get("model", "hule7"))
        plant = (str(p.get("plant", "ideal")), dict(p.get("plant_set") or {}))
        st = self.rt.published
        if model != st.get("model") or plant != (st.get("plant"), dict(st.get("plant_set") or {})):
            self.act.submit(event, "set_options", model=model, plant=plant[0], plant_set=plant[1])
        names = set(live_params())
        self.act.submit(event, "set_params", **{k: v for k, v in p.items() if k in names})
        hand = setup.get("hand")
        if self.hand is not None:
            if hand:
                start = np.asarray(self.rt.scene_info()["x_start"], dtype=float)
                target = start + np.asarray(hand.get("offset", (0.0, 0.0, 0.0)), dtype=float)
                self.hand.pull_toward(event, target, float(hand.get("stiffness", 300.0)))
            else:
                self.hand.release(event)
        self.act.submit(event, "reset")
        self.act.submit(event, "play")

    # ------------------------------------------------------------------ headless runs
    def run_headless(self) -> threading.Thread | None:
        """Run the shown lesson headless in a background thread (one at a time); returns it."""
        if self._running is not None and self._running.is_alive():
            return None
        lesson_id = str(self.lesson["id"])
        self._runs[lesson_id] = {"running": True}
        self.md_run.content = self._run_text(lesson_id)
        self._running = threading.Thread(
            target=self._run, args=(lesson_id,), name="hule-lesson", daemon=True
        )
        self._running.start()
        return self._running

    def _run(self, lesson_id: str) -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), RUN_NICE)
        except (OSError, AttributeError):
            log.debug("could not lower the lesson run's priority")
        try:
            self._runs[lesson_id] = run_lesson(lesson_id)
        except Exception as exc:
            log.exception("lesson %s failed", lesson_id)
            self._runs[lesson_id] = {"error": str(exc)}
        if self.lessons and self.lesson["id"] == lesson_id:
            self.md_run.content = self._run_text(lesson_id)

    def _run_text(self, lesson_id: str) -> str:
        r = self._runs.get(lesson_id)
        if r is None:
            return " "
        if r.get("running"):
            return "Running the lesson headless..."
        if "error" in r:
            return f"The headless run failed: {html.escape(r['error'])}"
        lines = ["| run | what | shows | expected | holds |", "|---|---|---|---|---|"]
        for tag, part in (("lesson", r), ("then", r.get("then"))):
            if not part:
                continue
            for key, want in part["expect"].items():
                got = part["shows"].get(key)
                ok = not any(str(d).startswith(f"{key}:") for d in part["differs"])
                lines.append(
                    f"| {tag} | {key} | {_fmt(got)} | {_fmt(want)} | {'yes' if ok else 'NO'} |"
                )
        return "Headless run (`run_lesson`):\n\n" + "\n".join(lines)
