"""What the README promises a person: its length, its first two commands, its links, the names
and commands it quotes; the docs site builds strictly; no lab-notebook phrases anywhere."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"

BANNED = ("this stop", "previous stop", "first wave", "this wave")
"""Phrases of a measurement log that belong to git history, not to a reader."""

PENDING: frozenset[str] = frozenset()
"""Files that still carry a banned phrase, to be rewritten by their owner: the test fails when
one of them is clean (remove it here) or when another file gains a phrase."""


def _text() -> str:
    return README.read_text(encoding="utf-8")


def test_readme_is_short_and_starts_with_the_two_commands() -> None:
    lines = _text().splitlines()
    assert len(lines) <= 150, len(lines)
    block = lines[lines.index("```bash") + 1 : lines.index("```bash") + 3]
    assert block[0].startswith("pip install -e . && python app.py")
    assert block[1].startswith('pip install -e ".[dev]" && python -m pytest')
    assert lines.index("```bash") <= 3  # the first thing after the title
    for heading in ("## Three paths", "### Teacher", "### Student", "### Researcher",
                    "## What the simulation shows, against the paper"):  # fmt: skip
        assert any(ln.startswith(heading) for ln in lines), heading


def test_every_link_and_picture_exists() -> None:
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", _text())
    local = [t for t in targets if not t.startswith("http")]
    assert "docs/screenshot.png" in local and "docs/judged.md" in local
    for t in local:
        assert (ROOT / t).exists(), t
    paths = {"teacher": "### Teacher", "student": "### Student", "researcher": "### Researcher"}
    text = _text()
    for who, heading in paths.items():
        section = text.split(heading, 1)[1].split("\n## ", 1)[0].split("\n### ", 1)[0]
        assert "Next: [" in section, f"the {who} path has no next link"


def test_the_commands_it_quotes_parse() -> None:
    from hule_viz.cli.main import build_parser

    parser = build_parser()
    commands = [ln.strip() for ln in _text().splitlines() if ln.strip().startswith("hule-viz ")]
    assert len(commands) >= 6, commands
    for cmd in commands:
        argv = shlex.split(cmd.split("#", 1)[0])[1:]
        parser.parse_args(argv)  # exits (SystemExit) on an unknown command or flag


def test_the_names_it_quotes_exist() -> None:
    from hule_viz.lessons import load_lessons
    from hule_viz.presets import load_presets

    text = _text()
    lessons = load_lessons()
    assert 'a course that starts at "The sampled wall leaks energy"' in text
    assert lessons[0]["title"] == "The sampled wall leaks energy"
    presets = {p["id"]: p for p in load_presets()}
    assert presets["unstable_wall"]["name"].startswith("Unstable wall")


def test_the_python_it_quotes_runs_as_far_as_the_configuration() -> None:
    code = _text().split("```python\n", 1)[1].split("```", 1)[0]
    config_lines = "\n".join(ln for ln in code.splitlines() if "run()" not in ln)
    scope: dict[str, object] = {}
    exec(config_lines, scope)  # the import and the configuration, not the 10 s run
    cfg = scope["cfg"]
    assert cfg.plant.profile == "able" and cfg.controller == "vdc"  # type: ignore[attr-defined]


def test_no_measurement_log_phrases_in_the_repository() -> None:
    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    files += [str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")]
    found = set()
    for name in set(files):
        path = ROOT / name
        if path.suffix not in (".py", ".md", ".toml", ".json", ".txt", ".yml", ".yaml", ""):
            continue
        if not path.is_file() or name == "tests/test_readme.py":
            continue
        text = path.read_text(encoding="utf-8", errors="replace").lower()
        if any(p in text for p in BANNED):
            found.add(name)
    assert found == PENDING, f"with a banned phrase: {sorted(found)}; expected {sorted(PENDING)}"


def test_every_docs_page_is_in_the_site_navigation() -> None:
    nav = set(re.findall(r"^\s+- [^:]+: (\S+\.md)$", (ROOT / "mkdocs.yml").read_text(), re.M))
    pages = {p.name for p in (ROOT / "docs").glob("*.md")}
    assert pages == nav, (
        f"pages not in mkdocs.yml's nav: {sorted(pages - nav)}; gone: {sorted(nav - pages)}"
    )


@pytest.mark.slow
def test_the_docs_site_builds_strictly(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "site" / "controllers" / "index.html").is_file()
    reference = (tmp_path / "site" / "reference" / "index.html").read_text()
    assert "register_controller" in reference and "SessionConfig" in reference
