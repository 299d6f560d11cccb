"""Running a typer app the way ``thermokit`` does (errors become one line, exit code 2)."""

from __future__ import annotations

from typing import Any


def run_app(application: Any) -> None:
    """Run a typer app: a :class:`ThermokitError` becomes a one-line message and exit code 2."""
    from rich.console import Console

    from thermokit import ThermokitError

    try:
        application()
    except ThermokitError as exc:
        Console(stderr=True).print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise SystemExit(2) from None
