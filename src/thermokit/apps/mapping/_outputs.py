"""Files of a mapping run.

``mesh.ply``, ``mesh.glb``, ``render.png``, ``trajectory.txt``, ``summary.json`` and
``report.html`` (matplotlib figures embedded, works offline), ``render_highlight.png`` and the
3D viewer ``viewer.html``.
"""

from __future__ import annotations

import base64
import html
import importlib
import io
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit.apps.mapping._pipeline import MappingResult
from thermokit.apps.mapping._viewer import write_viewer
from thermokit.mapping import write_ply, write_tum_trajectory
from thermokit.mapping._render import (
    intensity_hue,
    overview_pose,
    palette_colours,
    picture_with_colorbar,
    render_mesh,
    temperature_range,
    thermal_highlight,
)

PALETTE = "ironbow"


def summary_dict(result: MappingResult) -> dict[str, Any]:
    """The run's numbers as plain JSON-able values."""
    rec = result.reconstruction
    temps = result.temperatures
    lost: dict[str, int] = {}
    for t in rec.tracks:
        if t.status not in ("ok", "first"):
            lost[t.status] = lost.get(t.status, 0) + 1
    out: dict[str, Any] = {
        "source": str(result.source),
        "layout": result.sequence.layout,
        "frames_listed": len(result.sequence),
        "frames_read": len(rec.tracks),
        "frames_tracked": len(rec.trajectory),
        "frames_skipped_reading": result.sequence.skipped_counts,
        "frames_lost_tracking": lost,
        "lost_spans": [list(s) for s in rec.lost_spans],
        "tracking": rec.config.tracking,
        "odometry_method": rec.config.method,
        "voxel_size_m": rec.config.voxel_size_m,
        "vertices": len(result.mesh),
        "triangles": len(result.mesh.triangles),
        "surface_area_m2": result.mesh.surface_area_m2(),
        "ate": result.ate,
        "ate_aligned": result.ate_aligned,
        "seconds": result.seconds,
        "notes": result.notes,
    }
    if temps is not None and result.thermal is not None:
        t = temps.temperature_c[np.isfinite(temps.temperature_c)]
        out["thermal"] = {
            "camera": result.thermal.camera_id,
            "frames": result.thermal.frames,
            "used": result.thermal.used,
            "skipped": result.thermal.skipped,
            "time_offset_s": result.thermal.time_offset_s,
            "time_offset_source": result.thermal.time_offset_source,
            "dejittered": result.thermal.dejittered,
            "notes": result.thermal.notes,
            "coverage": temps.coverage,
            "rejected_observations": temps.rejected,
            "temperature_c": None
            if len(t) == 0
            else {"min": float(t.min()), "median": float(np.median(t)), "max": float(t.max())},
        }
    return out


def _vertex_colours(result: MappingResult) -> tuple[np.ndarray, tuple[float, float] | None]:
    mesh = result.mesh
    temp = mesh.properties.get("temperature")
    if temp is None or not np.any(np.isfinite(temp)):
        base = (
            mesh.colours_rgb
            if mesh.colours_rgb is not None
            else np.full((len(mesh), 3), 180, np.uint8)
        )
        return base, None
    rng = temperature_range(temp)
    return intensity_hue(temp, mesh.colours_rgb, rng, PALETTE), rng


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def write_outputs(result: MappingResult, out_dir: str | Path) -> dict[str, Path]:
    """Write every output file into ``out_dir``; returns name → path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mesh = result.mesh
    paths: dict[str, Path] = {}
    paths["mesh.ply"] = write_ply(
        out / "mesh.ply",
        mesh.vertices_m,
        mesh.triangles,
        colours_rgb=mesh.colours_rgb,
        normals=mesh.normals,
        properties=mesh.properties,
    )
    colours, rng = _vertex_colours(result)
    glb = mesh.to_legacy()
    o3d: Any = importlib.import_module("open3d")

    glb.vertex_colors = o3d.utility.Vector3dVector(colours.astype(np.float64) / 255.0)
    o3d.io.write_triangle_mesh(
        str(out / "mesh.glb"), glb, write_vertex_normals=True, write_vertex_colors=True
    )
    paths["mesh.glb"] = out / "mesh.glb"
    view = overview_pose(mesh, result.trajectory.world_from_cam[0])
    picture = render_mesh(mesh, colours, view)
    if rng is not None:
        picture = picture_with_colorbar(picture, rng, PALETTE)
    cv2.imwrite(str(out / "render.png"), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
    paths["render.png"] = out / "render.png"
    highlight = None
    temp = mesh.properties.get("temperature")
    if rng is not None and temp is not None:
        hl = thermal_highlight(temp, mesh.colours_rgb, rng, PALETTE)
        highlight = picture_with_colorbar(render_mesh(mesh, hl, view), rng, PALETTE)
        cv2.imwrite(str(out / "render_highlight.png"), cv2.cvtColor(highlight, cv2.COLOR_RGB2BGR))
        paths["render_highlight.png"] = out / "render_highlight.png"
    paths["viewer.html"] = write_viewer(
        mesh, out / "viewer.html", title=f"thermokit map — {result.source}"
    )
    paths["trajectory.txt"] = write_tum_trajectory(out / "trajectory.txt", result.trajectory)
    summary = summary_dict(result)
    (out / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    paths["summary.json"] = out / "summary.json"
    paths["report.html"] = write_report(
        result, summary, picture, out / "report.html", highlight=highlight
    )
    return paths


def write_report(
    result: MappingResult,
    summary: dict[str, Any],
    picture: np.ndarray,
    path: Path,
    *,
    highlight: np.ndarray | None = None,
) -> Path:
    """A small offline HTML page: renderings, trajectory plot, temperature histogram.

    ``highlight`` is the thermal-highlighting rendering (shown next to the intensity-hue one
    when given); the page links ``viewer.html`` (the 3D viewer written next to it).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: list[tuple[str, str]] = []
    fig, ax = plt.subplots(figsize=(5, 4))
    p = result.trajectory.positions_m
    ax.plot(p[:, 0], p[:, 2], "-", lw=1.5, label="tracked")
    ref = result.sequence.reference
    if ref is not None:
        r = ref.relative_to_first().positions_m
        ax.plot(r[:, 0], r[:, 2], "--", lw=1, label="reference")
    for first, last, reason in result.reconstruction.lost_spans:
        ax.plot([], [], " ", label=f"lost {first}–{last}: {reason}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)
    ax.set_title("trajectory (first camera frame, top view)")
    figs.append(("Trajectory", _png(fig)))
    plt.close(fig)
    temp = result.mesh.properties.get("temperature")
    if temp is not None and np.any(np.isfinite(temp)):
        t = temp[np.isfinite(temp)]
        fig, ax = plt.subplots(figsize=(5, 3))
        rng = temperature_range(temp)
        _, edges, patches = ax.hist(t, bins=60)
        centres = 0.5 * (edges[:-1] + edges[1:])
        cols = palette_colours(centres, rng, PALETTE) / 255.0
        for patch, c in zip(list(patches), cols, strict=True):  # type: ignore[arg-type]
            patch.set_facecolor(c)
        ax.set_xlabel("temperature (°C)")
        ax.set_ylabel("vertices")
        cover = 100 * result.temperatures.coverage if result.temperatures else 0.0
        ax.set_title(f"per-vertex temperature ({cover:.0f} % covered)")
        figs.append(("Temperature histogram", _png(fig)))
        plt.close(fig)
    renders = [("intensity-hue", picture)]
    if highlight is not None:
        renders.append(("thermal highlighting", highlight))
    render_html = ""
    for name, img in renders:
        ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        b64 = base64.b64encode(buf.tobytes()).decode("ascii") if ok else ""
        render_html += f"<h3>{html.escape(name)}</h3><img src='data:image/png;base64,{b64}'>"
    rows = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(json.dumps(v))}</td></tr>"
        for k, v in summary.items()
    )
    body = "".join(
        f"<h2>{html.escape(t)}</h2><img src='data:image/png;base64,{b}'>" for t, b in figs
    )
    page = (
        "<!doctype html><html><head><meta charset='utf-8'><title>thermokit map</title>"
        "<style>body{font-family:sans-serif;margin:2em;background:#fafafa}table{border-collapse:"
        "collapse}th,td{border:1px solid #ccc;padding:2px 6px;text-align:left;font-size:12px}"
        "img{max-width:100%}</style></head><body>"
        f"<h1>thermokit map — {html.escape(str(result.source))}</h1>"
        "<p><a href='viewer.html'>Open the 3D viewer</a> (viewer.html next to this page: "
        "orbit, colourings, click for temperature and distance)</p>"
        f"<h2>Renderings</h2>{render_html}{body}"
        f"<h2>Summary</h2><table>{rows}</table></body></html>"
    )
    path.write_text(page, encoding="utf-8")
    return path
