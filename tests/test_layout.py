"""The package layout: subpackages by subject, imports running one way.

core -> io -> sim -> noise -> nav -> filter -> objective -> optimise -> studies -> datasets -> CLI
(``kfjax.cli`` and ``kfjax._commands``).  A module may import its own subpackage and those before
it; no library module imports the CLI.  Read from the source (every import statement, at module
level or inside a function), so a cycle hidden in a function body is caught too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import kfjax

ORDER = ["core", "io", "sim", "noise", "nav", "filter", "objective", "optimise", "studies",
         "datasets", "_commands", "cli"]
#: known back-edges (importer, imported), each inside the one function that needs it
ALLOWED = {("kfjax.io.load", "kfjax.datasets")}
PKG = Path(kfjax.__file__).parent


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
        elif isinstance(node, ast.ImportFrom) and node.level:
            raise AssertionError(f"{path}: relative import (the layout test reads absolute ones)")
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names)


def _module(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _subpackage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "kfjax" else None


def test_every_module_lives_in_a_subpackage():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert top == ["__init__.py", "cli.py"], top


def test_imports_run_one_way():
    rank = {name: i for i, name in enumerate(ORDER)}
    bad = []
    n_edges = 0
    for path in PKG.rglob("*.py"):
        src = _module(path)
        s = _subpackage(src)
        if s not in rank:
            continue
        for target in _imports(path):
            t = _subpackage(target)
            if t is None or t not in rank:
                continue
            n_edges += 1
            if rank[t] > rank[s] and (src, target) not in ALLOWED:
                bad.append(f"{src} imports {target}")
    assert n_edges > 100  # the scan saw the package's imports
    assert not bad, "\n".join(sorted(bad))


def _module_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (every import statement; ``from kfjax.x import
    y`` counts as importing ``kfjax.x.y`` where that is a module)."""
    mods = {_module(p): p for p in PKG.rglob("*.py")}
    graph = {m: set() for m in mods}
    for m, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                subs = [f"{node.module}.{a.name}" for a in node.names
                        if f"{node.module}.{a.name}" in mods]
                targets = subs or [node.module]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            graph[m] |= {t for t in targets if t in mods and t != m}
    return graph


def test_no_import_cycles_between_modules():
    """No module reaches itself through imports, inside a subpackage too (a cycle hidden in a
    function body counts), but for the known back-edges of :data:`ALLOWED`."""
    graph = _module_graph()
    for a, b in ALLOWED:
        graph[a].discard(b)
    assert sum(len(v) for v in graph.values()) > 200  # the scan saw the package's imports
    cycles, state = [], {}

    def visit(m, path):
        state[m] = "open"
        for t in sorted(graph[m]):
            if state.get(t) == "open":
                cycles.append(" -> ".join(path[path.index(t):] + [t]))
            elif t not in state:
                visit(t, path + [t])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_no_library_module_imports_the_cli():
    for path in PKG.rglob("*.py"):
        src = _module(path)
        if _subpackage(src) in ("_commands", "cli") or src == "kfjax":
            continue
        for target in _imports(path):
            assert not (target.startswith("kfjax._commands") or target == "kfjax.cli"), \
                f"{src} imports {target}"


def test_all_lists_every_public_name():
    public = {n for n in dir(kfjax) if not n.startswith("_")} - (set(ORDER) - {"datasets"})
    assert public == set(kfjax.__all__) - {"__version__"}
    assert all(hasattr(kfjax, n) for n in kfjax.__all__)
