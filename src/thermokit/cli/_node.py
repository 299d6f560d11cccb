"""``thermokit node …``: the sensor node (issue #19).

``replay`` lives here; ``run`` (live, multi-process) is added to the same group by another
command module.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

#: The ``node`` group; other command modules add their commands to it (``node run``).
node_app = typer.Typer(
    help="The sensor node: camera chains → fused objects → events (issue #19).",
    no_args_is_help=True,
)


@node_app.command("replay")
def replay_cmd(
    recording: Annotated[
        Path, typer.Argument(help="recording folder (recording.yaml, calibration/, survey/)")
    ],
    config: Annotated[
        Path, typer.Option("--config", help="node YAML, e.g. examples/node-parking.yaml")
    ],
    out: Annotated[
        Path, typer.Option("--out", help="output folder: oois.jsonl, events.jsonl, summary.json")
    ],
    max_frames: Annotated[
        int | None, typer.Option("--max-frames", help="stop after this many frame sets")
    ] = None,
) -> None:
    """Replay a recording through the node in process (deterministic) and write its output."""
    from thermokit.node import NodeConfig, replay

    console = Console()
    cfg = NodeConfig.load(config)
    columns = (
        TextColumn("[progress.description]{task.description}"), BarColumn(),
        MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
    )  # fmt: skip
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task("node replay", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        summary = replay(recording, cfg, out, progress=progress, max_frames=max_frames)
    table = Table(title=f"node replay → {out}")
    table.add_column("camera")
    for col in ("frames", "processed", "skipped", "observations"):
        table.add_column(col, justify="right")
    for cam, s in summary.cameras.items():
        table.add_row(cam, *(str(s[c]) for c in ("frames", "processed", "skipped", "observations")))
    console.print(table)
    types = ", ".join(f"{k} {v}" for k, v in sorted(summary.events_by_type.items())) or "none"
    console.print(
        f"{summary.frame_sets} frame sets, {summary.objects} objects, {summary.events} events "
        f"({types}) in {summary.seconds:.1f} s"
    )


def register(app: typer.Typer) -> None:
    app.add_typer(node_app, name="node")
