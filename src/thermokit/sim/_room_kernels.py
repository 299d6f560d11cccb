"""Compiled per-pixel hit geometry and lighting for the room scenario's depth and colour views.

Inputs follow :mod:`thermokit.sim._kernels`: camera-frame unit rays as three float32 arrays,
the distance to the first hit and the part index per pixel, and per part its kind, shape
parameters, ``local_from_cam`` rotation and the camera centre in the local frame.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from thermokit.camera import PinholeCamera
from thermokit.sim._kernels import KIND, pack_params, trace_grid
from thermokit.sim._objects import PosedPart
from thermokit.sim._render import Renderer
from thermokit.sim._scene import Rect


def pack_parts(
    parts: list[PosedPart], world_from_cam: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(P,) kinds, (P, 6) params, (P, 3, 3) ``local_from_cam``, (P, 3) camera centre (local)."""
    n = len(parts)
    kinds = np.empty(n, np.int32)
    params = np.empty((n, 6))
    rot = np.empty((n, 3, 3))
    origin = np.empty((n, 3))
    for k, part in enumerate(parts):
        r_wl = part.world_from_local[:3, :3]
        kinds[k] = KIND[type(part.shape).__name__]
        params[k] = pack_params(part.shape)
        rot[k] = r_wl.T @ world_from_cam[:3, :3]
        origin[k] = r_wl.T @ (world_from_cam[:3, 3] - part.world_from_local[:3, 3])
    return kinds, params, rot, origin


@numba.njit(cache=True)
def hit_geometry(
    rx, ry, rz, depth, index, kinds, params, rot, origin, p_local, n_local, n_cam, cos_inc
):
    """Per pixel: local hit point, local and camera-frame normal (facing the camera), |cos|.

    Pixels without a hit (index < 0) get zeros.
    """
    n = rx.size
    for i in range(n):
        k = index[i]
        if k < 0:
            for a in range(3):
                p_local[a, i] = 0.0
                n_local[a, i] = 0.0
                n_cam[a, i] = 0.0
            cos_inc[i] = 0.0
            continue
        t = depth[i]
        r = rot[k]
        dx = r[0, 0] * rx[i] + r[0, 1] * ry[i] + r[0, 2] * rz[i]
        dy = r[1, 0] * rx[i] + r[1, 1] * ry[i] + r[1, 2] * rz[i]
        dz = r[2, 0] * rx[i] + r[2, 1] * ry[i] + r[2, 2] * rz[i]
        px = origin[k, 0] + t * dx
        py = origin[k, 1] + t * dy
        pz = origin[k, 2] + t * dz
        kind = kinds[k]
        prm = params[k]
        nx, ny, nz = 0.0, 0.0, 1.0
        if kind == 2:  # box: the nearest of the six faces
            best = math.inf
            for axis in range(3):
                v = px if axis == 0 else (py if axis == 1 else pz)
                for lim in (prm[axis], prm[axis + 3]):
                    if abs(v - lim) < best:
                        best = abs(v - lim)
                        nx = 1.0 if axis == 0 else 0.0
                        ny = 1.0 if axis == 1 else 0.0
                        nz = 1.0 if axis == 2 else 0.0
        elif kind == 3:  # sphere
            nx, ny, nz = px / prm[0], py / prm[0], pz / prm[0]
        elif kind == 4:  # cylinder: side or cap, whichever the point is nearer
            rr = math.sqrt(px * px + py * py)
            if abs(rr - prm[0]) < min(abs(pz - prm[1]), abs(pz - prm[2])) and rr > 0:
                nx, ny, nz = px / rr, py / rr, 0.0
        if nx * dx + ny * dy + nz * dz > 0:
            nx, ny, nz = -nx, -ny, -nz
        p_local[0, i], p_local[1, i], p_local[2, i] = px, py, pz
        n_local[0, i], n_local[1, i], n_local[2, i] = nx, ny, nz
        # camera-frame normal: cam_from_local = rot^T
        n_cam[0, i] = r[0, 0] * nx + r[1, 0] * ny + r[2, 0] * nz
        n_cam[1, i] = r[0, 1] * nx + r[1, 1] * ny + r[2, 1] * nz
        n_cam[2, i] = r[0, 2] * nx + r[1, 2] * ny + r[2, 2] * nz
        cos_inc[i] = abs(nx * dx + ny * dy + nz * dz)


@numba.njit(cache=True)
def point_light_irradiance(rx, ry, rz, depth, index, n_cam, ambient, lights_cam, intensity, out):
    """(3, N) irradiance: ambient + Σ point lights · max(0, cos) / max(r², 0.05)."""
    n = rx.size
    for i in range(n):
        for c in range(3):
            out[c, i] = ambient[c]
        if index[i] < 0:
            continue
        t = depth[i]
        px, py, pz = t * rx[i], t * ry[i], t * rz[i]
        for j in range(lights_cam.shape[0]):
            vx = lights_cam[j, 0] - px
            vy = lights_cam[j, 1] - py
            vz = lights_cam[j, 2] - pz
            d2 = vx * vx + vy * vy + vz * vz
            cos = (n_cam[0, i] * vx + n_cam[1, i] * vy + n_cam[2, i] * vz) / math.sqrt(d2)
            if cos > 0:
                g = cos / max(d2, 0.05)
                for c in range(3):
                    out[c, i] += g * intensity[j, c]


def _clip_near(poly: np.ndarray, z_near: float) -> np.ndarray:
    """Sutherland–Hodgman: the part of the convex polygon (M, 3) with z ≥ ``z_near``."""
    out = []
    m = len(poly)
    for i in range(m):
        a, b = poly[i], poly[(i + 1) % m]
        if a[2] >= z_near:
            out.append(a)
        if (a[2] >= z_near) != (b[2] >= z_near):
            f = (z_near - a[2]) / (b[2] - a[2])
            out.append(a + f * (b - a))
    return np.array(out).reshape(-1, 3)


def _edge_samples(poly: np.ndarray, n: int = 9) -> np.ndarray:
    """Points along every edge of the closed polygon (M, 3) (edges curve under distortion)."""
    f = np.linspace(0.0, 1.0, n, endpoint=False)[:, None]
    nxt = np.roll(poly, -1, axis=0)
    return np.concatenate([a + f * (b - a) for a, b in zip(poly, nxt, strict=True)])


def tight_rects(
    parts: list[PosedPart],
    rot: np.ndarray,
    origin: np.ndarray,
    camera: PinholeCamera,
    sphere_rects: np.ndarray,
) -> np.ndarray:
    """(P, 4) int32 pixel rectangles ``(row0, row1, col0, col1)`` holding each part's image.

    For rectangles (walls, floors, ceilings): the quad clipped to z ≥ 5 cm in the camera
    frame, its edges sampled and projected, the bounding box grown by 2 px — intersected with
    the bounding-sphere rectangle ``sphere_rects`` the renderer computes (both contain the
    part's image, so their intersection does). Other shapes keep the sphere rectangle.
    ``row0 = −1``: out of view.
    """
    w, h = camera.resolution_wh
    rects = sphere_rects.astype(np.int32).copy()
    for k, part in enumerate(parts):
        shape = part.shape
        if rects[k, 0] < 0 or not isinstance(shape, Rect):
            continue
        quad = np.array([[shape.x0, shape.y0, 0.0], [shape.x1, shape.y0, 0.0],
                         [shape.x1, shape.y1, 0.0], [shape.x0, shape.y1, 0.0]])  # fmt: skip
        poly = _clip_near((quad - origin[k]) @ rot[k], 0.05)  # rows: cam_from_local · (p − o)
        if len(poly) < 3:
            rects[k] = (-1, -1, -1, -1)
            continue
        uv, valid = camera.project(_edge_samples(poly), return_valid=True)
        if not np.all(valid):
            continue
        c0, r0 = np.floor(uv.min(axis=0) - 2.0)
        c1, r1 = np.ceil(uv.max(axis=0) + 2.0)
        r0, c0 = max(int(np.clip(r0, 0, h)), rects[k, 0]), max(int(np.clip(c0, 0, w)), rects[k, 2])
        r1 = min(int(np.clip(r1 + 1, 0, h)), rects[k, 1])
        c1 = min(int(np.clip(c1 + 1, 0, w)), rects[k, 3])
        rects[k] = (r0, r1, c0, c1) if (r1 > r0 and c1 > c0) else (-1, -1, -1, -1)
    return rects


def trace_tight(
    renderer: Renderer, parts: list[PosedPart], world_from_cam: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """First hits of the renderer's pixel rays with tighter culling of rectangles.

    Returns ``depth_m`` (H, W) float32 (inf: nothing hit) and ``part_index`` (H, W) int32
    (−1) — the same as :meth:`~thermokit.sim.Renderer.trace`, faster in rooms.
    """
    kinds, params, rot, origin = pack_parts(parts, world_from_cam)
    rects = tight_rects(
        parts, rot, origin, renderer.camera, renderer._pack(parts, world_from_cam).rects
    )
    rays = renderer._rays
    depth = np.full(rays.x.shape, np.inf, np.float32)
    index = np.full(rays.x.shape, -1, np.int32)
    trace_grid(rays.x, rays.y, rays.z, kinds, params, rot, origin, rects, depth, index)
    return depth, index
