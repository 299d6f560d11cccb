"""``thermokit map``: RGB-D(+thermal) sequence → mesh with per-vertex temperature, and its tools.

``thermokit map SOURCE -o OUT`` (the same as ``thermokit map build SOURCE -o OUT``) builds the
map; ``map render``, ``map measure`` and ``map view`` work on a written ``mesh.ply``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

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
from typer.core import TyperGroup

from thermokit import InvalidInputError, ThermokitError
from thermokit.mapping import ODOMETRY_METHODS, POSE_METHODS, TRACKING_MODES, describe_skips

if TYPE_CHECKING:
    from thermokit.mapping import Mesh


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


MODES = ("intensity-hue", "highlight", "temperature", "rgb")


class _MapGroup(TyperGroup):
    """``thermokit map SOURCE …`` runs ``build``: the name of a sub-command selects it."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:  # ctx: typer's click Context
        if args and args[0] not in self.commands and args[0] not in ("--help", "-h"):
            args = ["build", *args]
        return super().parse_args(ctx, args)


def _load_mesh(path: Path) -> Mesh:
    from thermokit.mapping import Mesh

    return Mesh.from_ply(path)


def _colours(mesh: Mesh, mode: str, range_c: tuple[float, float] | None) -> tuple[Any, Any]:
    import numpy as np

    from thermokit.mapping._render import (
        intensity_hue,
        palette_colours,
        temperature_range,
        thermal_highlight,
    )

    if mode not in MODES:
        raise InvalidInputError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    temp = mesh.properties.get("temperature")
    rgb = mesh.colours_rgb
    if mode == "rgb":
        if rgb is None:
            raise InvalidInputError(
                "the mesh has no vertex colours: use --mode temperature (or intensity-hue)"
            )
        return rgb, None
    if temp is None or not np.isfinite(temp).any():
        raise InvalidInputError(
            "the mesh has no per-vertex temperature: map with a thermal camera, or use --mode rgb"
        )
    rng = range_c if range_c is not None else temperature_range(temp)
    if not rng[1] > rng[0]:
        raise InvalidInputError(f"--range needs LOW < HIGH, got {rng[0]} {rng[1]}")
    if mode == "temperature":
        return palette_colours(temp, rng), rng
    if mode == "highlight":
        return thermal_highlight(temp, rgb, rng), rng
    return intensity_hue(temp, rgb, rng), rng


def render_command(
    mesh_path: Path = typer.Argument(..., help="A mesh.ply written by `thermokit map`."),
    out: Path = typer.Option(..., "-o", "--out", help="Output PNG."),
    mode: str = typer.Option("intensity-hue", "--mode", help=f"{' | '.join(MODES)}."),
    range_c: tuple[float, float] | None = typer.Option(
        None, "--range", help="Palette limits LOW HIGH, °C (default: 1st–99th percentile)."
    ),
    size: tuple[int, int] = typer.Option((1280, 960), "--size", help="Picture WIDTH HEIGHT."),
    eye: tuple[float, float, float] | None = typer.Option(
        None, "--eye", help="Virtual camera position X Y Z, metres (default: an overview)."
    ),
    target: tuple[float, float, float] | None = typer.Option(
        None, "--target", help="Point the virtual camera looks at (default: the mesh centre)."
    ),
    hfov: float = typer.Option(70.0, "--hfov", help="Horizontal field of view, degrees."),
) -> None:
    """Render a mesh: intensity-hue, thermal highlighting, palette or RGB, with a colour bar."""
    import cv2
    import numpy as np

    from thermokit.mapping._render import (
        look_at,
        overview_pose,
        picture_with_colorbar,
        render_mesh,
    )

    mesh = _load_mesh(mesh_path)
    colours, rng = _colours(mesh, mode, range_c)
    if size[0] < 16 or size[1] < 16:
        raise InvalidInputError(f"--size must be at least 16 16, got {size[0]} {size[1]}")
    if eye is not None:
        centre = mesh.vertices_m.mean(axis=0) if target is None else np.asarray(target)
        pose = look_at(np.asarray(eye), centre)
    elif target is not None:
        raise InvalidInputError("--target needs --eye (where the virtual camera stands)")
    else:
        pose = overview_pose(mesh, np.eye(4))
    picture = render_mesh(mesh, colours, pose, size_wh=size, hfov_deg=hfov)
    if rng is not None:
        picture = picture_with_colorbar(picture, rng, "ironbow")
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR)):
        raise ThermokitError(f"could not write {out}: give a .png path in a writable folder")
    Console().print(f"wrote {out} ({mode}, {picture.shape[1]}x{picture.shape[0]})")


def measure_command(
    mesh_path: Path = typer.Argument(..., help="A mesh.ply written by `thermokit map`."),
    above: float | None = typer.Option(None, "--above", help="Area warmer than this, °C."),
    below: float | None = typer.Option(None, "--below", help="Area colder than this, °C."),
    box: tuple[float, float, float, float, float, float] | None = typer.Option(
        None, "--box", help="Region: axis-aligned box X0 Y0 Z0 X1 Y1 Z1, map metres."
    ),
    sphere: tuple[float, float, float, float] | None = typer.Option(
        None, "--sphere", help="Region: sphere X Y Z RADIUS, map metres."
    ),
    distance: tuple[float, float, float, float, float, float] | None = typer.Option(
        None, "--distance", help="Distance between AX AY AZ and BX BY BZ, map metres."
    ),
    snap: bool = typer.Option(
        True, "--snap/--no-snap", help="Snap --distance points to the nearest vertex."
    ),
    max_snap: float = typer.Option(
        0.05, "--max-snap", help="Farthest a --distance point may be from the model, metres."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Measure a mesh: area above / below a temperature, region statistics, distances."""
    import dataclasses
    import json

    from thermokit.mapping import point_distance, region_mask, region_stats, temperature_area

    mesh = _load_mesh(mesh_path)
    mask = None
    if box is not None or sphere is not None:
        mask = region_mask(mesh, box_m=box, sphere_m=sphere)
    out: dict[str, Any] = {"mesh": str(mesh_path)}
    if "temperature" in mesh.properties:
        out["region"] = dataclasses.asdict(region_stats(mesh, mask))
    if above is not None or below is not None:
        out["area"] = dataclasses.asdict(
            temperature_area(mesh, above_c=above, below_c=below, mask=mask)
        )
    if distance is not None:
        out["distance"] = dataclasses.asdict(
            point_distance(mesh, distance[:3], distance[3:], snap=snap, max_snap_m=max_snap)
        )
    if len(out) == 1:
        raise InvalidInputError(
            "nothing to measure: the mesh has no temperature; give --distance AX AY AZ BX BY BZ"
        )
    console = Console()
    if as_json:
        console.print_json(json.dumps(out))
        return
    table = Table(title=f"thermokit map measure — {mesh_path}")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    if "region" in out:
        r = out["region"]
        where = "whole mesh" if mask is None else "region"
        table.add_row(f"{where}: triangles", str(r["triangles"]))
        table.add_row(
            f"{where}: area (with temperature)", f"{r['area_m2']:.4f} m² ({r['observed_m2']:.4f})"
        )
        table.add_row(f"{where}: mean / median °C", f"{r['mean_c']:.2f} / {r['median_c']:.2f}")
        table.add_row(f"{where}: min / max °C", f"{r['min_c']:.2f} / {r['max_c']:.2f}")
        table.add_row(f"{where}: p5 / p95 °C", f"{r['p05_c']:.2f} / {r['p95_c']:.2f}")
    if "area" in out:
        a = out["area"]
        what = " and ".join(
            x for x in (
                f"above {a['above_c']} °C" if a["above_c"] is not None else "",
                f"below {a['below_c']} °C" if a["below_c"] is not None else "",
            ) if x
        )  # fmt: skip
        table.add_row(f"area {what}", f"{a['area_m2']:.4f} m²")
        table.add_row("area without temperature", f"{a['unobserved_m2']:.4f} m²")
    if "distance" in out:
        d = out["distance"]
        table.add_row("distance", f"{d['distance_m']:.4f} m")
        if snap:
            table.add_row("snapped by", f"{d['snap_m'][0]:.4f} m, {d['snap_m'][1]:.4f} m")
    console.print(table)


def view_command(
    mesh_path: Path = typer.Argument(..., help="A mesh.ply written by `thermokit map`."),
    out: Path = typer.Option(..., "-o", "--out", help="Output HTML page."),
    max_triangles: int = typer.Option(
        200_000, "--max-triangles", help="Decimate the page's copy to this many triangles."
    ),
) -> None:
    """Write the offline 3D viewer page (WebGL; colourings, temperature and distance on click)."""
    from thermokit.apps.mapping import write_viewer

    mesh = _load_mesh(mesh_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_viewer(mesh, out, title=f"thermokit map — {mesh_path}", max_triangles=max_triangles)
    Console().print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    """Add the ``map`` group (``build`` by default, ``render``, ``measure``, ``view``)."""
    group = typer.Typer(
        cls=_MapGroup,
        no_args_is_help=True,
        help="3D thermal mapping: `thermokit map SOURCE -o OUT` builds the map "
        "(= `map build`); render, measure and view work on its mesh.ply.",
    )
    group.command("build")(map_command)
    group.command("render")(render_command)
    group.command("measure")(measure_command)
    group.command("view")(view_command)
    app.add_typer(group, name="map")
