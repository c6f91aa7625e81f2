"""The house: modules import one way, and no import circle exists.

Every ``import`` of a railspectrum module is read from the source (also those inside
functions), and the graph is checked:

* no circle, through any number of modules;
* ``process`` (the process's state: its signals, what a forked worker inherits) imports
  nothing of railspectrum's, so that every layer may import it, ``io`` too;
* ``io`` imports nothing of railspectrum's but itself and ``process``;
* the computing modules never import ``io``, ``render``, ``run`` or ``cli``;
* ``render`` never imports ``run``, ``study`` or ``cli``; ``run`` and ``study`` (a study
  across machines, at the level of a run) never import ``cli``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import railspectrum

PACKAGE = Path(railspectrum.__file__).parent


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                base = node.module
                for alias in node.names:
                    full = f"{base}.{alias.name}"
                    targets.add(full if full in modules else base)
            elif isinstance(node, ast.Import):
                targets.update(a.name for a in node.names)
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def _layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "api"
    if parts[1] == "__main__":
        return "cli"
    if parts[1] == "process":
        return "process"
    return parts[1] if parts[1] in ("io", "render", "run", "study", "cli") else "compute"


def test_no_import_circle() -> None:
    graph = _graph()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = [*path[path.index(nxt):], nxt]
                raise AssertionError("import circle: " + " → ".join(cycle))
            if nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)


def test_layers_import_one_way() -> None:
    allowed = {
        "process": set(),
        "io": {"process", "io"},
        "compute": {"process", "compute"},
        "render": {"process", "compute", "io", "render"},
        "run": {"process", "compute", "io", "render"},
        "study": {"process", "compute", "io", "render", "study"},
        "cli": {"process", "compute", "io", "render", "run", "study", "cli", "api"},
        "api": {"process", "compute"},
    }
    wrong = [f"{a} ({_layer(a)}) imports {b} ({_layer(b)})"
             for a, targets in _graph().items() for b in sorted(targets)
             if _layer(b) not in allowed[_layer(a)]]
    assert not wrong, wrong


def test_the_graph_is_read() -> None:
    """The checks above see the imports (a parser that saw none would pass them)."""
    graph = _graph()
    assert "railspectrum.engine" in graph["railspectrum.sweep"]
    assert "railspectrum.collectives" in graph["railspectrum.sweep"]
    assert _layer("railspectrum.collectives") == "compute"
    assert "railspectrum.render.figures" in graph["railspectrum.run"]  # inside a function
    assert "railspectrum.io.files" in graph["railspectrum.io"]
    assert "railspectrum.process" in graph["railspectrum.io.files"]  # io may import it
    assert _layer("railspectrum.process") == "process"
    # The tools (issue 13): computing beside the sweep, drawn by render, run by run and cli.
    assert _layer("railspectrum.tools") == "compute"
    assert "railspectrum.sweep" in graph["railspectrum.tools"]
    assert "railspectrum.tools" in graph["railspectrum.render.tools"]
    assert "railspectrum.tools" in graph["railspectrum.run"]


def _private_imports() -> list[str]:
    """``module: from other import _name`` for every private name (one underscore) that a
    module of the package imports from another of its modules (a private module, such as
    ``railspectrum._arrow``, may be imported as a whole)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    found = []
    for name, path in sorted(modules.items()):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not (isinstance(node, ast.ImportFrom) and node.module and node.level == 0
                    and node.module.split(".")[0] == "railspectrum"):
                continue
            for alias in node.names:
                private = alias.name.startswith("_") and not alias.name.startswith("__")
                if private and f"{node.module}.{alias.name}" not in modules:
                    found.append(f"{name}: from {node.module} import {alias.name}")
    return found


def test_no_private_name_crosses_modules() -> None:
    # What another module needs is public and documented.
    assert _private_imports() == []
