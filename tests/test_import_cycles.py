"""No import circles between modules of ``src/thermokit`` or ``benchmarks``.

Every module is parsed (``ast``, nothing imported) and every import — at module level, inside
functions and under ``TYPE_CHECKING`` alike — becomes an edge to the module it names:
``from pkg import name`` points at ``pkg.name`` when that is a module and at ``pkg`` (its
``__init__``) otherwise; relative imports are resolved against the importing module. A
circle (a strongly connected component of more than one module) fails the test, naming the
modules in order, so that the import goes one way once the shared part is moved out.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: (folder holding the top-level package, top-level package) pairs that are checked.
TREES = ((ROOT / "src", "thermokit"), (ROOT, "benchmarks"))


def module_files(base: Path, package: str) -> dict[str, Path]:
    """Dotted module name → file, for every ``.py`` under ``base / package``."""
    out = {}
    for path in sorted((base / package).rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        parts = list(path.relative_to(base).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The known module ``name`` refers to (itself or its nearest known parent)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The known modules that ``module`` (in file ``path``) imports anywhere in its body."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    package = module if is_package else module.rpartition(".")[0]
    targets: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - node.level + 1]
                base = ".".join([*base_parts, node.module] if node.module else base_parts)
            else:
                base = node.module or ""
            names = [f"{base}.{a.name}" for a in node.names if a.name != "*"] or [base]
            # `from pkg import name`: the submodule if there is one, else the package itself
            names = [n if n in modules else base for n in names]
        else:
            continue
        for name in names:
            target = _resolve(name, modules)
            if target is not None and target != module:
                targets.add(target)
    return targets


def import_graph(trees: tuple[tuple[Path, str], ...]) -> dict[str, set[str]]:
    """Module → modules it imports, over all ``trees`` (imports between the trees count)."""
    modules: dict[str, Path] = {}
    for base, package in trees:
        modules.update(module_files(base, package))
    return {m: imports_of(m, p, modules) for m, p in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every circle: one list per strongly connected component of > 1 module (Tarjan).

    Each list is ordered along one closed walk through its component.
    """
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(v: str) -> None:  # recursion depth ≤ number of modules (a few hundred)
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_walk(c, graph) for c in components]


def _walk(component: list[str], graph: dict[str, set[str]]) -> list[str]:
    """A circle through the component's first module (breadth-first back to it)."""
    members = set(component)
    start = component[0]
    parents: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(parents[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w not in parents:
                    parents[w] = v
                    nxt.append(w)
        frontier = nxt
    return component  # pragma: no cover - a strongly connected component always closes


def test_no_import_cycles() -> None:
    graph = import_graph(TREES)
    assert len(graph) > 100  # the trees were found
    found = cycles(graph)
    assert not found, "import circles:\n" + "\n".join(" → ".join(c) for c in found)


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        (  # module level ↔ inside a function
            {
                "fake/__init__.py": "",
                "fake/_a.py": "from fake._b import thing\n",
                "fake/_b.py": "def thing():\n    from fake import _a\n    return _a\n",
            },
            [["fake._a", "fake._b", "fake._a"]],
        ),
        (  # relative imports and TYPE_CHECKING, three modules
            {
                "fake/__init__.py": "",
                "fake/sub/__init__.py": "",
                "fake/sub/_x.py": "from ._y import Y\n",
                "fake/sub/_y.py": "from typing import TYPE_CHECKING\n"
                "if TYPE_CHECKING:\n    from fake._z import Z\n",
                "fake/_z.py": "import fake.sub._x\n",
            },
            [["fake._z", "fake.sub._x", "fake.sub._y", "fake._z"]],
        ),
        (  # a package and a module it imports that imports the package back
            {"fake/__init__.py": "from fake._a import A\n", "fake/_a.py": "import fake\n"},
            [["fake", "fake._a", "fake"]],
        ),
        (  # one way only: no circle
            {
                "fake/__init__.py": "from fake._a import A\nfrom fake._b import B\n",
                "fake/_a.py": "from fake._b import B\n",
                "fake/_b.py": "import os\nfrom fake._c import C\n",
                "fake/_c.py": "def f():\n    import numpy\n",
            },
            [],
        ),
    ],
)
def test_cycles_are_found_in_a_fake_tree(tmp_path, files, expected) -> None:
    _write(tmp_path, files)
    assert cycles(import_graph(((tmp_path, "fake"),))) == expected
