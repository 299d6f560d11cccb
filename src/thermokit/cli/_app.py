"""The typer application. Each command lives in its own ``_<command>.py`` with ``register(app)``."""

from __future__ import annotations

import importlib
import sys

import typer
from rich.console import Console

import thermokit

app = typer.Typer(
    name="thermokit",
    help="Geometric thermal imaging: calibrate, stitch, localise, map.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# One entry per command module; each defines ``register(app: typer.Typer) -> None``.
_COMMAND_MODULES = [
    "thermokit.cli._info",
    "thermokit.cli._palette",
    "thermokit.cli._sim",
    "thermokit.cli._demo",
    "thermokit.cli._detect",
    "thermokit.cli._track",
    "thermokit.cli._pano",
    "thermokit.cli._register",
    "thermokit.cli._calibrate",
    "thermokit.cli._calibrate_time",  # adds time / thermal-depth to the calibrate group
    "thermokit.cli._calibrate_ground",  # adds ground to the calibrate group
    "thermokit.cli._calibrate_projector",  # adds projector to the calibrate group
    "thermokit.cli._run",
    "thermokit.cli._keys",
    "thermokit.cli._central",
    "thermokit.cli._central_bus",  # adds gateway / worker to the central group
    "thermokit.cli._sar",
    "thermokit.cli._map",
    "thermokit.cli._node",  # the node group (replay; node run adds to it)
    "thermokit.cli._node_run",  # adds run to the node group
]

for _name in _COMMAND_MODULES:
    importlib.import_module(_name).register(app)


@app.command()
def version() -> None:
    """Print the thermokit version and the versions of the libraries it runs on."""
    import cv2
    import numpy
    import scipy

    console = Console()
    console.print(f"thermokit {thermokit.__version__}")
    console.print(
        f"python {sys.version.split()[0]}, numpy {numpy.__version__}, "
        f"scipy {scipy.__version__}, opencv {cv2.__version__}"
    )


def main() -> None:
    """Entry point with the whole app (``thermokit.cli.main`` may build a smaller one)."""
    from thermokit.cli._run_app import run_app

    run_app(app)
