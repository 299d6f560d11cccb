"""Pictures of a temperature mesh: raycast renderer, intensity-hue colouring, GLB colours.

Offscreen OpenGL needs a GPU here, so pictures are made by casting one ray per output pixel
with Open3D's ``RaycastingScene`` and interpolating the hit triangle's vertex values.
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.mapping._mesh import Mesh
from thermokit.mapping._open3d import open3d
from thermokit.thermal import colorbar, palette_lut, with_colorbar


def temperature_range(
    temperature_c: np.ndarray, low_pct: float = 1.0, high_pct: float = 99.0
) -> tuple[float, float]:
    """Percentile range of the finite temperatures (a 1 K span at least)."""
    t = np.asarray(temperature_c, dtype=np.float64)
    t = t[np.isfinite(t)]
    if len(t) == 0:
        return (0.0, 1.0)
    lo, hi = np.percentile(t, [low_pct, high_pct])
    if hi - lo < 1.0:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.5, mid + 0.5
    return float(lo), float(hi)


def palette_colours(
    temperature_c: np.ndarray,
    range_c: tuple[float, float],
    palette: str = "ironbow",
    missing_rgb: tuple[int, int, int] = (128, 128, 128),
) -> np.ndarray:
    """(N, 3) uint8 palette colour per value; NaN gets ``missing_rgb``."""
    t = np.asarray(temperature_c, dtype=np.float64)
    lo, hi = range_c
    if not hi > lo:
        raise InvalidInputError(f"range_c must have hi > lo, got {range_c}")
    lut = palette_lut(palette)
    level = np.clip(np.rint((t - lo) / (hi - lo) * 255.0), 0, 255)
    out = lut[np.nan_to_num(level, nan=0).astype(np.intp)].copy()
    out[~np.isfinite(t)] = missing_rgb
    return out


def intensity_hue(
    temperature_c: np.ndarray,
    rgb: np.ndarray | None,
    range_c: tuple[float, float],
    palette: str = "ironbow",
) -> np.ndarray:
    """Intensity-hue colours.

    Hue from the colour-mapped temperature, full saturation, luminance from the RGB's grey
    level remapped to 0.2–0.8 (0.5 without RGB).

    Parameters
    ----------
    temperature_c : (N,) float °C (NaN: no temperature → the grey level itself)
    rgb : (N, 3) uint8 or None
    range_c : (lo, hi) °C of the palette

    Returns
    -------
    (N, 3) uint8 RGB
    """
    t = np.asarray(temperature_c, dtype=np.float64).reshape(-1)
    pal = palette_colours(t, range_c, palette).reshape(-1, 1, 3)
    hls = cv2.cvtColor(pal, cv2.COLOR_RGB2HLS).astype(np.float64)  # H 0-180, L, S 0-255
    if rgb is None:
        grey = np.full(len(t), 0.5)
    else:
        c = np.asarray(rgb, dtype=np.float64).reshape(-1, 3) / 255.0
        grey = 0.299 * c[:, 0] + 0.587 * c[:, 1] + 0.114 * c[:, 2]
    hls[:, 0, 1] = np.rint((0.2 + 0.6 * grey) * 255.0)
    hls[:, 0, 2] = 255.0
    out = cv2.cvtColor(hls.astype(np.uint8), cv2.COLOR_HLS2RGB).reshape(-1, 3)
    if rgb is not None:
        missing = ~np.isfinite(t)
        g = np.rint(grey[missing] * 255).astype(np.uint8)
        out[missing] = np.stack([g, g, g], axis=1)
    return out


def thermal_highlight(
    temperature_c: np.ndarray,
    rgb: np.ndarray | None,
    range_c: tuple[float, float],
    palette: str = "ironbow",
    *,
    low_z: float = 1.5,
    high_z: float = 3.0,
) -> np.ndarray:
    """Thermal highlighting: the RGB look for ordinary temperatures, thermal colour for extremes.

    Each vertex's deviation from the scene's typical temperature, in robust standard
    deviations ``z = |t − median| / (1.4826 · MAD)`` (MAD at least 0.25 K), sets a weight
    ``w`` that rises smoothly (smoothstep) from 0 at ``low_z`` to 1 at ``high_z``; the colour
    is ``(1 − w) · RGB + w · palette(t)``. Walls at room temperature keep their appearance,
    a radiator, a hot pipe or a cold window bridge stand out in the palette's colours.
    Vertices without temperature keep their RGB (grey 128 without RGB).

    Parameters
    ----------
    temperature_c : (N,) float °C (NaN: none)
    rgb : (N, 3) uint8 or None
    range_c : (lo, hi) °C of the palette
    low_z, high_z : where the blend starts and where it is pure palette, 0 ≤ low_z < high_z
    """
    if not 0 <= low_z < high_z:
        raise InvalidInputError(f"need 0 <= low_z < high_z, got {low_z} and {high_z}")
    t = np.asarray(temperature_c, dtype=np.float64).reshape(-1)
    base = (
        np.full((len(t), 3), 128.0)
        if rgb is None
        else np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    )
    if len(base) != len(t):
        raise InvalidInputError(f"rgb has {len(base)} rows for {len(t)} temperatures")
    finite = np.isfinite(t)
    w = np.zeros(len(t))
    if finite.any():
        med = float(np.median(t[finite]))
        mad = max(1.4826 * float(np.median(np.abs(t[finite] - med))), 0.25)
        x = np.clip((np.abs(t[finite] - med) / mad - low_z) / (high_z - low_z), 0.0, 1.0)
        w[finite] = x * x * (3.0 - 2.0 * x)
    pal = palette_colours(t, range_c, palette).astype(np.float64)
    out = (1.0 - w[:, None]) * base + w[:, None] * pal
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def look_at(eye_m: np.ndarray, target_m: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """``world_from_cam`` of an OpenCV camera at ``eye_m`` looking at ``target_m``."""
    eye = np.asarray(eye_m, dtype=np.float64)
    z = np.asarray(target_m, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    up_v = (
        np.array([0.0, -1.0, 0.0]) if up is None else np.asarray(up, dtype=np.float64)
    )  # world up
    x = np.cross(z, up_v)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    out = np.eye(4)
    out[:3, :3] = np.stack([x, y, z], axis=1)
    out[:3, 3] = eye
    return out


def render_mesh(
    mesh: Mesh,
    vertex_rgb: np.ndarray,
    world_from_cam: np.ndarray,
    *,
    size_wh: tuple[int, int] = (960, 720),
    hfov_deg: float = 70.0,
    background_rgb: tuple[int, int, int] = (24, 24, 24),
) -> np.ndarray:
    """Raycast a picture of the mesh coloured per vertex.

    Barycentric interpolation of the vertex colours, simple Lambert shading from the viewing
    direction.

    Parameters
    ----------
    mesh : Mesh
    vertex_rgb : (N, 3) uint8 colour per vertex
    world_from_cam : (4, 4) pose of the virtual OpenCV camera
    size_wh : picture size
    hfov_deg : horizontal field of view

    Returns
    -------
    (H, W, 3) uint8 RGB
    """
    o3d = open3d()

    w, h = size_wh
    if len(mesh.triangles) == 0:
        raise InvalidInputError("the mesh has no triangles to render")
    f = 0.5 * w / np.tan(np.radians(hfov_deg) / 2)
    rows, cols = np.mgrid[0:h, 0:w]
    dirs = np.stack(
        [(cols - (w - 1) / 2) / f, (rows - (h - 1) / 2) / f, np.ones_like(cols, dtype=np.float64)],
        -1,
    ).reshape(-1, 3)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs_w = dirs @ world_from_cam[:3, :3].T
    rays = np.empty((len(dirs), 6), dtype=np.float32)
    rays[:, :3] = world_from_cam[:3, 3]
    rays[:, 3:] = dirs_w
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices_m.astype(np.float32)),
        o3d.core.Tensor(mesh.triangles.astype(np.uint32)),
    )
    hit = scene.cast_rays(o3d.core.Tensor(rays))
    ok = np.isfinite(hit["t_hit"].numpy())
    prim = hit["primitive_ids"].numpy()[ok].astype(np.int64)
    uv = hit["primitive_uvs"].numpy()[ok].astype(np.float64)
    nrm = hit["primitive_normals"].numpy()[ok].astype(np.float64)
    tri = mesh.triangles[prim]
    col = np.asarray(vertex_rgb, dtype=np.float64)
    w3 = np.stack([1 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
    c = (col[tri] * w3[:, :, None]).sum(axis=1)
    shade = 0.55 + 0.45 * np.abs(np.einsum("ij,ij->i", nrm, dirs_w[ok])) / np.maximum(
        np.linalg.norm(nrm, axis=1), 1e-9
    )
    img = np.empty((h * w, 3), dtype=np.uint8)
    img[:] = background_rgb
    img[ok] = np.clip(c * shade[:, None], 0, 255).astype(np.uint8)
    return img.reshape(h, w, 3)


def overview_pose(mesh: Mesh, first_world_from_cam: np.ndarray) -> np.ndarray:
    """A viewpoint that shows the whole map.

    Behind and above the first camera, looking at the mesh's centre.
    """
    centre = np.median(mesh.vertices_m, axis=0)
    cam_pos = first_world_from_cam[:3, 3]
    back = -first_world_from_cam[:3, 2]
    up = -first_world_from_cam[:3, 1]
    extent = float(np.percentile(np.linalg.norm(mesh.vertices_m - centre, axis=1), 90))
    eye = cam_pos + back * 0.5 * extent + up * 0.5 * extent
    return look_at(eye, centre, up=up)


def picture_with_colorbar(
    image: np.ndarray, range_c: tuple[float, float], palette: str = "ironbow"
) -> np.ndarray:
    """The picture with a labelled °C colour bar on its right."""
    return with_colorbar(image, colorbar(palette, range_c, height_px=image.shape[0]))
