"""The ``thermokit`` command line (typer). Thin: parse, call a library function, print."""

from thermokit.cli._app import app, main

__all__ = ["app", "main"]
