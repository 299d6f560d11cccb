"""Compiled (numba) ray–primitive intersection loops of the renderer.

Parts are packed as parallel arrays: ``kinds`` (P,) int32 (see :data:`KIND`), ``params``
(P, 6) float64 shape parameters, ``rot`` (P, 3, 3) float64 ``local_from_cam`` rotations,
``origin`` (P, 3) float64 camera centre in each local frame, ``rects`` (P, 4) int32 pixel
rectangles ``(row0, row1, col0, col1)`` (row0 < 0: culled). Distances are float32 metres
along unit camera-frame rays; ``inf`` = no hit. The same formulas in numpy live in
:mod:`thermokit.sim._scene` (the benchmark baseline; the tests compare both).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from thermokit.sim._scene import Box, Cylinder, Rect, Shape, Sphere

#: Shape kind codes.
KIND = {"Plane": 0, "Rect": 1, "Box": 2, "Sphere": 3, "Cylinder": 4}


@numba.njit(cache=True, inline="always")
def _hit_plane(prm, ox, oy, oz, dx, dy, dz):
    if dz == 0.0:
        return math.inf
    t = -oz / dz
    return t if t > 0.0 else math.inf


@numba.njit(cache=True, inline="always")
def _hit_rect(prm, ox, oy, oz, dx, dy, dz):
    if dz == 0.0:
        return math.inf
    t = -oz / dz
    if t <= 0.0:
        return math.inf
    x = ox + t * dx
    y = oy + t * dy
    if x >= prm[0] and x <= prm[2] and y >= prm[1] and y <= prm[3]:
        return t
    return math.inf


@numba.njit(cache=True, inline="always")
def _slab(o, d, lo, hi, t_near, t_far):
    if d == 0.0:
        if o < lo or o > hi:
            return math.inf, -math.inf
        return t_near, t_far
    t1 = (lo - o) / d
    t2 = (hi - o) / d
    if t1 > t2:
        t1, t2 = t2, t1
    return max(t_near, t1), min(t_far, t2)


@numba.njit(cache=True, inline="always")
def _hit_box(prm, ox, oy, oz, dx, dy, dz):
    t_near, t_far = _slab(ox, dx, prm[0], prm[3], -math.inf, math.inf)
    t_near, t_far = _slab(oy, dy, prm[1], prm[4], t_near, t_far)
    t_near, t_far = _slab(oz, dz, prm[2], prm[5], t_near, t_far)
    if t_far < t_near:
        return math.inf
    t = t_near if t_near > 0.0 else t_far
    return t if t > 0.0 else math.inf


@numba.njit(cache=True, inline="always")
def _hit_sphere(prm, ox, oy, oz, dx, dy, dz):
    b = ox * dx + oy * dy + oz * dz
    c = ox * ox + oy * oy + oz * oz - prm[0] * prm[0]
    disc = b * b - c
    if disc < 0.0:
        return math.inf
    root = math.sqrt(disc)
    t = -b - root if c > 0.0 else -b + root
    return t if t > 0.0 else math.inf


@numba.njit(cache=True, inline="always")
def _hit_cylinder(prm, ox, oy, oz, dx, dy, dz):
    r2 = prm[0] * prm[0]
    best = math.inf
    a = dx * dx + dy * dy
    c = ox * ox + oy * oy - r2
    if a > 0.0:
        b = ox * dx + oy * dy
        disc = b * b - a * c
        if disc >= 0.0:
            root = math.sqrt(disc)
            t = (-b - root) / a if c > 0.0 else (-b + root) / a
            if t > 0.0:
                z = oz + t * dz
                if z >= prm[1] and z <= prm[2]:
                    best = t
    if dz != 0.0:
        for zc in (prm[1], prm[2]):
            t = (zc - oz) / dz
            if t > 0.0 and t < best:
                x = ox + t * dx
                y = oy + t * dy
                if x * x + y * y <= r2:
                    best = t
    return best


def _grid_loop(hit):
    """A compiled z-buffer loop over a pixel rectangle for one shape kind."""

    @numba.njit(cache=True)
    def loop(rx, ry, rz, r0, r1, c0, c1, prm, m, ox, oy, oz, p, depth, index):
        for i in range(r0, r1):
            for j in range(c0, c1):
                x, y, z = rx[i, j], ry[i, j], rz[i, j]
                dx = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z
                dy = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z
                dz = m[2, 0] * x + m[2, 1] * y + m[2, 2] * z
                t = hit(prm, ox, oy, oz, dx, dy, dz)
                if t < depth[i, j]:
                    depth[i, j] = t
                    index[i, j] = p

    return loop


_LOOP_PLANE = _grid_loop(_hit_plane)
_LOOP_RECT = _grid_loop(_hit_rect)
_LOOP_BOX = _grid_loop(_hit_box)
_LOOP_SPHERE = _grid_loop(_hit_sphere)
_LOOP_CYLINDER = _grid_loop(_hit_cylinder)


@numba.njit(cache=True)
def trace_grid(rx, ry, rz, kinds, params, rot, origin, rects, depth, index):
    """Z-buffer every part against the camera-frame ray grid (H, W) inside its rectangle."""
    for p in range(kinds.shape[0]):
        r0, r1, c0, c1 = rects[p, 0], rects[p, 1], rects[p, 2], rects[p, 3]
        if r0 < 0:
            continue
        args = (params[p], rot[p], origin[p, 0], origin[p, 1], origin[p, 2], p, depth, index)
        kind = kinds[p]
        if kind == 0:
            _LOOP_PLANE(rx, ry, rz, r0, r1, c0, c1, *args)
        elif kind == 1:
            _LOOP_RECT(rx, ry, rz, r0, r1, c0, c1, *args)
        elif kind == 2:
            _LOOP_BOX(rx, ry, rz, r0, r1, c0, c1, *args)
        elif kind == 3:
            _LOOP_SPHERE(rx, ry, rz, r0, r1, c0, c1, *args)
        else:
            _LOOP_CYLINDER(rx, ry, rz, r0, r1, c0, c1, *args)


def _list_loop(hit):
    """A compiled z-buffer loop over rays ``lo … hi`` of a list for one shape kind."""

    @numba.njit(cache=True)
    def loop(rays, cols, lo, hi, c0, c1, prm, m, ox, oy, oz, p, depth, index):
        for n in range(lo, hi):
            c = cols[n]
            if c >= 0 and (c < c0 or c >= c1):
                continue
            x, y, z = rays[n, 0], rays[n, 1], rays[n, 2]
            dx = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z
            dy = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z
            dz = m[2, 0] * x + m[2, 1] * y + m[2, 2] * z
            t = hit(prm, ox, oy, oz, dx, dy, dz)
            if t < depth[n]:
                depth[n] = t
                index[n] = p

    return loop


_LIST_PLANE = _list_loop(_hit_plane)
_LIST_RECT = _list_loop(_hit_rect)
_LIST_BOX = _list_loop(_hit_box)
_LIST_SPHERE = _list_loop(_hit_sphere)
_LIST_CYLINDER = _list_loop(_hit_cylinder)


@numba.njit(cache=True)
def trace_list(rays, rows, cols, kinds, params, rot, origin, rects, depth, index):
    """Z-buffer every part against a list of camera-frame rays (N, 3).

    A ray is tested against a part when its parent pixel ``(rows, cols)`` lies inside the
    part's rectangle. ``rows`` must be sorted ascending; ``cols < 0`` disables the culling for
    that ray.
    """
    for p in range(kinds.shape[0]):
        if rects[p, 0] < 0:
            continue
        lo = np.searchsorted(rows, rects[p, 0], side="left")
        hi = np.searchsorted(rows, rects[p, 1] - 1, side="right")
        if hi <= lo:
            continue
        args = (params[p], rot[p], origin[p, 0], origin[p, 1], origin[p, 2], p, depth, index)
        c0, c1 = rects[p, 2], rects[p, 3]
        kind = kinds[p]
        if kind == 0:
            _LIST_PLANE(rays, cols, lo, hi, c0, c1, *args)
        elif kind == 1:
            _LIST_RECT(rays, cols, lo, hi, c0, c1, *args)
        elif kind == 2:
            _LIST_BOX(rays, cols, lo, hi, c0, c1, *args)
        elif kind == 3:
            _LIST_SPHERE(rays, cols, lo, hi, c0, c1, *args)
        else:
            _LIST_CYLINDER(rays, cols, lo, hi, c0, c1, *args)


@numba.njit(cache=True)
def edge_mask(index, temp, threshold, out):
    """Pixels whose part index or temperature differs from a 4-neighbour (both sides)."""
    h, w = index.shape
    for i in range(h):
        for j in range(w):
            if j + 1 < w and (
                index[i, j] != index[i, j + 1] or abs(temp[i, j] - temp[i, j + 1]) > threshold
            ):
                out[i, j] = True
                out[i, j + 1] = True
            if i + 1 < h and (
                index[i, j] != index[i + 1, j] or abs(temp[i, j] - temp[i + 1, j]) > threshold
            ):
                out[i, j] = True
                out[i + 1, j] = True


def pack_params(shape: Shape) -> np.ndarray:
    """(6,) float64 parameters of a shape for :func:`_hit` (a Plane has none)."""
    prm = np.zeros(6)
    if isinstance(shape, Rect):
        prm[:4] = (shape.x0, shape.y0, shape.x1, shape.y1)
    elif isinstance(shape, Box):
        prm[:3], prm[3:] = shape.lo, shape.hi
    elif isinstance(shape, Sphere):
        prm[0] = shape.radius
    elif isinstance(shape, Cylinder):
        prm[:3] = (shape.radius, shape.z0, shape.z1)
    return prm


@numba.njit(cache=True)
def subpixel_rays(xy_ext, rows, cols, offsets, out):
    """Unit camera-frame rays through the sub-pixel points of pixels ``(rows, cols)``.

    ``xy_ext`` (H + 2, W + 2, 2) float64: undistorted normalised coordinates on the pixel
    grid extended by one pixel; ``offsets`` (n², 2) sub-pixel offsets (u, v) in (−½, ½);
    ``out`` (M · n², 3) float32. Bilinear interpolation between the four pixel centres
    around each sub-pixel point (the same formula, term order and float64 arithmetic as
    the numpy reference path, so both give the same float32 rays).
    """
    n2 = offsets.shape[0]
    for m in range(rows.shape[0]):
        r = rows[m] + 1
        c = cols[m] + 1
        for s in range(n2):
            ou, ov = offsets[s, 0], offsets[s, 1]
            su = 1 if ou > 0 else (-1 if ou < 0 else 0)
            sv = 1 if ov > 0 else (-1 if ov < 0 else 0)
            fu, fv = abs(ou), abs(ov)
            w00 = (1 - fu) * (1 - fv)
            w01 = fu * (1 - fv)
            w10 = (1 - fu) * fv
            w11 = fu * fv
            x = (w00 * xy_ext[r, c, 0] + w01 * xy_ext[r, c + su, 0]
                 + w10 * xy_ext[r + sv, c, 0] + w11 * xy_ext[r + sv, c + su, 0])  # fmt: skip
            y = (w00 * xy_ext[r, c, 1] + w01 * xy_ext[r, c + su, 1]
                 + w10 * xy_ext[r + sv, c, 1] + w11 * xy_ext[r + sv, c + su, 1])  # fmt: skip
            norm = math.sqrt(x * x + y * y + 1.0)
            k = m * n2 + s
            out[k, 0] = x / norm
            out[k, 1] = y / norm
            out[k, 2] = 1.0 / norm


@numba.njit(cache=True)
def add_subpixel_response(rows, cols, values, base, resp, reach, out):
    """Scatter the edge pixels' sub-pixel corrections through the pixel response.

    For edge pixel ``m`` at ``(rows[m], cols[m])`` with sub-pixel values ``values[m]``
    (n, n) indexed [v, u] and per-pixel value ``base[m]``, output pixel
    ``(rows[m] + a − reach, cols[m] + b − reach)`` gains
    ``Σ_ij resp[a, i] · (values[m, i, j] − base[m]) · resp[b, j]``; ``out`` (H, W) float64.
    """
    h, w = out.shape
    na, n = resp.shape
    tmp = np.empty((na, n))
    for m in range(rows.shape[0]):
        b0 = float(base[m])
        for a in range(na):
            for j in range(n):
                acc = 0.0
                for i in range(n):
                    acc += resp[a, i] * (float(values[m, i, j]) - b0)
                tmp[a, j] = acc
        for a in range(na):
            r = rows[m] + a - reach
            if r < 0 or r >= h:
                continue
            for b in range(na):
                c = cols[m] + b - reach
                if c < 0 or c >= w:
                    continue
                acc = 0.0
                for j in range(n):
                    acc += tmp[a, j] * resp[b, j]
                out[r, c] += acc


@numba.njit(cache=True, inline="always")
def _hit(kind, prm, ox, oy, oz, dx, dy, dz):
    if kind == 0:
        return _hit_plane(prm, ox, oy, oz, dx, dy, dz)
    if kind == 1:
        return _hit_rect(prm, ox, oy, oz, dx, dy, dz)
    if kind == 2:
        return _hit_box(prm, ox, oy, oz, dx, dy, dz)
    if kind == 3:
        return _hit_sphere(prm, ox, oy, oz, dx, dy, dz)
    return _hit_cylinder(prm, ox, oy, oz, dx, dy, dz)


@numba.njit(cache=True)
def trace_pixel_rays(rays, n_per_pixel, rows, cols, row_start, kinds, params, rot, origin,
                     rects, depth, index):  # fmt: skip
    """Z-buffer every part against ``n_per_pixel`` rays per listed pixel (sub-pixel rays).

    Pixels ``(rows, cols)`` are in row-major order (as ``np.nonzero`` gives them) and
    ``row_start`` (H + 1,) indexes the first listed pixel of each row; rays ``m · n … m · n +
    n − 1`` belong to pixel ``m``. A part is tested against exactly the rays whose pixel lies
    inside its rectangle — the same (ray, part) pairs, in the same part order, as
    :func:`trace_list`, found by row and column search instead of a scan of the row band.
    """
    for p in range(kinds.shape[0]):
        r0, r1, c0, c1 = rects[p, 0], rects[p, 1], rects[p, 2], rects[p, 3]
        if r0 < 0:
            continue
        kind = kinds[p]
        prm = params[p]
        m = rot[p]
        ox, oy, oz = origin[p, 0], origin[p, 1], origin[p, 2]
        for r in range(r0, r1):
            lo, hi = row_start[r], row_start[r + 1]
            if hi <= lo:
                continue
            q = lo + np.searchsorted(cols[lo:hi], c0)
            while q < hi and cols[q] < c1:
                for n in range(q * n_per_pixel, (q + 1) * n_per_pixel):
                    x, y, z = rays[n, 0], rays[n, 1], rays[n, 2]
                    dx = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z
                    dy = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z
                    dz = m[2, 0] * x + m[2, 1] * y + m[2, 2] * z
                    t = _hit(kind, prm, ox, oy, oz, dx, dy, dz)
                    if t < depth[n]:
                        depth[n] = t
                        index[n] = p
                q += 1


@numba.njit(cache=True)
def group_by_part(index, n_parts, order, bounds):
    """Counting sort of rays by part index (−1 = sky first): a stable ``argsort``.

    ``order`` (N,) receives ray numbers grouped by part; rays of part ``p`` are
    ``order[bounds[p + 1] : bounds[p + 2]]``, the sky's ``order[bounds[0] : bounds[1]]``.
    """
    counts = np.zeros(n_parts + 2, np.int64)
    for n in range(index.shape[0]):
        counts[index[n] + 2] += 1
    for p in range(1, n_parts + 2):
        counts[p] += counts[p - 1]
    bounds[:] = counts
    fill = counts.copy()
    for n in range(index.shape[0]):
        g = index[n] + 1
        order[fill[g]] = n
        fill[g] += 1


@numba.njit(cache=True)
def local_hits(x, y, z, depth, index, order, lo, hi, rot32, origin32, out):
    """Hit points in the hit part's local frame for rays ``order[lo:hi]``, float32.

    ``out`` (3, hi − lo): ``origin + t · (rot @ d)`` in float32 with the same operation
    order as the numpy shading path.
    """
    for k in range(lo, hi):
        n = order[k]
        p = index[n]
        m = rot32[p]
        dx, dy, dz = x[n], y[n], z[n]
        t = depth[n]
        lx = m[0, 0] * dx + m[0, 1] * dy + m[0, 2] * dz
        ly = m[1, 0] * dx + m[1, 1] * dy + m[1, 2] * dz
        lz = m[2, 0] * dx + m[2, 1] * dy + m[2, 2] * dz
        out[0, k - lo] = origin32[p, 0] + t * lx
        out[1, k - lo] = origin32[p, 1] + t * ly
        out[2, k - lo] = origin32[p, 2] + t * lz
