"""``thermokit node run``: the live node — a supervised process per camera chain plus fusion."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table


def run_cmd(
    config: Annotated[
        Path,
        typer.Argument(
            help="node YAML with a `sources:` section (and optional `runtime:`, `central:`)"
        ),
    ],
    out: Annotated[
        Path, typer.Option("--out", help="output folder: oois.jsonl, events.jsonl, health.json")
    ] = Path("node-out"),
    duration: Annotated[
        float | None,
        typer.Option("--duration", help="stop after S seconds (default: SIGTERM / Ctrl-C)"),
    ] = None,
    recording: Annotated[
        Path | None,
        typer.Option(
            "--recording",
            help="replay this recording at its own pace instead of the config's sources",
        ),
    ] = None,
) -> None:
    """Run the node on live sources until SIGTERM / Ctrl-C, --duration or the sources end.

    One process per camera chain and a fusion process exchange protobuf messages over
    ZeroMQ; a crashed or hung chain is restarted while the others go on. Writes
    oois.jsonl / events.jsonl, publishes OOIs and events on the node's PUB socket and
    prints a health summary at exit (also written to health.json).
    """
    from thermokit._errors import InvalidInputError
    from thermokit.node._runtime import run_node

    if duration is not None and not duration > 0:
        raise InvalidInputError(f"--duration must be > 0 seconds, got {duration}")
    console = Console()
    console.print(f"node run: {config} → {out} (SIGTERM or Ctrl-C stops it cleanly)")
    summary = run_node(config, out=out, duration_s=duration, recording=recording)
    out.mkdir(parents=True, exist_ok=True)
    (out / "health.json").write_text(json.dumps(summary.as_dict(), indent=2) + "\n")
    table = Table(title=f"node run: {summary.wall_s:.1f} s, stopped by {summary.stop_reason}")
    table.add_column("process")
    for col in ("frames", "dropped", "bad", "restarts", "CPU s", "cores"):
        table.add_column(col, justify="right")
    for name, p in summary.processes.items():
        c = p.counters
        frames = c.get("frames_read", c.get("frame_sets", ""))
        dropped = c.get("frames_dropped", c.get("dropped_sets", 0)) + c.get("send_dropped", 0)
        cores = p.cpu_s / summary.wall_s if summary.wall_s else 0.0
        table.add_row(
            name, str(int(frames)) if frames != "" else "", str(int(dropped)),
            str(int(c.get("frames_bad", c.get("rejected_messages", 0)))),
            f"{p.restarts} ({p.hangs} hung)" if p.hangs else str(p.restarts),
            f"{p.cpu_s:.2f}", f"{cores:.2f}",
        )  # fmt: skip
    console.print(table)
    f = summary.fusion
    console.print(
        f"{int(f.get('frame_sets', 0))} frame sets ({int(f.get('partial_sets', 0))} partial, "
        f"{int(f.get('dropped_sets', 0))} dropped), {int(f.get('oois', 0))} OOIs, "
        f"{int(f.get('events', 0))} events; frame → output latency p50 "
        f"{1e3 * f.get('latency_p50_s', 0):.0f} ms, p99 {1e3 * f.get('latency_p99_s', 0):.0f} ms"
        f"; frame → event p50 {1e3 * f.get('event_latency_p50_s', 0):.0f} ms, p99 "
        f"{1e3 * f.get('event_latency_p99_s', 0):.0f} ms; {summary.cores:.2f} cores on average"
    )


def register(app: typer.Typer) -> None:
    """Add ``thermokit node run`` to the ``node`` group."""
    from thermokit.cli._node import node_app

    node_app.command("run")(run_cmd)
