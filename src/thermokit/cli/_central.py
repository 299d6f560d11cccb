"""``thermokit central serve | export | loadtest | add-operator``: the central unit."""

from __future__ import annotations

import getpass
import json
import sys
from pathlib import Path

import typer
from rich.console import Console

central_app = typer.Typer(help="The central unit: receive, store, serve.", no_args_is_help=True)


@central_app.command("serve")
def serve(
    db: str = typer.Option(
        "sqlite:///central.sqlite",
        help="store URL: sqlite:///PATH or postgresql+psycopg://USER:PW@HOST:PORT/DB",
    ),
    bind: str = typer.Option("tcp://0.0.0.0:7600", help="the node link's address"),
    http: str | None = typer.Option(None, help="HOST:PORT of the HTTP API (default: none)"),
    keys: Path = typer.Option(
        Path("central-keys"),
        help="the central's keys folder: central.key(_secret), nodes/ (allow-list), operators",
    ),
    rate_limit: float = typer.Option(5000.0, help="most envelopes per second per node"),
    ready_file: Path | None = typer.Option(None, help="touch this file once serving"),
    site: Path | None = typer.Option(
        None, help="the dashboard's site plan: GeoJSON outline, zones, node positions / views"
    ),
) -> None:
    """Receive from the allow-listed nodes, store, acknowledge; serve the HTTP API and dashboard."""
    import logging

    from thermokit.apps.central import CentralConfig, CentralService

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(message)s")
    console = Console(stderr=True)
    service = CentralService(
        CentralConfig(
            db=db,
            bind=bind,
            http=http,
            keys=keys,
            rate_limit_per_s=rate_limit,
            ready_file=ready_file,
            site=site,
        )
    )

    def ready(svc: CentralService) -> None:
        assert svc.store is not None and svc.link is not None
        pw = keys / "operator.password"
        console.print(
            f"central ready: link {svc.link.endpoint}, store {svc.store.safe_url}"
            + (f", dashboard http://{http}/" if http else "")
            + (f" (operator password in {pw})" if http and pw.exists() else "")
        )

    service.run(ready=ready)
    console.print(f"central stopped: {json.dumps(service.counters)}")


@central_app.command("export")
def export(
    db: str = typer.Option(..., help="store URL"),
    out: Path = typer.Option(..., "--out", "-o", help="output folder"),
    fmt: str = typer.Option("parquet", "--format", help="parquet, csv or geojson"),
) -> None:
    """Write the store's tables as Parquet, CSV or GeoJSON files for offline analysis."""
    from thermokit.apps.central import export_store

    written = export_store(db, out, fmt)
    for name, path in written.items():
        Console().print(f"{name:15s} {path}")


@central_app.command("add-operator")
def add_operator(
    name: str = typer.Argument(..., help="operator's login name"),
    users: Path = typer.Option(Path("central-keys/operators"), help="the operators file"),
    password: str | None = typer.Option(None, help="the password (default: asked)"),
) -> None:
    """Add or replace an operator who may log in to the HTTP API."""
    from thermokit.apps.central import add_user

    add_user(users, name, password if password is not None else getpass.getpass("password: "))
    Console().print(f"operator {name} in {users}")


@central_app.command("loadtest")
def loadtest(
    nodes: int = typer.Option(16, help="simulated nodes"),
    rate: float = typer.Option(30.0, help="OOI batches per second per node"),
    duration: float = typer.Option(60.0, help="seconds of sending"),
    kill_central: int = typer.Option(3, help="times the central is SIGKILLed and restarted"),
    cut: float | None = typer.Option(
        None, help="seconds node 0's link is cut (default duration/5)"
    ),
    db: str | None = typer.Option(None, help="store URL (default: a temporary SQLite file)"),
    work_dir: Path | None = typer.Option(None, help="keep keys, outboxes and logs here"),
    as_json: bool = typer.Option(False, "--json", help="print only the JSON result"),
) -> None:
    """Fault test: N nodes against a real central process killed and restarted k times."""
    from thermokit.apps.central import run_loadtest

    console = Console(stderr=True)
    result = run_loadtest(
        db=db, nodes=nodes, rate_hz=rate, duration_s=duration, kill_central=kill_central,
        cut_s=cut, work_dir=work_dir, progress=None if as_json else console.print,
    )  # fmt: skip
    sys.stdout.write(json.dumps(result, indent=None if as_json else 2) + "\n")
    ok = result["lost"] == 0 and result["duplicates"] == 0 and result["backlog_drained"]
    raise typer.Exit(0 if ok else 1)


def register(app: typer.Typer) -> None:
    """Add the ``central`` command group."""
    app.add_typer(central_app, name="central")
