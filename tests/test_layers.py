"""The layer contract of the package, read from the source with ``ast`` (nothing is imported).

Layers, lowest first (a module may import its own layer and the ones below, never above)::

    core < analysis < recording < server < cli

``core`` is the model of the device and its control: the modules and packages listed in
:data:`CORE`. Every import counts: module level, inside functions, under ``if TYPE_CHECKING``,
and ``importlib.import_module("...")`` / ``__import__("...")`` calls with a literal name.
There must also be no import cycle between modules; imports guarded by ``if TYPE_CHECKING``
never run and are left out of the cycle check only.

A new top-level module or package must be given a layer here (the test says so).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

PACKAGE = "hule_viz"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

LAYERS: tuple[str, ...] = ("core", "analysis", "recording", "server", "cli")
"""Layer names, lowest first."""

CORE: frozenset[str] = frozenset({
    "errors", "resources", "params", "config", "plant_config", "model", "spatial", "jsonable",
    "_jit", "_cptr", "sim", "control", "session", "trace", "commands", "presets", "lessons",
    "batch", "verdicts",
})  # fmt: skip
"""Top-level modules and packages of ``hule_viz`` in the core layer."""

TOP_LEVEL_LAYER: dict[str, str] = {
    **dict.fromkeys(CORE, "core"),
    "analysis": "analysis",
    "device": "analysis",
    "recording": "recording",
    "server": "server",
    "cli": "cli",
    "__main__": "cli",
}
"""Layer of each top-level module or package; the package's own ``__init__`` is core."""


@dataclass(frozen=True)
class Import:
    """One import statement (or call) found in a module."""

    source: str
    """Importing module (dotted)."""
    target: str
    """Imported ``hule_viz`` module (dotted), resolved to a module of the tree when possible."""
    line: int
    type_only: bool
    """Under ``if TYPE_CHECKING:`` (never executed)."""

    def where(self, modules: dict[str, Path]) -> str:
        """``hule_viz/<file>.py:<line>`` of the statement."""
        base = modules[PACKAGE].parent.parent
        return f"{modules[self.source].relative_to(base).as_posix()}:{self.line}"


def module_name(path: Path, root: Path = ROOT) -> str:
    """Dotted name of a source file under ``root`` (``pkg/__init__.py`` -> ``pkg``)."""
    parts = [root.name, *path.relative_to(root).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def discover(root: Path = ROOT) -> dict[str, Path]:
    """Every module of the package: dotted name -> file."""
    return {
        module_name(p, root): p for p in sorted(root.rglob("*.py")) if "__pycache__" not in p.parts
    }


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _absolute(module: str | None, level: int, source: str, is_package: bool) -> str:
    """Absolute name of ``from <level dots><module> import ...`` inside ``source``."""
    if level == 0:
        return module or ""
    base = source.split(".")
    if not is_package:
        base.pop()
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join([*base, module] if module else base)


def _literal_import_call(node: ast.Call) -> str | None:
    """The module name of ``importlib.import_module("x")`` / ``import_module("x")`` /
    ``__import__("x")`` with a literal string, else None."""
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    if name not in ("import_module", "__import__") or not node.args:
        return None
    arg = node.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value
    return None


def imports_of(
    source: str, tree: ast.AST, is_package: bool, known: dict[str, Path] | set[str]
) -> Iterator[Import]:
    """Every import of a ``hule_viz`` module in ``tree`` (all nesting levels)."""

    def resolve(name: str) -> str:
        # the longest prefix that is a module of the tree ("pkg.mod.attr" -> "pkg.mod")
        parts = name.split(".")
        for k in range(len(parts), 0, -1):
            cand = ".".join(parts[:k])
            if cand in known:
                return cand
        return name

    def visit(node: ast.AST, type_only: bool) -> Iterator[Import]:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.body:
                yield from visit(child, True)
            for child in node.orelse:
                yield from visit(child, type_only)
            return
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node.module, node.level, source, is_package)
            for a in node.names:
                sub = f"{base}.{a.name}"
                # "from pkg import submodule" imports the submodule; else the names come from pkg
                names.append(sub if sub in known else base)
        elif isinstance(node, ast.Call):
            literal = _literal_import_call(node)
            if literal is not None:
                names = [literal]
        for name in names:
            if name == PACKAGE or name.startswith(PACKAGE + "."):
                yield Import(source, resolve(name), getattr(node, "lineno", 0), type_only)
        for child in ast.iter_child_nodes(node):
            yield from visit(child, type_only)

    seen: set[tuple[str, int, bool]] = set()
    for imp in visit(tree, False):
        key = (imp.target, imp.line, imp.type_only)
        if imp.target != source and key not in seen:
            seen.add(key)
            yield imp


def all_imports(modules: dict[str, Path]) -> list[Import]:
    out: list[Import] = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        out.extend(imports_of(name, tree, path.name == "__init__.py", modules))
    return out


def layer_of(module: str) -> str | None:
    """Layer of a dotted module name; None when its top-level name is not assigned."""
    parts = module.split(".")
    if len(parts) == 1:
        return "core"  # the package's own __init__
    return TOP_LEVEL_LAYER.get(parts[1])


def layer_violations(imports: list[Import], modules: dict[str, Path]) -> list[str]:
    out = []
    for imp in imports:
        src, dst = layer_of(imp.source), layer_of(imp.target)
        if src is None or dst is None:
            continue  # reported by the layer-assignment test
        if LAYERS.index(dst) > LAYERS.index(src):
            out.append(
                f"{imp.where(modules)}: {imp.source} (layer {src}) imports {imp.target} "
                f"(layer {dst}, higher){' [TYPE_CHECKING only]' if imp.type_only else ''}"
            )
    return out


def cycles(imports: list[Import]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each as a cycle path."""
    graph: dict[str, set[str]] = {}
    for imp in imports:
        if not imp.type_only:
            graph.setdefault(imp.source, set()).add(imp.target)
            graph.setdefault(imp.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    comps: list[list[str]] = []
    counter = 0

    def strong(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(_cycle_path(sorted(comp), graph))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return comps


def _cycle_path(comp: list[str], graph: dict[str, set[str]]) -> list[str]:
    """One closed path through a strongly connected component, from its first member back."""
    members = set(comp)
    start = comp[0]
    prev: dict[str, str] = {}
    frontier = [start]
    while frontier:  # breadth-first, inside the component, until an edge leads back to start
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(prev[path[-1]])
                    return [*reversed(path), start]
                if w not in prev:
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    return comp  # not reached: every member of a component lies on a cycle through start


# --------------------------------------------------------------------------------------------
# the checker finds what it must (on synthetic sources), so the contract tests can fail
# --------------------------------------------------------------------------------------------
def _synthetic(tmp_path: Path, files: dict[str, str]) -> tuple[dict[str, Path], list[Import]]:
    root = tmp_path / PACKAGE
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    modules = discover(root)
    imports = []
    for name, path in modules.items():
        imports.extend(imports_of(name, ast.parse(path.read_text()), path.name == "__init__.py",
                                  modules))  # fmt: skip
    return modules, imports


def test_checker_sees_every_kind_of_import(tmp_path: Path) -> None:
    _, imports = _synthetic(tmp_path, {
        "__init__.py": "",
        "session.py": (
            "import importlib\n"
            "from typing import TYPE_CHECKING\n"
            "if TYPE_CHECKING:\n    from hule_viz.server.api import App\n"
            "def f():\n    from hule_viz.analysis import metrics\n"
            "def g():\n    return importlib.import_module('hule_viz.cli.main')\n"
        ),
        "analysis/__init__.py": "",
        "analysis/metrics.py": "from ..session import Session\nfrom . import paddle\n",
        "analysis/paddle.py": "",
        "server/__init__.py": "",
        "server/api.py": "",
        "cli/__init__.py": "",
        "cli/main.py": "",
    })  # fmt: skip
    got = {(i.source, i.target, i.type_only) for i in imports}
    assert got == {
        ("hule_viz.session", "hule_viz.server.api", True),
        ("hule_viz.session", "hule_viz.analysis.metrics", False),
        ("hule_viz.session", "hule_viz.cli.main", False),
        ("hule_viz.analysis.metrics", "hule_viz.session", False),
        ("hule_viz.analysis.metrics", "hule_viz.analysis.paddle", False),
    }
    modules = discover(tmp_path / PACKAGE)
    bad = layer_violations(imports, modules)
    assert len(bad) == 3 and all("higher" in b for b in bad)
    assert cycles(imports) == [["hule_viz.analysis.metrics", "hule_viz.session",
                                "hule_viz.analysis.metrics"]]  # fmt: skip


# --------------------------------------------------------------------------------------------
# the contract on the real package
# --------------------------------------------------------------------------------------------
def test_every_module_has_a_layer() -> None:
    modules = discover()
    assert f"{PACKAGE}.session" in modules and f"{PACKAGE}.control" in modules  # read the tree
    unassigned = sorted(m for m in modules if layer_of(m) is None)
    assert not unassigned, (
        "modules without a layer (assign it a layer in tests/test_layers.py, CORE or "
        f"TOP_LEVEL_LAYER): {', '.join(unassigned)}"
    )


def test_no_module_imports_a_higher_layer() -> None:
    modules = discover()
    imports = all_imports(modules)
    assert imports, "no imports found: the checker is not reading the package"
    bad = layer_violations(imports, modules)
    assert not bad, (
        f"{len(bad)} import(s) against the layers {' < '.join(LAYERS)}:\n  " + "\n  ".join(bad)
    )


def test_no_import_cycle() -> None:
    modules = discover()
    found = cycles(all_imports(modules))
    assert not found, f"{len(found)} import cycle(s) between modules:\n  " + "\n  ".join(
        " -> ".join(c) for c in found
    )
