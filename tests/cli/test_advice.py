"""Every ``--option`` that a message, a help text or a doc names is an option of a command.

The source of ``src/thermokit`` is scanned for string literals (f-string parts included) and
``docs/*.md`` for text that names ``--some-option``; each must be a parameter of some
``thermokit`` command, found by walking the click commands typer builds. Options of other
tools (``pip install --no-deps``, ``v4l2-ctl --set-fmt-video``) are recognised by the tool's
name in the same string or line.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Any

import pytest
import typer

from thermokit.cli import app

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src" / "thermokit"
DOCS = ROOT / "docs"
_OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]+")
#: A string or doc line naming one of these is advice about another tool's options.
_OTHER_TOOLS = (
    "pip install",
    "v4l2-ctl",
    "python -m pytest",
    "python -m benchmarks",
    "ruff ",
    "mypy ",
    "swiftshader",  # Chromium's own switches (the map viewer's browser test)
)


def _cli_options() -> set[str]:
    found: set[str] = set()

    def walk(cmd: Any) -> None:  # typer's click commands (typer may vendor its own click)
        for param in cmd.params:
            found.update(o for o in (*param.opts, *param.secondary_opts) if o.startswith("--"))
        for sub in getattr(cmd, "commands", {}).values():
            walk(sub)

    walk(typer.main.get_command(app))
    return found | {"--help"}  # click adds it to every command outside ``params``


def _named(text: str) -> list[str]:
    if any(tool in text for tool in _OTHER_TOOLS):
        return []
    return _OPTION.findall(text)


def _source_mentions() -> list[tuple[str, str]]:
    out: set[tuple[str, str]] = set()
    for path in sorted(SRC.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.JoinedStr):  # an f-string: its literal parts as one text
                text = "".join(
                    v.value
                    for v in node.values
                    if isinstance(v, ast.Constant) and isinstance(v.value, str)
                )
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                text = node.value
            else:
                continue
            where = f"{path.relative_to(ROOT)}:{node.lineno}"
            out.update((where, opt) for opt in _named(text))
    return sorted(out)


def _doc_mentions() -> list[tuple[str, str]]:
    out: set[tuple[str, str]] = set()
    for path in sorted(DOCS.glob("*.md")):
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            out.update((f"{path.relative_to(ROOT)}:{n}", opt) for opt in _named(line))
    return sorted(out)


OPTIONS = _cli_options()


def test_the_scan_finds_options() -> None:
    assert {"--board", "--model", "--report"} <= OPTIONS
    assert len(_source_mentions()) > 20


@pytest.mark.parametrize(("where", "option"), _source_mentions() + _doc_mentions())
def test_every_named_option_exists(where: str, option: str) -> None:
    assert option in OPTIONS, f"{where} names {option}, which no thermokit command has"
