"""Compiled (numba) loops of the projection pipeline (see :mod:`._projection`).

Lenses are passed as ``(kind, coefficients (8,), max_radius, fx, fy, cx, cy)``: kind 0 = no
distortion, 1 = OpenCV radial–tangential with up to 8 coefficients (k1 k2 p1 p2 k3 k4 k5
k6), 2 = Kannala–Brandt fisheye (k1 … k4); ``max_radius`` is the undistorted normalised
radius of the model's one-to-one region (the camera model's own bound). The numpy
formulation of the same steps is :class:`thermokit.sar.SarProjection` with
``backend="numpy"`` (it calls the camera models); the tests compare both.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _project(
    x: float, y: float, z: float, kind: int, c: np.ndarray, max_r: float, fx: float,
    fy: float, cx: float, cy: float,
) -> tuple[float, float, bool]:  # fmt: skip
    """Pixel ``(u, v)`` of a camera-frame point and whether the lens model maps it."""
    if not z > 0.0:
        return 0.0, 0.0, False
    iz = 1.0 / z
    xn = x * iz
    yn = y * iz
    r2 = xn * xn + yn * yn
    if r2 > max_r * max_r:
        return 0.0, 0.0, False
    if kind == 1:
        g = 1.0 + r2 * (c[0] + r2 * (c[1] + r2 * c[4]))
        if c[5] != 0.0 or c[6] != 0.0 or c[7] != 0.0:  # the rational model's denominator
            g /= 1.0 + r2 * (c[5] + r2 * (c[6] + r2 * c[7]))
        xy2 = 2.0 * xn * yn
        xd = xn * g + c[2] * xy2 + c[3] * (r2 + 2.0 * xn * xn)
        yd = yn * g + c[2] * (r2 + 2.0 * yn * yn) + c[3] * xy2
    elif kind == 2:
        r = math.sqrt(r2)
        if r > 1e-12:
            th = math.atan(r)
            t2 = th * th
            s = th * (1.0 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3])))) / r
        else:
            s = 1.0
        xd = xn * s
        yd = yn * s
    else:
        xd = xn
        yd = yn
    return fx * xd + cx, fy * yd + cy, True


@numba.njit(cache=True, nogil=True)
def cloud(
    depth: np.ndarray, xy: np.ndarray, min_z: float, max_z: float, pts: np.ndarray,
    valid: np.ndarray,
) -> int:  # fmt: skip
    """Depth image (H, W) metres → points (H, W, 3) float32; returns the hole count."""
    h, w = depth.shape
    holes = 0
    for r in range(h):
        for col in range(w):
            z = depth[r, col]
            if z >= min_z and z <= max_z:  # NaN, 0 and inf fail
                pts[r, col, 0] = z * xy[r, col, 0]
                pts[r, col, 1] = z * xy[r, col, 1]
                pts[r, col, 2] = z
                valid[r, col] = True
            else:
                pts[r, col, 0] = np.nan
                pts[r, col, 1] = np.nan
                pts[r, col, 2] = np.nan
                valid[r, col] = False
                holes += 1
    return holes


@numba.njit(cache=True, nogil=True)
def thermal_lookup(
    pts: np.ndarray, valid: np.ndarray, rot: np.ndarray, tr: np.ndarray, kind: int,
    coef: np.ndarray, max_r: float, fx: float, fy: float, cx: float, cy: float,
    image: np.ndarray, zbuf: np.ndarray, occl_abs: float, occl_rel: float, temp: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """Temperature (H, W) float32 of every point seen by the thermal camera (NaN otherwise).

    Pass 1 fills the thermal-view z-buffer ``zbuf`` (h, w) with the nearest point per
    thermal pixel; pass 2 samples the image bilinearly at the points that are no farther
    than ``zbuf · (1 + occl_rel) + occl_abs`` at their pixel. Returns (outside, occluded).
    """
    h, w = valid.shape
    th, tw = image.shape
    zbuf[:, :] = np.inf
    uu = np.empty((h, w), np.float32)
    vv = np.empty((h, w), np.float32)
    zz = np.empty((h, w), np.float32)
    outside = 0
    for r in range(h):
        for col in range(w):
            zz[r, col] = np.nan
            if not valid[r, col]:
                continue
            x, y, z = pts[r, col, 0], pts[r, col, 1], pts[r, col, 2]
            xt = rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z + tr[0]
            yt = rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z + tr[1]
            zt = rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z + tr[2]
            u, v, ok = _project(xt, yt, zt, kind, coef, max_r, fx, fy, cx, cy)
            if not ok or u < -0.5 or v < -0.5 or u > tw - 0.5 or v > th - 0.5:
                outside += 1
                continue
            uu[r, col] = u
            vv[r, col] = v
            zz[r, col] = zt
            iu = min(int(u + 0.5), tw - 1)
            iv = min(int(v + 0.5), th - 1)
            if zt < zbuf[iv, iu]:
                zbuf[iv, iu] = zt
    occluded = 0
    for r in range(h):
        for col in range(w):
            zt = zz[r, col]
            if zt != zt:  # NaN: no point or outside the image
                temp[r, col] = np.nan
                continue
            u, v = uu[r, col], vv[r, col]
            iu = min(int(u + 0.5), tw - 1)
            iv = min(int(v + 0.5), th - 1)
            if zt > zbuf[iv, iu] * (1.0 + occl_rel) + occl_abs:
                temp[r, col] = np.nan
                occluded += 1
                continue
            uc = min(max(u, 0.0), tw - 1.0)
            vc = min(max(v, 0.0), th - 1.0)
            u0 = min(int(uc), tw - 2) if tw > 1 else 0
            v0 = min(int(vc), th - 2) if th > 1 else 0
            fu = uc - u0
            fv = vc - v0
            u1 = min(u0 + 1, tw - 1)
            v1 = min(v0 + 1, th - 1)
            temp[r, col] = ((1 - fu) * (1 - fv) * image[v0, u0] + fu * (1 - fv) * image[v0, u1]
                            + (1 - fu) * fv * image[v1, u0] + fu * fv * image[v1, u1])  # fmt: skip
    return outside, occluded


@numba.njit(cache=True, nogil=True, inline="always")
def _edge(ua: float, va: float, ub: float, vb: float) -> tuple[float, float, float]:
    """Coefficients ``(a, b, c)`` of ``e(u, v) = a·u + b·v + c``, the signed area of (A, B, p)."""
    return va - vb, ub - ua, ua * vb - ub * va


@numba.njit(cache=True, nogil=True)
def _triangle(q: np.ndarray, ra: int, ca: int, rb: int, cb: int, rc: int, cc: int,
              max_px: int, zbuf: np.ndarray, tbuf: np.ndarray) -> int:  # fmt: skip
    """Rasterise one triangle (vertices ``q[r, c] = (u, v, z, temperature)``) with a z-test.

    Row by row, the span of pixel centres inside all three edges is solved for directly
    (no per-pixel inside test). Returns 1 when the triangle was skipped as larger than
    ``max_px`` pixels, else 0.
    """
    hp, wp = zbuf.shape
    u0, v0, z0, t0 = q[ra, ca, 0], q[ra, ca, 1], q[ra, ca, 2], q[ra, ca, 3]
    u1, v1, z1, t1 = q[rb, cb, 0], q[rb, cb, 1], q[rb, cb, 2], q[rb, cb, 3]
    u2, v2, z2, t2 = q[rc, cc, 0], q[rc, cc, 1], q[rc, cc, 2], q[rc, cc, 3]
    area = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
    if abs(area) < 1e-12:
        return 0
    x0 = max(math.ceil(min(u0, u1, u2)), 0)
    x1 = min(math.floor(max(u0, u1, u2)), wp - 1)
    y0 = max(math.ceil(min(v0, v1, v2)), 0)
    y1 = min(math.floor(max(v0, v1, v2)), hp - 1)
    if x1 < x0 or y1 < y0:
        return 0
    if (x1 - x0 + 1) * (y1 - y0 + 1) > max_px:
        return 1
    inv = 1.0 / area
    a0, b0, c0 = _edge(u1, v1, u2, v2)
    a1, b1, c1 = _edge(u2, v2, u0, v0)
    a0, b0, c0, a1, b1, c1 = a0 * inv, b0 * inv, c0 * inv, a1 * inv, b1 * inv, c1 * inv
    a2, b2, c2 = -a0 - a1, -b0 - b1, 1.0 - c0 - c1  # the weights sum to one
    m0, m1, m2 = t0 == t0, t1 == t1, t2 == t2  # which vertices have a temperature
    all_t = m0 and m1 and m2
    eps = 1e-9
    # reciprocals once per triangle: the row spans below need no division
    i0 = 1.0 / a0 if a0 != 0.0 else 0.0
    i1 = 1.0 / a1 if a1 != 0.0 else 0.0
    i2 = 1.0 / a2 if a2 != 0.0 else 0.0
    for py in range(y0, y1 + 1):
        lo = float(x0)
        hi = float(x1)
        e0 = b0 * py + c0
        e1 = b1 * py + c1
        e2 = b2 * py + c2
        if a0 > 0.0:
            lo = max(lo, (-eps - e0) * i0)
        elif a0 < 0.0:
            hi = min(hi, (-eps - e0) * i0)
        elif e0 < -eps:
            continue
        if a1 > 0.0:
            lo = max(lo, (-eps - e1) * i1)
        elif a1 < 0.0:
            hi = min(hi, (-eps - e1) * i1)
        elif e1 < -eps:
            continue
        if a2 > 0.0:
            lo = max(lo, (-eps - e2) * i2)
        elif a2 < 0.0:
            hi = min(hi, (-eps - e2) * i2)
        elif e2 < -eps:
            continue
        for px in range(math.ceil(lo), math.floor(hi) + 1):
            w0 = a0 * px + b0 * py + c0
            w1 = a1 * px + b1 * py + c1
            w2 = 1.0 - w0 - w1
            z = w0 * z0 + w1 * z1 + w2 * z2
            if z < zbuf[py, px]:
                zbuf[py, px] = z
                if all_t:
                    tbuf[py, px] = w0 * t0 + w1 * t1 + w2 * t2
                else:  # the vertices that have a temperature, renormalised
                    ws = (w0 if m0 else 0.0) + (w1 if m1 else 0.0) + (w2 if m2 else 0.0)
                    if ws > 1e-6:
                        tbuf[py, px] = ((w0 * t0 if m0 else 0.0) + (w1 * t1 if m1 else 0.0)
                                        + (w2 * t2 if m2 else 0.0)) / ws  # fmt: skip
                    else:
                        tbuf[py, px] = np.nan
    return 0


@numba.njit(cache=True, nogil=True)
def _to_projector(
    pts: np.ndarray, valid: np.ndarray, temp: np.ndarray, rot: np.ndarray, tr: np.ndarray,
    kind: int, coef: np.ndarray, max_r: float, fx: float, fy: float, cx: float, cy: float,
    q: np.ndarray, ok: np.ndarray,
) -> None:  # fmt: skip
    """Each valid point in projector pixels, written into ``q`` and ``ok``.

    ``q[r, c] = (u, v, z, temperature)`` in ``q``'s own dtype; ``ok`` False where the point
    is invalid or cannot be projected.
    """
    h, w = valid.shape
    ok[:, :] = False
    for r in range(h):
        for col in range(w):
            if not valid[r, col]:
                continue
            x, y, z = pts[r, col, 0], pts[r, col, 1], pts[r, col, 2]
            xq = rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z + tr[0]
            yq = rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z + tr[1]
            zq = rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z + tr[2]
            u, v, good = _project(xq, yq, zq, kind, coef, max_r, fx, fy, cx, cy)
            if good:
                q[r, col, 0] = u
                q[r, col, 1] = v
                q[r, col, 2] = zq
                q[r, col, 3] = temp[r, col]
                ok[r, col] = True


@numba.njit(cache=True, nogil=True)
def rasterise(
    pts: np.ndarray, valid: np.ndarray, temp: np.ndarray, rot: np.ndarray, tr: np.ndarray,
    kind: int, coef: np.ndarray, max_r: float, fx: float, fy: float, cx: float, cy: float,
    disc_rel: float, max_px: int, zbuf: np.ndarray, tbuf: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """Mesh the organised cloud (two triangles per 2 × 2 block) into the projector image.

    A triangle is dropped where its depth-camera z range exceeds ``disc_rel`` × its nearest
    z (a depth discontinuity, not a surface). Per projector pixel the nearest surface wins
    (``zbuf`` = projector-frame z, ``tbuf`` = its temperature, NaN = none). Returns
    (triangles drawn, triangles skipped as larger than ``max_px`` pixels).
    """
    h, w = valid.shape
    zbuf[:, :] = np.inf
    tbuf[:, :] = np.nan
    q = np.empty((h, w, 4), np.float64)  # projector u, v, z and the temperature
    ok = np.empty((h, w), np.bool_)
    _to_projector(pts, valid, temp, rot, tr, kind, coef, max_r, fx, fy, cx, cy, q, ok)
    drawn = 0
    big = 0
    for r in range(h - 1):
        for col in range(w - 1):
            for tri in range(2):  # (a, b, c) and (b, d, c) of the block a b / c d
                if tri == 0:
                    ra, ca, rb, cb = r, col, r, col + 1
                else:
                    ra, ca, rb, cb = r, col + 1, r + 1, col + 1
                rc, cc = r + 1, col
                if not (ok[ra, ca] and ok[rb, cb] and ok[rc, cc]):
                    continue
                za, zb, zc = pts[ra, ca, 2], pts[rb, cb, 2], pts[rc, cc, 2]
                lo = min(za, zb, zc)
                if max(za, zb, zc) - lo > disc_rel * lo:
                    continue
                drawn += 1
                big += _triangle(q, ra, ca, rb, cb, rc, cc, max_px, zbuf, tbuf)
    return drawn - big, big


@numba.njit(cache=True, nogil=True)
def splat_squares(
    pts: np.ndarray, valid: np.ndarray, temp: np.ndarray, rot: np.ndarray, tr: np.ndarray,
    kind: int, coef: np.ndarray, max_r: float, fx: float, fy: float, cx: float, cy: float,
    disc_rel: float, max_px: int, zbuf: np.ndarray, tbuf: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """Splat every point as an axis-aligned rectangle into the projector image (z-tested).

    The rectangle's half sizes are half the sum of the largest projector steps to the
    continuous neighbours along the depth image's rows and along its columns: then every
    point of a quad of the depth grid lies within them of its nearest corner, so a
    continuous surface leaves no holes. The pixel gets the point's own temperature (no
    interpolation: faster than :func:`rasterise`, blockier). Returns (points drawn, points
    skipped as larger than ``max_px``).
    """
    h, w = valid.shape
    hp, wp = zbuf.shape
    zbuf[:, :] = np.inf
    tbuf[:, :] = np.nan
    q = np.empty((h, w, 4), np.float32)  # the square extents are taken at float32 precision
    ok = np.empty((h, w), np.bool_)
    _to_projector(pts, valid, temp, rot, tr, kind, coef, max_r, fx, fy, cx, cy, q, ok)
    drawn = 0
    big = 0
    for r in range(h):
        for col in range(w):
            if not ok[r, col]:
                continue
            u = q[r, col, 0]
            v = q[r, col, 1]
            z0 = pts[r, col, 2]
            lim = disc_rel * z0
            au = 0.0
            av = 0.0
            bu = 0.0
            bv = 0.0
            n = 0
            for k in range(4):
                rr = r + (0, 0, 1, -1)[k]
                cc = col + (1, -1, 0, 0)[k]
                if rr < 0 or rr >= h or cc < 0 or cc >= w or not ok[rr, cc]:
                    continue
                if abs(pts[rr, cc, 2] - z0) > lim:
                    continue
                n += 1
                du = abs(q[rr, cc, 0] - u)
                dv = abs(q[rr, cc, 1] - v)
                if k < 2:
                    au = max(au, du)
                    av = max(av, dv)
                else:
                    bu = max(bu, du)
                    bv = max(bv, dv)
            if n == 0:  # an isolated point: no surface around it
                continue
            hu = 0.5 * (au + bu)
            hv = 0.5 * (av + bv)
            x0 = max(math.ceil(u - hu), 0)
            x1 = min(math.floor(u + hu), wp - 1)
            y0 = max(math.ceil(v - hv), 0)
            y1 = min(math.floor(v + hv), hp - 1)
            if x1 < x0 or y1 < y0:
                continue
            if (x1 - x0 + 1) * (y1 - y0 + 1) > max_px:
                big += 1
                continue
            drawn += 1
            zq = q[r, col, 2]
            t = temp[r, col]
            for py in range(y0, y1 + 1):
                for px in range(x0, x1 + 1):
                    if zq < zbuf[py, px]:
                        zbuf[py, px] = zq
                        tbuf[py, px] = t
    return drawn, big


@numba.njit(cache=True, nogil=True)
def colourise(
    tbuf: np.ndarray, zbuf: np.ndarray, low_c: float, high_c: float, lut: np.ndarray,
    rgb: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """RGB (H, W, 3) of the projector temperatures; returns (no point, no temperature) counts."""
    hp, wp = tbuf.shape
    n = lut.shape[0]
    scale = (n - 1) / (high_c - low_c)
    blank = 0
    no_temp = 0
    for py in range(hp):
        for px in range(wp):
            t = tbuf[py, px]
            if t == t:
                s = (t - low_c) * scale
                k = 0 if s < 0 else (n - 1 if s > n - 1 else int(s + 0.5))
                rgb[py, px, 0] = lut[k, 0]
                rgb[py, px, 1] = lut[k, 1]
                rgb[py, px, 2] = lut[k, 2]
            else:
                rgb[py, px, 0] = 0
                rgb[py, px, 1] = 0
                rgb[py, px, 2] = 0
                if zbuf[py, px] == np.inf:
                    blank += 1
                else:
                    no_temp += 1
    return blank, no_temp
