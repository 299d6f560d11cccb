"""``thermokit sim SCENARIO --out DIR``: write a simulated recording with ground truth."""

from __future__ import annotations

import os
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn
from rich.table import Table

from thermokit.sim import MULTI_KIND_SCENARIOS, ROOM_VARIANTS, SCENARIOS, simulate


def sim(
    scenario: str = typer.Argument(
        ..., help=f"one of: {', '.join(SCENARIOS + MULTI_KIND_SCENARIOS)}"
    ),
    out: Path = typer.Option(..., "--out", "-o", help="output folder (must be new or empty)"),
    seed: int = typer.Option(0, help="random seed: the same seed gives identical recordings"),
    duration: float | None = typer.Option(
        None,
        help="seconds (blindspot: 20, parking: 30, room: 20, workcell: 4; not for calibration)",
    ),
    board: str | None = typer.Option(
        None,
        help="calibration board KIND:COLSxROWS:PITCH, e.g. acircles:4x11:30mm, or "
        "charuco:COLSxROWS:SQUARE:MARKER:DICT, e.g. charuco:7x5:40mm:30mm:DICT_4X4_50",
    ),
    views: int | None = typer.Option(None, help="calibration views per camera (default 12)"),
    placement: str | None = typer.Option(
        None,
        help="calibration view placement: edges (default: close, tilted, reaching the "
        "image border), centres (farther, board centres on a 3x3 grid) or partial (charuco "
        "boards: as edges, but partly past the image border)",
    ),
    variant: str | None = typer.Option(
        None,
        help=f"room only: {' | '.join(ROOM_VARIANTS)} (walk: through two rooms, default; "
        "timecal: a hot bright ball moved in front of the still rig, for calibrate time)",
    ),
    dark: bool = typer.Option(False, help="room only: lights off (RGB near black)"),
    drive: str | None = typer.Option(
        None, help="blindspot: straight (default) or turns (90° left and right turns)"
    ),
    lighting: str | None = typer.Option(
        None,
        help="parking only: sun (default: sunlit, hard shadows), shade (overcast) or "
        "night (street lamps, headlights)",
    ),
    color_scale: float | None = typer.Option(
        None,
        help="parking only: resolution factor of the 6 MP (3072x2048) colour camera, "
        "in (0, 1] (default 0.5; tests use 0.125)",
    ),
    overwrite: bool = typer.Option(False, help="replace an existing non-empty output folder"),
    workers: int = typer.Option(
        min(os.cpu_count() or 1, 4),
        help="render processes (1 = in this process; the recording does not depend on it)",
    ),
) -> None:
    """Simulate a scenario (rig, scene, sensors) and write frames + ground truth."""
    console = Console()
    start = time.perf_counter()
    with Progress(
        "[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
        TimeRemainingColumn(), console=console, transient=True,
    ) as bar:  # fmt: skip
        task = bar.add_task(f"simulating {scenario}", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        rec = simulate(
            scenario, out, seed=seed, duration_s=duration, board=board, views=views,
            placement=placement, overwrite=overwrite, progress=progress,
            workers=workers, variant=variant, dark=dark, drive=drive,
            lighting=lighting, color_scale=color_scale,
        )  # fmt: skip
    elapsed = time.perf_counter() - start
    if scenario == "workcell":
        workers = 1  # rendered in this process
    table = Table(title=f"thermokit sim {scenario}", show_header=False)
    table.add_row("output", str(out))
    table.add_row("frames", f"{len(rec)} ({', '.join(rec.camera_ids)})")
    for key in ("seed", "duration_s", "drive", "board", "views_per_camera", "placement",
                "variant", "dark", "lighting", "color_scale"):  # fmt: skip
        if key in rec.metadata:
            table.add_row(key, str(rec.metadata[key]))
    gt = sorted(p.name for p in (Path(out) / "groundtruth").iterdir())
    table.add_row("ground truth", ", ".join(gt))
    table.add_row(
        "time",
        f"{elapsed:.1f} s ({len(rec) / max(elapsed, 1e-9):.1f} camera frames/s, "
        f"{workers} render process{'es' if workers > 1 else ''})",
    )
    console.print(table)


def register(app: typer.Typer) -> None:
    app.command("sim")(sim)
