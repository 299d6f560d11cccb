"""``thermokit demo``: PanoTherm end to end on the simulator (``make demo``)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table

from thermokit.apps.panotherm.demo import DemoResult, DemoSettings, run_demo
from thermokit.viz import PanoThermPictures


def _summary(result: DemoResult) -> Table:
    cal, reg, t = result.calibration, result.registration, result.tracking
    loc = t.get("localization", {})
    table = Table(title="thermokit demo", show_header=True, pad_edge=False)
    table.add_column("measured")
    table.add_column("value", justify="right")
    table.add_column("how")
    worst = max(cal["intrinsics"], key=lambda r: r["rms_px"])
    table.add_row(
        "calibration RMS",
        f"{worst['rms_px']:.3f} px",
        f"worst camera ({worst['camera']}), {cal['model']} intrinsics",
    )
    table.add_row("rig RMS", f"{cal['rig_rms_px']:.3f} px", "joint rig adjustment")
    if "max_translation_error_mm" in reg:
        table.add_row(
            "registration error",
            f"{reg['max_translation_error_mm']:.1f} mm, {reg['max_rotation_error_deg']:.2f}°",
            "worst vehicle_from_cam vs truth",
        )
    if loc.get("n"):
        table.add_row(
            "localisation error",
            f"{loc['median_pct']:.1f} % (p90 {loc['p90_pct']:.0f} %)",
            f"of the distance, {loc['n']} tracked boxes at 2–15 m",
        )
    table.add_row(
        "IDF1 / HOTA / MOTA",
        f"{t['IDF1']:.1f} / {t['HOTA']:.1f} / {t['MOTA']:.1f}",
        "people within 15 m, IoU 0.5",
    )
    table.add_row(
        "seam crossings",
        f"{t['seam_crossings']} ({t['seam_id_switches']} switched)",
        "ids kept across the 360° seam",
    )
    table.add_row(
        "pipeline frame rate",
        f"{result.rates['pipeline_sets_per_s']:.0f} sets/s",
        f"{result.rates['with_video_sets_per_s']:.0f} sets/s with both videos",
    )
    alerts = t.get("zone_alerts")
    how = "enter"
    if alerts is not None:
        how = (
            f"enter: {alerts['found']} of {alerts['entries']} true entries, {alerts['false']} false"
        )
    table.add_row("zone alerts", str(sum(e["kind"] == "enter" for e in result.events)), how)
    table.add_row("wall time", f"{result.wall_s:.0f} s", "")
    return table


_DEFAULT = DemoSettings()


def demo(
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("demo_out"),
    seed: Annotated[int, typer.Option(help="Random seed of the simulations.")] = _DEFAULT.seed,
    duration: Annotated[
        float, typer.Option(help="Seconds of the blind-spot drive.")
    ] = _DEFAULT.duration_s,
    views: Annotated[
        int, typer.Option(help="Calibration views per camera (≥ 6).")
    ] = _DEFAULT.views,
    overlap_views: Annotated[
        int, typer.Option("--overlap-views", help="Calibration views per camera pair.")
    ] = _DEFAULT.overlap_views,
) -> None:
    """Simulate, calibrate, register, run PanoTherm and score it; writes OUT/report.html."""
    console = Console()
    settings = DemoSettings(
        seed=seed, views=views, overlap_views=overlap_views, duration_s=duration
    )
    logger = logging.getLogger("thermokit")
    level = logger.level
    logger.setLevel(logging.ERROR)  # the report lists camera gaps
    try:
        tasks: dict[str, TaskID] = {}
        with Progress(
            TextColumn("[progress.description]{task.description:<22}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
        ) as bar:

            def progress(stage: str, done: int, total: int | None) -> None:
                if stage not in tasks:
                    tasks[stage] = bar.add_task(stage, total=total)
                bar.update(tasks[stage], completed=done, total=total)

            result = run_demo(out, settings, progress=progress, pictures=PanoThermPictures)
    finally:
        logger.setLevel(level)  # the caller's logging (and other tests') stays as it was
    console.print(result.sync.summary_table())
    console.print(_summary(result))
    console.print(f"report: {result.files['report']}")
    for name in ("panorama_mp4", "radar_mp4", "tracks_csv", "config"):
        if name in result.files:
            console.print(f"{name:>13}: {result.files[name]}")


def register(app: typer.Typer) -> None:
    app.command("demo")(demo)
