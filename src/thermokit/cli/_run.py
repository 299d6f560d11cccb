"""``thermokit run CONFIG.yaml``: the PanoTherm pipeline as the configuration describes it."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.logging import RichHandler
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from thermokit.apps.panotherm import PanoThermRun, PipelineResult, RunSummary, load_config
from thermokit.viz import PanoThermPictures


def _summary_table(summary: RunSummary) -> Table:
    stats = summary.pipeline
    table = Table(title="Run summary", show_header=False, pad_edge=False)
    table.add_column("item", no_wrap=True)
    table.add_column("value")
    table.add_row("frame sets", f"{stats.frame_sets} in {summary.wall_s:.1f} s wall time")
    table.add_row(
        "pipeline",
        f"{stats.frame_sets_per_s:.0f} sets/s ({sum(stats.stage_ms().values()):.2f} ms per set: "
        + ", ".join(f"{k} {v:.2f}" for k, v in stats.stage_ms().items())
        + ")",
    )
    if stats.frame_sets:
        out_ms = {k: 1e3 * v / stats.frame_sets for k, v in summary.output_s.items()}
        table.add_row("outputs", ", ".join(f"{k} {v:.2f} ms" for k, v in out_ms.items()))
    table.add_row("tracks", f"{stats.track_ids} ids, {stats.tracked_rows} tracked boxes")
    enters = [e for e in summary.events if e.kind == "enter"]
    zones = sorted({e.rule for e in enters})
    table.add_row(
        "zone alerts",
        f"{len(enters)} enter / {stats.leave_events} leave"
        + (f" ({', '.join(zones)})" if zones else ""),
    )
    if summary.unreadable_frames:
        first = summary.unreadable_frames[0]
        table.add_row(
            "unreadable frames",
            f"{len(summary.unreadable_frames)} skipped (e.g. {first[0]}: {first[1]})",
        )
    gaps = [c for c in stats.camera_ids if stats.missing[c] or stats.bad_frames[c]]
    for cam in gaps:
        table.add_row(
            f"camera {cam}",
            f"{stats.missing[cam]} sets without a frame, {stats.bad_frames[cam]} bad frames, "
            f"{stats.nuc[cam]} NUC",
        )
    for name, path in summary.written.items():
        table.add_row(name, str(path))
    for note in summary.notes:
        table.add_row("note", note)
    return table


def register(app: typer.Typer) -> None:
    @app.command("run")
    def run(
        config: Annotated[Path, typer.Argument(help="PanoTherm configuration (YAML).")],
        rerun: Annotated[
            Path | None,
            typer.Option("--rerun", help="Also log to this Rerun .rrd file (extra 'viz')."),
        ] = None,
        max_sets: Annotated[
            int | None, typer.Option("--max-sets", help="Stop after this many frame sets.")
        ] = None,
    ) -> None:
        """Run PanoTherm: sources, rig, registration, detector, zones and outputs from CONFIG.

        Writes the outputs the configuration enables (tracks CSV / JSON lines and
        events.csv next to them, MOT file, panorama and radar MP4, Rerun) and prints the
        synchronisation statistics and a summary.
        """
        console = Console()
        handler = RichHandler(console=console, show_path=False, show_time=False)
        logger = logging.getLogger("thermokit")
        level = logger.level
        logger.addHandler(handler)
        logger.setLevel(logging.WARNING)
        try:
            cfg = load_config(config)
            prepared = PanoThermRun(cfg, rerun=rerun, pictures=PanoThermPictures)
            for note in prepared.notes:
                console.print(f"[yellow]note:[/] {note}")
            total = prepared.expected_sets if max_sets is None else max_sets
            with Progress(
                TextColumn("[progress.description]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=console,
                transient=True,
            ) as bar:
                task = bar.add_task("PanoTherm", total=total)

                def advance(result: PipelineResult) -> None:
                    bar.advance(task)
                    for e in result.events:
                        where = (
                            ""
                            if e.position_xy_m is None
                            else (f" at ({e.position_xy_m[0]:.1f}, {e.position_xy_m[1]:.1f}) m")
                        )
                        colour = "red" if e.kind == "enter" else "green"
                        bar.console.print(
                            f"[{colour}]{e.time_s:7.2f} s  track #{e.track_id} {e.kind}s "
                            f"{e.rule}{where}[/]"
                        )

                summary = prepared.run(max_sets=max_sets, progress=advance)
        finally:
            logger.removeHandler(handler)
            logger.setLevel(level)  # the caller's logging stays as it was
        console.print(summary.sync.summary_table())
        console.print(summary.pipeline.summary_table())
        console.print(_summary_table(summary))
