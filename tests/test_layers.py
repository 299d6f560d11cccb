"""DESIGN.md's layers: imports only go downwards (interfaces → apps → capabilities → core).

Every module of ``src/thermokit`` is parsed (``ast``, nothing imported) and each
``import thermokit.X`` / ``from thermokit.X import …`` — at module level, inside functions and
under ``TYPE_CHECKING`` alike — is checked against the importing module's layer. A module may
import its own layer and any layer below; ``sim`` (core) uses core only.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "thermokit"

CORE, CAPABILITIES, APPS, INTERFACES = 0, 1, 2, 3
LAYER_NAMES = {CORE: "core", CAPABILITIES: "capabilities", APPS: "apps", INTERFACES: "interfaces"}
#: Top-level package / module of thermokit → layer (DESIGN.md "Layers"). ``_errors`` and
#: ``_check`` are the foundation every layer uses; ``boards`` (board specs) is core: the
#: simulator draws boards and calibration detects them.
LAYERS = {
    "_errors": CORE,
    "_check": CORE,
    "geometry": CORE,
    "camera": CORE,
    "thermal": CORE,
    "io": CORE,
    "boards": CORE,
    "sim": CORE,
    "calib": CAPABILITIES,
    "pano": CAPABILITIES,
    "detect": CAPABILITIES,
    "track": CAPABILITIES,
    "localize": CAPABILITIES,
    "rules": CAPABILITIES,
    "stabilize": CAPABILITIES,
    "mapping": CAPABILITIES,
    "sar": CAPABILITIES,
    "node": CAPABILITIES,
    "apps": APPS,
    "cli": INTERFACES,
    "viz": INTERFACES,
}

#: Known violations, each with who must fix it: (importing module, imported package).
#: Empty today — add an entry only with a comment naming the owner and the issue.
ALLOWED: set[tuple[str, str]] = set()


def _modules() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if "__pycache__" not in p.parts)


def _top(path: Path) -> str:
    rel = path.relative_to(SRC)
    return rel.parts[0].removesuffix(".py")


def _imported(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every thermokit import in a file."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = ["thermokit", *path.relative_to(SRC).parts[:-1]]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the importing module's package
                base = package[: len(package) - node.level + 1]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            if name == "thermokit":  # `from thermokit import X`: X may be a subpackage
                out += [(node.lineno, f"thermokit.{a.name}") for a in node.names]
            else:
                out.append((node.lineno, name))
    return [(line, name) for line, name in out if name.startswith("thermokit.")]


def _violations() -> list[str]:
    found = []
    for path in _modules():
        top = _top(path)
        if top == "__init__" or LAYERS.get(top) == INTERFACES:
            continue
        layer = LAYERS[top]
        for line, name in _imported(path):
            target = name.split(".")[1]
            if target not in LAYERS:
                continue  # a name re-exported by thermokit/__init__ (the errors)
            higher = LAYERS[target] > layer
            sim_beyond_core = top == "sim" and LAYERS[target] != CORE
            if (higher or sim_beyond_core) and (top, target) not in ALLOWED:
                where = f"{path.relative_to(SRC.parent)}:{line}"
                found.append(
                    f"{where} ({LAYER_NAMES[layer]}) imports {name} ({LAYER_NAMES[LAYERS[target]]})"
                )
    return found


def test_every_package_has_a_layer() -> None:
    tops = {_top(p) for p in _modules()} - {"__init__"}
    assert tops - set(LAYERS) == set(), "add the new package to LAYERS (DESIGN.md 'Layers')"


def test_imports_only_go_downwards() -> None:
    assert _violations() == []


def test_the_top_level_package_imports_only_the_errors() -> None:
    """``from thermokit import X`` must stay cheap and layer-free for every layer."""
    names = {name for _, name in _imported(SRC / "__init__.py")}
    assert names <= {"thermokit._errors"}


@pytest.mark.parametrize(
    ("layer_dir", "source", "expected"),
    [
        ("apps/panotherm", "from thermokit.viz import render_radar\n", "imports thermokit.viz"),
        ("pano", "def f():\n    from thermokit.apps import panotherm\n", "thermokit.apps"),
        ("geometry", "from thermokit import detect\n", "imports thermokit.detect"),
        ("sim", "from ..pano import Stitcher\n", "imports thermokit.pano"),
    ],
)
def test_the_check_catches_an_upward_import(
    tmp_path, monkeypatch, layer_dir, source, expected
) -> None:
    fake = tmp_path / "thermokit"
    (fake / layer_dir).mkdir(parents=True)
    (fake / layer_dir / "_bad.py").write_text(source)
    monkeypatch.setattr(sys.modules[__name__], "SRC", fake)
    (found,) = _violations()
    assert expected in found and "_bad.py" in found
