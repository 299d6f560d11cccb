"""``viewer.html``: the temperature mesh in a self-contained, offline WebGL page.

One HTML file, nothing fetched: the mesh (positions, normals, indices), four colourings
(temperature palette, intensity-hue, thermal highlighting, RGB), the per-vertex temperature
and the colour bar are embedded as base64; the script is plain WebGL 2 written here. In the
page: drag to orbit, right-drag (or shift-drag) to pan, wheel to zoom, keys 1–4 or the
buttons switch the colouring; a click reads the temperature of the surface point under the
cursor (a ray cast in the page), a second click measures the distance between the two
points.

Meshes larger than ``max_triangles`` are decimated (Open3D quadric decimation) for the
page only; the PLY keeps every triangle.
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources
from pathlib import Path

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.mapping import Mesh
from thermokit.mapping._render import (
    intensity_hue,
    palette_colours,
    temperature_range,
    thermal_highlight,
)
from thermokit.thermal import palette_lut

#: Triangles the page holds at most (a larger mesh is decimated for the page).
VIEWER_MAX_TRIANGLES = 200_000


def _b64(arr: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(arr).tobytes()).decode("ascii")


def _decimated(mesh: Mesh, max_triangles: int) -> Mesh:
    if len(mesh.triangles) <= max_triangles:
        return mesh
    small = mesh.to_legacy().simplify_quadric_decimation(int(max_triangles))
    verts = np.asarray(small.vertices)
    # per-vertex values of the kept vertices from the nearest original vertex (quadric
    # decimation moves vertices little; averaging would smear a NaN "unobserved" away)
    from scipy.spatial import cKDTree

    _, idx = cKDTree(mesh.vertices_m).query(verts)
    props = {k: np.asarray(v)[idx] for k, v in mesh.properties.items()}
    rgb = mesh.colours_rgb
    return Mesh(
        verts,
        np.asarray(small.triangles),
        colours_rgb=None if rgb is None else rgb[idx],
        normals=None,
        properties=props,
    )


def _normals(mesh: Mesh) -> np.ndarray:
    v = mesh.vertices_m
    tri = mesh.triangles
    n = np.zeros_like(v)
    fn = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    for k in range(3):
        np.add.at(n, tri[:, k], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def viewer_html(
    mesh: Mesh,
    *,
    title: str = "thermokit map",
    palette: str = "ironbow",
    max_triangles: int = VIEWER_MAX_TRIANGLES,
) -> str:
    """The viewer page for ``mesh`` (a ``temperature`` vertex property is used when present).

    Raises
    ------
    InvalidInputError
        The mesh has no triangle, or ``max_triangles`` < 1.
    """
    if max_triangles < 1:
        raise InvalidInputError(f"max_triangles must be >= 1, got {max_triangles}")
    if len(mesh.triangles) == 0:
        raise InvalidInputError("the mesh has no triangle: nothing to show")
    m = _decimated(mesh, max_triangles)
    centre = 0.5 * (m.vertices_m.min(axis=0) + m.vertices_m.max(axis=0))
    radius = float(np.linalg.norm(m.vertices_m - centre, axis=1).max()) or 1.0
    temp = m.properties.get("temperature")
    has_t = temp is not None and bool(np.isfinite(temp).any())
    rgb = m.colours_rgb
    base = rgb if rgb is not None else np.full((len(m), 3), 180, np.uint8)
    colourings: dict[str, np.ndarray] = {}
    rng = (0.0, 1.0)
    if has_t:
        assert temp is not None
        rng = temperature_range(temp)
        colourings["temperature"] = palette_colours(temp, rng, palette)
        colourings["intensity-hue"] = intensity_hue(temp, rgb, rng, palette)
        colourings["highlight"] = thermal_highlight(temp, rgb, rng, palette)
    colourings["rgb"] = base.astype(np.uint8)
    lut = palette_lut(palette)
    data = {
        "title": title,
        "centre": [float(x) for x in centre],
        "radius": radius,
        "n_vertices": len(m),
        "n_triangles": len(m.triangles),
        "decimated_from": len(mesh.triangles) if len(mesh.triangles) != len(m.triangles) else 0,
        "positions": _b64((m.vertices_m - centre).astype(np.float32)),
        "normals": _b64(np.rint(_normals(m) * 127).astype(np.int8)),
        "indices": _b64(m.triangles.astype(np.uint32)),
        "temperature": _b64(
            (temp if has_t else np.full(len(m), np.nan)).astype(np.float32)  # type: ignore[union-attr]
        ),
        "colourings": {k: _b64(v.astype(np.uint8)) for k, v in colourings.items()},
        "range_c": [float(rng[0]), float(rng[1])],
        "has_temperature": has_t,
        "lut": _b64(lut.astype(np.uint8)),
    }
    payload = json.dumps(data).replace("</", "<\\/")
    page = resources.files("thermokit.apps.mapping").joinpath("viewer.html").read_text("utf-8")
    return page.replace("__TITLE__", html.escape(title)).replace("__DATA__", payload)


def write_viewer(mesh: Mesh, path: str | Path, **kwargs: object) -> Path:
    """Write :func:`viewer_html` to ``path``; returns the path."""
    out = Path(path)
    out.write_text(viewer_html(mesh, **kwargs), encoding="utf-8")  # type: ignore[arg-type]
    return out
