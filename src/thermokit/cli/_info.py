"""``thermokit info FILE``: a readable summary of a calibration, rig or transform file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from thermokit.camera import CylindricalCamera, PinholeCamera, Rig, load, load_transform
from thermokit.geometry import quaternion_from_transform


def _camera_rows(cam: PinholeCamera | CylindricalCamera) -> list[tuple[str, str]]:
    w, h = cam.resolution_wh
    if isinstance(cam, CylindricalCamera):
        return [
            ("model", "cylindrical panorama"),
            ("resolution", f"{w} × {h} px"),
            ("focal", f"{cam.focal_px:.3f} px per unit height"),
            ("horizon row", f"{cam.cy:.2f}"),
            ("column 0 azimuth", f"{np.rad2deg(cam.azimuth_origin_rad):.2f}°"),
        ]
    hfov, vfov = cam.fov_deg()
    coeffs = cam.distortion.coefficients
    return [
        ("model", f"pinhole + {cam.distortion.kind} ({len(coeffs)} coefficients)"),
        ("resolution", f"{w} × {h} px"),
        ("focal", f"fx {cam.fx:.3f} px, fy {cam.fy:.3f} px"),
        ("principal point", f"({cam.cx:.3f}, {cam.cy:.3f}) px"),
        ("field of view", f"{hfov:.2f}° × {vfov:.2f}°"),
        ("distortion", ", ".join(f"{c:+.6g}" for c in coeffs) or "none"),
    ]


def info(file: Path = typer.Argument(..., help="calibration, rig or transform YAML")) -> None:
    """Summarise a calibration file: model, focal, FOV, distortion; for rigs the layout."""
    console = Console()
    text = file.read_text(errors="replace") if file.is_file() else ""
    if "kind: transform" in text:
        name = next(
            line.split(":", 1)[1].strip()
            for line in text.splitlines()
            if line.startswith("transform:")
        )
        mat = load_transform(file, name)
        q, t = quaternion_from_transform(mat)
        console.print(f"[bold]{file}[/]: transform [cyan]{name}[/]")
        console.print(
            f"translation {np.round(t, 4).tolist()} m, quaternion xyzw {np.round(q, 6).tolist()}"
        )
        return
    obj = load(file)
    if isinstance(obj, Rig):
        table = Table(title=f"{file}: rig of {len(obj)} cameras")
        for col in ("camera", "model", "resolution", "fov", "heading", "position (m)"):
            table.add_column(col)
        yaws = obj.heading_deg()
        for name in obj.names:
            rows = dict(_camera_rows(obj[name]))
            table.add_row(
                name,
                rows["model"],
                rows["resolution"],
                rows.get("field of view", "360°"),
                f"{yaws[name]:.2f}°",
                str(np.round(obj.rig_from_cam[name][:3, 3], 4).tolist()),
            )
        console.print(table)
        return
    table = Table(title=str(file), show_header=False)
    table.add_column("", style="bold")
    table.add_column("")
    for key, value in _camera_rows(obj):
        table.add_row(key, value)
    console.print(table)


def register(app: typer.Typer) -> None:
    app.command("info")(info)
