"""``thermokit sar run CONFIG`` and ``thermokit sar probe CONFIG --probe poses.csv``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from thermokit.apps.sar import SarRun, SarSummary, load_config
from thermokit.sar import read_probe_csv

sar_app = typer.Typer(
    help="Thermal spatial augmented reality: temperatures projected onto the scene.",
    no_args_is_help=True,
)


def _summary_table(s: SarSummary) -> Table:
    table = Table(title="SAR summary", show_header=False, pad_edge=False)
    table.add_column("item", no_wrap=True)
    table.add_column("value")
    table.add_row("frames", f"{s.frames} projected in {s.wall_s:.1f} s wall time")
    table.add_row("projection", f"{s.projection_hz:.1f} Hz (projection stage alone)")
    table.add_row(
        "blank pixels",
        f"{100 * s.blank_fraction:.1f} % without a surface, "
        f"{100 * s.no_temperature_fraction:.1f} % without a temperature (mean)",
    )
    table.add_row("depth holes", f"{100 * s.depth_hole_fraction:.2f} % of the depth pixels")
    table.add_row("latency", f"{1e3 * s.latency_s:.1f} ms compensated; thermal frames used are "
                  f"{1e3 * s.mean_abs_offset_s:.1f} ms from the wanted time (mean)")  # fmt: skip
    if s.no_thermal:
        table.add_row(
            "skipped", f"{s.no_thermal} depth frames without a thermal frame close enough"
        )
    if s.nuc_skipped:
        table.add_row("NUC", f"{s.nuc_skipped} thermal frames skipped (shutter)")
    if s.unreadable:
        table.add_row(
            "unreadable",
            f"{len(s.unreadable)} frames skipped (e.g. {s.unreadable[0][0]}: {s.unreadable[0][1]})",
        )
    if s.probe:
        found = sum(r.found for _, _, r in s.probe)
        table.add_row("probe", f"{len(s.probe)} readings, {found} on a surface")
    for name, path in s.written.items():
        table.add_row(name, str(path))
    return table


@sar_app.command("run")
def run(
    config: Annotated[Path, typer.Argument(help="SAR configuration (YAML, see docs/sar.md).")],
    max_frames: Annotated[
        int | None, typer.Option("--max-frames", help="Stop after this many depth frames.")
    ] = None,
) -> None:
    """Replay a recording: paint each depth frame with the matching thermal frame for the projector.

    Writes PNG frames / an MP4 and shows a borderless full-screen window as the configuration
    says, and prints a summary (frames, blank pixels, latency, Hz).
    """
    console = Console()
    prepared = SarRun(load_config(config))
    with Progress(TextColumn("[progress.description]{task.description}"), BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  transient=True) as bar:  # fmt: skip
        task = bar.add_task("SAR", total=prepared.expected_frames if max_frames is None
                            else max_frames)  # fmt: skip
        summary = prepared.run(max_frames=max_frames, progress=lambda _: bar.advance(task))
    console.print(_summary_table(summary))


@sar_app.command("probe")
def probe(
    config: Annotated[Path, typer.Argument(help="SAR configuration (YAML).")],
    poses: Annotated[Path, typer.Option("--probe", help="Tracker poses CSV: time_s,x_m,y_m,z_m[,…] "
                                        "(tracker frame; probe.depth_from_tracker maps it).")],
) -> None:  # fmt: skip
    """Print the temperature at each probe pose (the depth frame nearest in time)."""
    console = Console()
    prepared = SarRun(load_config(config))
    readings = prepared.probe_readings(read_probe_csv(poses))
    table = Table(title="Probe readings")
    for col in ("pose time s", "x, y, z (m)", "depth frame s", "distance mm", "reading"):
        table.add_column(col)
    for pose, t, r in readings:
        dist = f"{1e3 * r.distance_m:.1f}" if r.found else "–"
        table.add_row(f"{pose.time_s:.3f}", ", ".join(f"{v:.3f}" for v in pose.point), f"{t:.3f}",
                      dist, r.message)  # fmt: skip
    console.print(table)


def register(app: typer.Typer) -> None:
    app.add_typer(sar_app, name="sar")
