"""``thermokit sim SCENARIO --out DIR``: write a simulated recording with ground truth."""

from __future__ import annotations

import os
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn
from rich.table import Table

from thermokit.sim import (
    MULTI_KIND_SCENARIOS,
    ROOM_VARIANTS,
    SCENARIOS,
    simulate,
    simulate_workcell,
)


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
        "in (0, 1] (default 0.25 = 768x512: 30 s ~ 0.7 GB; tests use 0.125)",
    ),
    projector_poses: int = typer.Option(
        8,
        help="workcell only: chessboard poses of the projector-calibration session written to "
        "OUT/projector_calibration (Gray code per pose; 0 = none)",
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

        render_s: dict[str, float] = {}

        def on_frame(frame: object) -> None:  # parking: per-camera render seconds
            seconds = getattr(getattr(frame, "render", None), "seconds", None)
            if seconds:
                render_s["frames"] = render_s.get("frames", 0.0) + 1.0
                for key, value in seconds.items():
                    render_s[key] = render_s.get(key, 0.0) + value

        others = (board, views, placement, variant, drive, lighting, color_scale)
        if scenario == "workcell" and others == (None,) * 7 and not dark:
            rec = simulate_workcell(out, seed=seed, duration_s=duration, overwrite=overwrite,
                                    progress=progress, projector_poses=projector_poses)  # fmt: skip
        else:
            rec = simulate(
                scenario, out, seed=seed, duration_s=duration, board=board, views=views,
                placement=placement, overwrite=overwrite, progress=progress,
                workers=workers, variant=variant, dark=dark, drive=drive,
                lighting=lighting, color_scale=color_scale,
                on_frame=on_frame if scenario == "parking" else None,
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
    session = Path(out) / "projector_calibration"
    if scenario == "workcell" and session.is_dir():
        table.add_row("projector calibration", f"{session} ({projector_poses} board poses)")
    table.add_row(
        "time",
        f"{elapsed:.1f} s ({len(rec) / max(elapsed, 1e-9):.1f} camera frames/s, "
        f"{workers} render process{'es' if workers > 1 else ''})",
    )
    if render_s:  # parking: what each camera costs one render process per frame
        n = max(render_s.pop("frames"), 1.0)
        table.add_row("render per frame", ", ".join(
            f"{cid} {s / n * 1000:.0f} ms ({n / s if s > 0 else 0:.1f} frames/s)"
            for cid, s in render_s.items()))  # fmt: skip
    console.print(table)


def register(app: typer.Typer) -> None:
    app.command("sim")(sim)
