"""The ``thermokit`` command line (typer). Thin: parse, call a library function, print.

``app`` (every command) is built on first use. :func:`main` builds only the command group
it is asked for when that group's modules are known (:data:`_GROUP_MODULES`): a
``thermokit central serve`` does not import the simulator, calibration and PanoTherm, which
halves its start-up (the servers' supervisors and tests start it often).
"""

from __future__ import annotations

import sys
from typing import Any

from thermokit.cli._run_app import run_app

#: First argument → the command modules that define it (everything else: the whole app).
_GROUP_MODULES: dict[str, tuple[str, ...]] = {
    "central": ("thermokit.cli._central", "thermokit.cli._central_bus"),
    "keys": ("thermokit.cli._keys",),
    "node": ("thermokit.cli._node", "thermokit.cli._node_run"),
}


def main() -> None:
    """Entry point: the whole app, or only the command group asked for (module docstring)."""
    import importlib

    argv = sys.argv[1:]
    modules = _GROUP_MODULES.get(argv[0]) if argv else None
    if modules is None:
        from thermokit.cli._app import app as full

        run_app(full)
        return
    import typer

    small = typer.Typer(name="thermokit", no_args_is_help=True, add_completion=False,
                        pretty_exceptions_enable=False)  # fmt: skip
    for name in modules:
        importlib.import_module(name).register(small)
    run_app(small)


def __getattr__(name: str) -> Any:
    if name == "app":
        from thermokit.cli._app import app

        return app
    raise AttributeError(f"module 'thermokit.cli' has no attribute {name!r}")


__all__ = ["app", "main", "run_app"]
