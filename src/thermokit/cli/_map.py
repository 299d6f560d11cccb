"""``thermokit map SOURCE -o OUT``: RGB-D(+thermal) sequence → mesh with per-vertex temperature."""

from __future__ import annotations

from pathlib import Path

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

from thermokit.mapping import ODOMETRY_METHODS, POSE_METHODS, TRACKING_MODES, describe_skips


def map_command(
    source: Path = typer.Argument(
        ...,
        help="A thermokit recording, a TUM RGB-D folder, a "
        "frame-XXXXXX folder or a Redwood depth/ + color/ folder.",
    ),
    out: Path = typer.Option(..., "-o", "--out", help="Output folder."),
    tracking: str = typer.Option(
        "frame-to-frame", "--tracking", help=f"{' | '.join(TRACKING_MODES)}."
    ),
    method: str = typer.Option(
        "hybrid", "--method", help=f"Odometry: {' | '.join(ODOMETRY_METHODS)}."
    ),
    voxel_size: float = typer.Option(0.01, "--voxel-size", help="TSDF voxel size, metres."),
    depth_max: float = typer.Option(4.0, "--depth-max", help="Largest depth used, metres."),
    min_fitness: float = typer.Option(
        0.3, "--min-fitness", help="Odometry fitness below which a frame is lost."
    ),
    max_triangles: int = typer.Option(
        300_000, "--max-triangles", help="Decimate to this many triangles (0: keep all)."
    ),
    weight_threshold: float = typer.Option(
        3.0, "--weight-threshold", help="TSDF weight a voxel needs to be meshed."
    ),
    intrinsics: Path | None = typer.Option(
        None, "--intrinsics", help="Depth intrinsics (Open3D JSON, thermokit YAML, 3×3 text)."
    ),
    depth_scale: float | None = typer.Option(
        None, "--depth-scale", help="Depth PNG units per metre."
    ),
    frame_rate: float = typer.Option(
        30.0, "--frame-rate", help="Frame rate of layouts without timestamps."
    ),
    depth_camera: str = typer.Option(
        "depth", "--depth-camera", help="Depth camera id of a recording."
    ),
    colour_camera: str = typer.Option(
        "rgb", "--colour-camera", help="Colour camera id of a recording ('' = none)."
    ),
    thermal_camera: str = typer.Option(
        "thermal", "--thermal-camera", help="Thermal camera id of a recording ('' = none)."
    ),
    thermal_intrinsics: Path | None = typer.Option(
        None, "--thermal-intrinsics", help="Thermal calibration YAML."
    ),
    thermal_extrinsics: Path | None = typer.Option(
        None, "--thermal-extrinsics", help="depth_from_thermal transform YAML."
    ),
    time_offset: float | None = typer.Option(
        None, "--time-offset", help="Seconds added to thermal timestamps to reach the depth clock."
    ),
    time_calibration: Path | None = typer.Option(
        None, "--time-calibration", help="YAML with the thermal clock offset."
    ),
    pose_method: str = typer.Option(
        "spline", "--pose-method", help=f"Thermal poses: {' | '.join(POSE_METHODS)}."
    ),
    max_incidence: float = typer.Option(
        30.0, "--max-incidence", help="Ignore rays hitting more obliquely, degrees (90 = no limit)."
    ),
    keep_nuc: bool = typer.Option(False, "--keep-nuc", help="Use NUC frames too (ablation only)."),
    ray_stride: int = typer.Option(2, "--ray-stride", help="Cast one ray every N thermal pixels."),
) -> None:
    """Track an RGB-D sequence, fuse a TSDF mesh and give every vertex a temperature."""
    from thermokit.apps.mapping import MappingOptions, run_mapping, summary_dict, write_outputs
    from thermokit.mapping import ReconstructionConfig

    console = Console()
    options = MappingOptions(
        reconstruction=ReconstructionConfig(
            voxel_size_m=voxel_size,
            depth_max_m=depth_max,
            tracking=tracking,
            method=method,
            min_fitness=min_fitness,
        ),
        max_triangles=max_triangles or None,
        weight_threshold=weight_threshold,
        intrinsics=intrinsics,
        depth_scale=depth_scale,
        frame_rate=frame_rate,
        depth_camera=depth_camera,
        colour_camera=colour_camera or None,
        thermal_camera=thermal_camera or None,
        thermal_intrinsics=thermal_intrinsics,
        depth_from_thermal=thermal_extrinsics,
        time_offset_s=time_offset,
        time_calibration=time_calibration,
        pose_method=pose_method,
        max_incidence_deg=None if max_incidence >= 90 else max_incidence,
        skip_nuc=not keep_nuc,
        ray_stride=ray_stride,
    )
    columns = (
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=console, transient=False) as bars:
        tasks: dict[str, TaskID] = {}

        def progress(stage: str, done: int, total: int | None) -> None:
            if stage not in tasks:
                tasks[stage] = bars.add_task(stage, total=total)
            bars.update(tasks[stage], completed=done, total=total)

        result = run_mapping(source, options, progress=progress)
        paths = write_outputs(result, out)
    s = summary_dict(result)
    table = Table(title=f"thermokit map — {source}")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_row("layout", s["layout"])
    table.add_row("frames tracked / read", f"{s['frames_tracked']} / {s['frames_read']}")
    table.add_row("skipped while reading", describe_skips(result.sequence.skipped))
    lost = ", ".join(f"{n} {r}" for r, n in s["frames_lost_tracking"].items()) or "none"
    table.add_row("lost in tracking", lost)
    for first, last, reason in s["lost_spans"]:
        table.add_row("  lost span", f"frames {first}–{last} ({reason})")
    if s["ate"] is not None:
        table.add_row(
            "ATE RMSE vs reference",
            f"{100 * s['ate']['rmse_m']:.2f} cm "
            f"(aligned {100 * s['ate_aligned']['rmse_m']:.2f} cm)",
        )
    table.add_row("vertices / triangles", f"{s['vertices']} / {s['triangles']}")
    th = s.get("thermal")
    if th is not None:
        skipped = ", ".join(f"{n} {r}" for r, n in th["skipped"].items()) or "none"
        table.add_row("thermal frames used / total", f"{th['used']} / {th['frames']}")
        table.add_row("thermal frames skipped", skipped)
        table.add_row(
            "time offset",
            f"{1e3 * th['time_offset_s']:.2f} ms ({th['time_offset_source']})"
            + ("" if th["dejittered"] else ", not de-jittered"),
        )
        table.add_row("temperature coverage", f"{100 * th['coverage']:.1f} % of vertices")
    for note in result.notes:
        table.add_row("note", note)
    console.print(table)
    console.print(f"wrote {', '.join(sorted(paths))} to {out}")


def register(app: typer.Typer) -> None:
    """Add ``map`` to the application."""
    app.command("map")(map_command)
