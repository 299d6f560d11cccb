"""``thermokit register``: ``vehicle_from_rig`` from the hood marker (or measured points)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from scipy.spatial.transform import Rotation

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.calib import (
    HoodMarker,
    Registration,
    camera_pixel_rays,
    register_ground_points,
    register_marker,
)
from thermokit.camera import load_rig
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.io import Recording
from thermokit.vehicle import DEFAULT_HOOD_MARKER, DEFAULT_VEHICLE


def _marker_from_options(
    metadata: dict[str, Any],
    size_m: float | None,
    height_m: float | None,
    offset_m: float | None,
    vehicle_length_m: float | None,
    marker_id: int | None,
    dictionary: str | None,
) -> HoodMarker:
    """Options win; missing ones come from ``recording.yaml``'s ``hood_marker``."""
    described = metadata.get("hood_marker") or {}
    size = size_m if size_m is not None else described.get("size_m")
    height = height_m if height_m is not None else described.get("height_m")
    if size is None or height is None:
        raise InvalidInputError(
            "the recording does not describe its hood marker: pass --marker SIZE_M, "
            "--marker-height H_M and --marker-offset X_M"
        )
    mid = marker_id if marker_id is not None else described.get("id", DEFAULT_HOOD_MARKER.marker_id)
    dic = dictionary or described.get("dictionary", DEFAULT_HOOD_MARKER.dictionary)
    length = vehicle_length_m or metadata.get("car_length_m") or DEFAULT_VEHICLE.length_m
    if offset_m is not None:
        return HoodMarker.from_front_offset(
            float(size), float(height), offset_m, float(length) / 2, dictionary=dic,
            marker_id=int(mid),
        )  # fmt: skip
    centre = described.get("centre_vehicle_m")
    if centre is None:
        raise InvalidInputError(
            "where is the marker? pass --marker-offset X_M (distance from the vehicle's front "
            "to the marker's centre)"
        )
    cx, cy = (float(v) for v in list(centre)[:2])
    return HoodMarker(float(size), (cx, cy, float(height)), dictionary=dic, marker_id=int(mid))


def _ground_points(rig: Any, path: Path) -> Registration:
    """CSV ``camera_id,u_px,v_px,x_m,y_m,z_m`` (one measured point per row)."""
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ThermokitIOError(f"cannot read {path}: {exc}") from exc
    need = {"camera_id", "u_px", "v_px", "x_m", "y_m", "z_m"}
    if not rows or not need <= set(rows[0]):
        raise ThermokitIOError(f"{path} needs the columns {', '.join(sorted(need))}")
    origins, dirs, pts = [], [], []
    for row in rows:
        o, d = camera_pixel_rays(rig, row["camera_id"])(
            np.array([[float(row["u_px"]), float(row["v_px"])]])
        )
        origins.append(o[0])
        dirs.append(d[0])
        pts.append([float(row["x_m"]), float(row["y_m"]), float(row["z_m"])])
    return register_ground_points(np.array(pts), np.array(origins), np.array(dirs))


def register(app: typer.Typer) -> None:
    @app.command("register")
    def register_cmd(
        recording: Annotated[Path, typer.Argument(help="Recording folder (recording.yaml).")],
        rig_path: Annotated[Path, typer.Option("--rig", help="Rig calibration file (YAML).")],
        output: Annotated[
            Path, typer.Option("-o", "--output", help="Registration file to write (YAML).")
        ],
        marker_size_m: Annotated[
            float | None, typer.Option("--marker", help="Marker side (black border), m.")
        ] = None,
        marker_height_m: Annotated[
            float | None, typer.Option("--marker-height", help="Marker height above ground, m.")
        ] = None,
        marker_offset_m: Annotated[
            float | None,
            typer.Option("--marker-offset", help="Vehicle front → marker centre, m."),
        ] = None,
        vehicle_length_m: Annotated[
            float | None, typer.Option("--vehicle-length", help="Vehicle length, m.")
        ] = None,
        marker_id: Annotated[int | None, typer.Option("--marker-id")] = None,
        dictionary: Annotated[str | None, typer.Option("--dictionary")] = None,
        camera: Annotated[
            str | None, typer.Option("--camera", help="Camera facing the marker.")
        ] = None,
        ground_points: Annotated[
            Path | None,
            typer.Option(
                "--ground-points",
                help="CSV camera_id,u_px,v_px,x_m,y_m,z_m of ≥ 4 measured points (instead of "
                "the marker).",
            ),
        ] = None,
        max_views: Annotated[int, typer.Option("--max-views", help="Frame sets used.")] = 20,
    ) -> None:
        """Register the rig on the vehicle and write ``vehicle_from_rig``."""
        console = Console()
        rig = load_rig(rig_path, what="--rig")
        rec = Recording.open(recording)
        if ground_points is not None:
            reg = _ground_points(rig, ground_points)
        else:
            marker = _marker_from_options(
                rec.metadata, marker_size_m, marker_height_m, marker_offset_m,
                vehicle_length_m, marker_id, dictionary,
            )  # fmt: skip
            views: list[dict[str, np.ndarray | None]] = []
            for frame_set in rec.frame_sets(0.02):
                if len(views) >= max_views:
                    break
                views.append(
                    {c: (None if f is None or f.nuc else f.celsius())
                     for c, f in frame_set.frames.items()}
                )  # fmt: skip
            reg = register_marker(rig, views, marker, camera_id=camera)
        reg.save(output)
        t = reg.vehicle_from_rig[:3, 3]
        rpy = np.rad2deg(Rotation.from_matrix(reg.vehicle_from_rig[:3, :3]).as_euler("xyz"))
        console.print(
            f"vehicle_from_rig: t = ({t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f}) m, roll/pitch/yaw = "
            f"({rpy[0]:.3f}, {rpy[1]:.3f}, {rpy[2]:.3f})°; {reg.method}, {reg.n_views} view(s), "
            f"{reg.n_rays} rays, RMS {np.rad2deg(reg.rms_residual_rad) * 3600:.1f}″ → {output}"
        )
        truth = rec.groundtruth.registration
        if truth is not None:
            err = invert_transform(truth) @ reg.vehicle_from_rig
            console.print(
                f"vs ground truth: {1000 * np.linalg.norm(err[:3, 3]):.1f} mm, "
                f"{np.rad2deg(rotation_angle_rad(err)):.3f}°"
            )
