"""The layers of docs/architecture.md: imports only go down (interfaces → apps → core).

Every module of ``src/thermokit`` is parsed (``ast``, nothing imported) and each
``import thermokit.X`` / ``from thermokit.X import …`` — at module level, inside functions and
under ``TYPE_CHECKING`` alike — is checked against the importing module's layer. A module may
import its own layer and any layer below; ``sim`` (core) uses core only.

Two rules hold inside the apps layer: an app never imports another app (apps share code only
through a capability), and an app imports ``sim`` only from its demo (the ``demo/`` package of
the app) — everywhere else simulated frames come through ``thermokit.sources``.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "thermokit"

CORE, CAPABILITIES, APPS, INTERFACES = 0, 1, 2, 3
LAYER_NAMES = {CORE: "core", CAPABILITIES: "capabilities", APPS: "apps", INTERFACES: "interfaces"}
#: Top-level package / module of thermokit → layer (docs/architecture.md, "Layers"). ``_errors``
#: and ``_check`` are the foundation every layer uses; ``boards`` (board specs) and ``vehicle``
#: (the vehicle's body) are core: the simulator draws boards and calibration detects them,
#: the simulator drives the vehicle and the apps mask it.
LAYERS = {
    "_errors": CORE,
    "_check": CORE,
    "geometry": CORE,
    "camera": CORE,
    "thermal": CORE,
    "io": CORE,
    "boards": CORE,
    "vehicle": CORE,
    "sim": CORE,
    "sources": CAPABILITIES,
    "rules": CAPABILITIES,
    "calib": CAPABILITIES,
    "pano": CAPABILITIES,
    "detect": CAPABILITIES,
    "track": CAPABILITIES,
    "localize": CAPABILITIES,
    "stabilize": CAPABILITIES,
    "fusion": CAPABILITIES,
    "transport": CAPABILITIES,
    "store": CAPABILITIES,
    "mapping": CAPABILITIES,
    "sar": CAPABILITIES,
    "node": CAPABILITIES,
    "apps": APPS,
    "cli": INTERFACES,
    "viz": INTERFACES,
}

#: Known violations of the layer rule, each with who must fix it: (importing top-level
#: package, imported package). Empty today — add an entry only with a comment naming the
#: owner and the issue. The two apps rules below have no exceptions.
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
            if name in ("thermokit", "thermokit.apps"):  # `from thermokit(.apps) import X`:
                out += [(node.lineno, f"{name}.{a.name}") for a in node.names]  # a subpackage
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


def _app(path: Path) -> str | None:
    """The app a module belongs to (``apps/<app>/…``); None outside the apps' folders."""
    rel = path.relative_to(SRC).parts
    return rel[1] if len(rel) > 2 and rel[0] == "apps" else None


def _is_demo(path: Path) -> bool:
    """Tell whether a module is an app's demo: under ``apps/<app>/demo/``."""
    rel = path.relative_to(SRC).parts
    return len(rel) > 3 and rel[2] == "demo"


#: The two apps rules (keys of :func:`_app_violations`).
OTHER_APP, SIM_OUTSIDE_DEMO = "other app", "sim outside the demo"


def _app_violations() -> list[tuple[str, str]]:
    """(rule, where and what) of every app module importing another app, or ``sim``.

    Importing ``sim`` is allowed only in the app's demo.
    """
    found = []
    for path in _modules():
        app = _app(path)
        if app is None:
            continue
        where = path.relative_to(SRC.parent)
        for line, name in _imported(path):
            parts = name.split(".")
            if parts[1] == "apps" and len(parts) > 2 and parts[2] != app:
                found.append((OTHER_APP, f"{where}:{line} (app {app}) imports another app {name}"))
            elif parts[1] == "sim" and not _is_demo(path):
                found.append(
                    (
                        SIM_OUTSIDE_DEMO,
                        f"{where}:{line} (app {app}, not its demo) imports {name}: get "
                        "simulated frames through thermokit.sources",
                    )
                )
    return found


def test_every_package_has_a_layer() -> None:
    tops = {_top(p) for p in _modules()} - {"__init__"}
    assert tops - set(LAYERS) == set(), "add the new package to LAYERS (docs/architecture.md)"


def test_imports_only_go_downwards() -> None:
    assert _violations() == []


def test_no_app_imports_another_app() -> None:
    assert [what for rule, what in _app_violations() if rule == OTHER_APP] == []


def test_apps_import_sim_only_from_the_demo() -> None:
    assert [what for rule, what in _app_violations() if rule == SIM_OUTSIDE_DEMO] == []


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


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        ("apps/node/_bad.py", "from thermokit.apps.panotherm import Zone\n", OTHER_APP),
        ("apps/node/_bad.py", "from thermokit.apps import panotherm\n", OTHER_APP),
        ("apps/node/sub/_bad.py", "from ...panotherm import _zones\n", OTHER_APP),
        ("apps/node/_bad.py", "def f():\n    import thermokit.apps.sar\n", OTHER_APP),
        ("apps/panotherm/_bad.py", "from thermokit.sim import build_scenario\n", SIM_OUTSIDE_DEMO),
        ("apps/panotherm/_bad.py", "from thermokit import sim\n", SIM_OUTSIDE_DEMO),
        ("apps/panotherm/_bad.py", "from ...sim import SCENARIOS\n", SIM_OUTSIDE_DEMO),
        ("apps/panotherm/stages/_bad.py", "import thermokit.sim._render\n", SIM_OUTSIDE_DEMO),
        ("apps/panotherm/_demo_bad.py", "from thermokit.sim import simulate\n", SIM_OUTSIDE_DEMO),
    ],
)
def test_the_check_catches_an_app_importing_another_app_or_sim(
    tmp_path, monkeypatch, module, source, expected
) -> None:
    fake = tmp_path / "thermokit"
    (fake / module).parent.mkdir(parents=True)
    (fake / module).write_text(source)
    monkeypatch.setattr(sys.modules[__name__], "SRC", fake)
    ((rule, what),) = _app_violations()
    assert rule == expected and "_bad.py" in what


@pytest.mark.parametrize(
    ("module", "source"),
    [
        ("apps/panotherm/_ok.py", "from thermokit.apps.panotherm._zones import Zone\n"),
        ("apps/panotherm/_ok.py", "from . import _zones\nfrom thermokit.apps import panotherm\n"),
        ("apps/panotherm/_ok.py", "from thermokit.sources import simulator_sources\n"),
        ("apps/panotherm/demo/__init__.py", "from thermokit.sim import simulate\n"),
        ("apps/panotherm/demo/_evaluate.py", "from ....sim import build_scenario\n"),
        ("apps/__init__.py", "from thermokit.apps import panotherm\n"),
        ("sources/_ok.py", "from thermokit.sim import build_scenario\n"),
    ],
)
def test_the_apps_rules_pass_own_app_demo_and_sources(
    tmp_path, monkeypatch, module, source
) -> None:
    fake = tmp_path / "thermokit"
    (fake / module).parent.mkdir(parents=True)
    (fake / module).write_text(source)
    monkeypatch.setattr(sys.modules[__name__], "SRC", fake)
    assert _app_violations() == []
