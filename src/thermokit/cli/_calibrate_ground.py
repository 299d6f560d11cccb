"""``thermokit calibrate ground``: per-plane homographies from a survey (issue #19)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from thermokit._errors import InvalidInputError


def ground(
    survey: Annotated[
        Path, typer.Argument(help="survey folder (recording + points.csv + planes.yaml) or image")
    ],
    output: Annotated[Path, typer.Option("-o", "--output", help="ground.yaml to write")],
    camera: Annotated[
        list[str] | None,
        typer.Option("--camera", help="camera id(s) to calibrate (default: all in planes.yaml)"),
    ] = None,
    points: Annotated[
        Path | None, typer.Option("--points", help="points.csv (default: SURVEY/points.csv)")
    ] = None,
    planes: Annotated[
        Path | None, typer.Option("--planes", help="planes.yaml (default: SURVEY/planes.yaml)")
    ] = None,
    calibration_dir: Annotated[
        Path | None,
        typer.Option("--calibration-dir", help="folder of CAMERA.yaml intrinsics + distortion"),
    ] = None,
    kind: Annotated[
        str | None, typer.Option("--kind", help="a single image's kind: thermal, hdr or color")
    ] = None,
    range_m: Annotated[
        tuple[float, float],
        typer.Option("--range", help="nearest and farthest target distance, metres"),
    ] = (4.0, 80.0),
    min_contrast: Annotated[
        float | None,
        typer.Option("--min-contrast", help="K (thermal) or log ratio (visible); default 4 / 0.25"),
    ] = None,
    dark: Annotated[bool, typer.Option("--dark", help="targets darker than the ground")] = False,
    bucket_height: Annotated[
        float, typer.Option("--bucket-height", help="bucket height, metres")
    ] = 0.3,
    bucket_diameter: Annotated[
        float, typer.Option("--bucket-diameter", help="bucket diameter, metres")
    ] = 0.3,
    mark_size: Annotated[float, typer.Option("--mark-size", help="mark diameter, metres")] = 0.3,
    ransac_threshold: Annotated[
        float, typer.Option("--ransac-threshold", help="inlier gate, pixels")
    ] = 2.0,
    skip_bad_planes: Annotated[
        bool, typer.Option("--skip-bad-planes", help="leave out planes that cannot be calibrated")
    ] = False,
) -> None:
    """Ground-plane calibration: find buckets / marks, match the survey, fit each plane."""
    from thermokit.calib import TargetModel, calibrate_ground, read_planes

    console = Console()
    if survey.is_file() and not camera:
        raise InvalidInputError("a single survey image needs --camera NAME (its id in planes.yaml)")
    if camera:
        cams = list(camera)
    else:
        folder = survey if survey.is_dir() else survey.parent
        cams = list(read_planes(planes or folder / "planes.yaml"))
    sizes = {"--bucket-height": bucket_height, "--bucket-diameter": bucket_diameter,
             "--mark-size": mark_size, "--ransac-threshold": ransac_threshold}  # fmt: skip
    for name, v in sizes.items():
        if not v > 0:
            raise InvalidInputError(f"{name} must be > 0, got {v}")
    if not 0 < range_m[0] < range_m[1]:
        raise InvalidInputError(f"--range needs 0 < nearest < farthest metres, got {range_m}")
    gc = calibrate_ground(
        survey, cams, points=points, planes=planes, calibration_dir=calibration_dir, kind=kind,
        targets=TargetModel(bucket_diameter / 2, bucket_height, mark_size), range_m=range_m,
        polarity="dark" if dark else "bright", min_contrast=min_contrast,
        ransac_threshold_px=ransac_threshold, skip_bad_planes=skip_bad_planes,
        picture_stem=output.with_suffix(""),
    )  # fmt: skip
    gc.save(output)
    table = Table("camera", "plane", "points used", "RMS (m)", "LOO median (m)")
    for cid in gc.cameras:
        for name in gc.planes(cid):
            p = gc.plane(cid, name)
            table.add_row(cid, name, str(p.points_used), f"{p.rms_m:.3f}", f"{p.loo_median_m:.3f}")
    console.print(table)
    for cid in gc.cameras:
        for pid, why in gc.camera(cid).missing:
            console.print(f"[yellow]{cid}: {pid} not used:[/] {why}", highlight=False)
    pics = ", ".join(str(p) for p in gc.pictures.values())
    console.print(f"wrote {output}" + (f" and {pics}" if pics else ""))


def register(app: typer.Typer) -> None:
    """Add ``thermokit calibrate ground`` to the ``calibrate`` group."""
    from thermokit.cli._calibrate import calibrate_app

    calibrate_app.command("ground")(ground)
