"""``thermokit central gateway`` and ``thermokit central worker``: the JetStream scale-out."""

from __future__ import annotations

import logging
from pathlib import Path

import typer


def gateway(
    bind: str = typer.Option("tcp://0.0.0.0:5556", "--bind", help="Node link address."),
    nats: str = typer.Option(
        "nats://127.0.0.1:4222", "--nats", help="NATS server URLs, comma-separated."
    ),
    keys: Path = typer.Option(
        Path("central-keys"), "--keys", help="Central key folder (central.key, nodes/)."
    ),
    replicas: int = typer.Option(
        1, "--replicas", help="JetStream replicas of the stream (3 on a 3-server cluster)."
    ),
    rate_limit: float | None = typer.Option(
        None, "--rate-limit", help="Most envelopes per second per node."
    ),
    ready_file: Path | None = typer.Option(
        None, "--ready-file", help="Written once the gateway serves."
    ),
) -> None:
    """Receive nodes (same protocol as `central serve`) and publish to NATS JetStream."""
    from thermokit.apps.central import Gateway, GatewayConfig

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(message)s")
    Gateway(
        GatewayConfig(
            bind=bind, nats=nats.split(","), keys=keys, replicas=replicas,
            rate_limit_per_s=rate_limit, ready_file=ready_file,
        )
    ).run()  # fmt: skip


def worker(
    nats: str = typer.Option(
        "nats://127.0.0.1:4222", "--nats", help="NATS server URLs, comma-separated."
    ),
    db: str = typer.Option(..., "--db", help="Store URL (postgresql+psycopg://… for several)."),
    replicas: int = typer.Option(1, "--replicas", help="JetStream replicas of the stream."),
    batch: int = typer.Option(256, "--batch", help="Most messages per transaction."),
    ack_wait: float = typer.Option(
        10.0, "--ack-wait", help="Seconds before JetStream redelivers an unacknowledged message."
    ),
    name: str = typer.Option("ingest", "--name", help="Label for logs."),
    ready_file: Path | None = typer.Option(
        None, "--ready-file", help="Written once the worker consumes."
    ),
) -> None:
    """Consume the JetStream stream and write it to the store (run N of them)."""
    from thermokit.apps.central import IngestWorker, WorkerConfig

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(message)s")
    IngestWorker(
        WorkerConfig(
            nats=nats.split(","), db=db, replicas=replicas, batch=batch, ack_wait_s=ack_wait,
            name=name, ready_file=ready_file,
        )
    ).run()  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add ``gateway`` and ``worker`` to the ``central`` group."""
    from thermokit.cli._central import central_app

    central_app.command("gateway")(gateway)
    central_app.command("worker")(worker)
