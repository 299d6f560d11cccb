"""The repository describes itself: no citations of documents outside it, no dead doc links.

- No file in ``src/``, ``tests/`` or ``benchmarks/`` (nor ``pyproject.toml``) cites the team's
  planning document, which is not part of the repository: cite ``docs/architecture.md``,
  ``docs/conventions.md`` or ``CONTRIBUTING.md`` instead.
- Every relative Markdown link in ``README.md``, ``CONTRIBUTING.md``, ``CHANGELOG.md`` and
  ``docs/*.md`` points to a file that exists.
- Every ``docs/NAME.md`` mentioned anywhere in those files or in the package resolves.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The planning document's name, split so that this file does not match itself.
_OUTSIDE = re.compile("DESIGN" + r"(\.md|:)")
_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_DOC_MENTION = re.compile(r"(?<![\w/.-])docs/[\w.-]+\.md")

MARKDOWN = sorted(
    [ROOT / name for name in ("README.md", "CONTRIBUTING.md", "CHANGELOG.md")]
    + list((ROOT / "docs").glob("*.md"))
)
SOURCES = sorted(
    [p for top in ("src", "tests", "benchmarks") for p in (ROOT / top).rglob("*.py")]
    + [ROOT / "pyproject.toml", ROOT / "Makefile"]
)


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def test_the_markdown_files_exist() -> None:
    missing = [_rel(p) for p in MARKDOWN if not p.is_file()]
    assert missing == [], f"missing: {missing}"
    assert (ROOT / "docs" / "architecture.md") in MARKDOWN


def test_nothing_cites_a_document_outside_the_repository() -> None:
    found = [
        f"{_rel(path)}:{n}: {line.strip()}"
        for path in SOURCES
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if _OUTSIDE.search(line)
    ]
    assert found == [], "cite docs/architecture.md or docs/conventions.md instead:\n" + "\n".join(
        found
    )


@pytest.mark.parametrize("path", MARKDOWN, ids=_rel)
def test_relative_links_resolve(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    dead = []
    for target in _LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a URL or an anchor in the same page
        file = target.split("#", 1)[0]
        if not (path.parent / file).exists():
            dead.append(target)
    assert dead == [], f"{_rel(path)} links to missing files: {dead}"


def test_mentioned_doc_pages_exist() -> None:
    dead = sorted(
        f"{_rel(path)}: {name}"
        for path in MARKDOWN + SOURCES
        if path.is_file() and path != Path(__file__).resolve()  # this file's own samples
        for name in set(_DOC_MENTION.findall(path.read_text(encoding="utf-8")))
        if not (ROOT / name).is_file()
    )
    assert dead == [], f"mentions of doc pages that do not exist: {dead}"


def test_the_checks_catch_what_they_claim(tmp_path: Path) -> None:
    assert _OUTSIDE.search("see " + "DESIGN" + ".md, Layers")
    assert _OUTSIDE.search("(" + "DESIGN" + ": people 2–15 m)")
    assert not _OUTSIDE.search("see docs/architecture.md")
    assert _LINK.findall("[a](docs/x.md) and [b](https://x.org) [c](#top)") == [
        "docs/x.md",
        "https://x.org",
        "#top",
    ]
    assert _DOC_MENTION.findall("`docs/conventions.md`, ../docs/no.md") == ["docs/conventions.md"]
