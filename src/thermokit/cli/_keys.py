"""``thermokit keys new NAME``: CurveZMQ key pairs for nodes and centrals."""

from __future__ import annotations

import shutil
from pathlib import Path

import typer
from rich.console import Console

keys_app = typer.Typer(help="CurveZMQ key pairs of the node ↔ central link.", no_args_is_help=True)


@keys_app.command("new")
def new(
    name: str = typer.Argument(..., help="the pair's name; for a node its node_id"),
    out: Path = typer.Option(Path("."), "--out", "-o", help="folder for NAME.key(_secret)"),
    allow: Path | None = typer.Option(
        None, help="also copy NAME.key into this allow-list folder (a central's KEYS/nodes)"
    ),
    overwrite: bool = typer.Option(False, help="replace an existing pair of that name"),
) -> None:
    """Make NAME.key (public: copy it to the central's allow-list) and NAME.key_secret."""
    from thermokit.transport import new_keypair

    pair = new_keypair(name, out, overwrite=overwrite)
    console = Console()
    console.print(f"public key  {out / (name + '.key')}")
    console.print(f"secret key  {out / (name + '.key_secret')}  (keep it on this machine)")
    if allow is not None:
        allow.mkdir(parents=True, exist_ok=True)
        shutil.copy(out / f"{name}.key", allow / f"{name}.key")
        console.print(f"allowed     {allow / (name + '.key')}")
    console.print(f"Z85 public  {pair.public.decode()}")


def register(app: typer.Typer) -> None:
    """Add the ``keys`` command group."""
    app.add_typer(keys_app, name="keys")
