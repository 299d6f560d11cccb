"""Natural lines for thermal ↔ depth extrinsics.

3D plane intersections in a depth image, 2D warm/cold borders in a thermal image.
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera


def _fit_plane(pts: np.ndarray) -> np.ndarray:
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    n = vt[-1]
    return np.concatenate([n, [-float(n @ c)]])


def ransac_planes(
    points: np.ndarray,
    *,
    threshold_m: float = 0.01,
    min_fraction: float = 0.03,
    max_planes: int = 8,
    iterations: int = 300,
    refit_band: float = 1.5,
    rng: np.random.Generator | int | None = 0,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Sequential RANSAC planes: ``[(plane (4,) n·x + d = 0, inlier indices), …]``.

    Each plane is refitted (SVD, 3 rounds) to the points within ``refit_band × threshold_m``
    of it — quantised depth (disparity steps of ~z² / (f·b) / subpixel) lets the narrow
    RANSAC band prefer planes along the steps; on the simulated Kinect depth this cut the
    spread of one room edge seen from several frames from ≈ 9 mm to ≈ 2 mm. Planes with
    fewer than ``min_fraction`` of the points end the search.
    """
    gen = np.random.default_rng(rng)
    left = np.arange(len(points))
    out: list[tuple[np.ndarray, np.ndarray]] = []
    min_count = max(int(min_fraction * len(points)), 30)
    while len(out) < max_planes and len(left) >= min_count:
        p = points[left]
        best_count, best = 0, None
        for _ in range(iterations):
            a, b, c = p[gen.choice(len(p), 3, replace=False)]
            n = np.cross(b - a, c - a)
            nn = np.linalg.norm(n)
            if nn < 1e-9:
                continue
            n /= nn
            count = int(np.sum(np.abs((p - a) @ n) < threshold_m))
            if count > best_count:
                best_count, best = count, np.concatenate([n, [-float(n @ a)]])
        if best is None or best_count < min_count:
            break
        inl = np.abs(p @ best[:3] + best[3]) < threshold_m
        plane = _fit_plane(p[inl])
        # Refit in a wider band: quantised depth (stairs of ~z² / (f·b) / subpixel) lets a
        # narrow band prefer planes along the stairs; the wide band sees the whole surface.
        for _ in range(3):
            wide = np.abs(p @ plane[:3] + plane[3]) < refit_band * threshold_m
            plane = _fit_plane(p[wide])
        inl = np.abs(p @ plane[:3] + plane[3]) < threshold_m
        out.append((plane, left[inl]))
        left = left[~inl]
    return out


def depth_lines(
    depth_m: np.ndarray,
    camera: PinholeCamera,
    *,
    stride: int = 2,
    threshold_m: float = 0.01,
    min_angle_deg: float = 30.0,
    band_m: float = 0.05,
    min_length_m: float = 0.3,
    rng: np.random.Generator | int | None = 0,
) -> np.ndarray:
    """3D line segments where two planes of a depth image meet (room edges, furniture).

    Parameters
    ----------
    depth_m : (H, W) float, metres along z; NaN / 0 / inf = no data.
    camera : the depth camera (its distortion is honoured when back-projecting).
    stride : use every ``stride``-th pixel in both directions.
    threshold_m : RANSAC plane inlier distance (≈ 3 × the depth noise).
    min_angle_deg : planes meeting at a smaller angle give no line.
    band_m : a plane's points within this distance of the intersection line support it; the
        segment is where both planes have support (so the edge is really there).
    min_length_m : shorter segments are dropped.

    Returns
    -------
    (N, 2, 3) float64, metres, depth-camera frame — segment end points.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    if d.shape != (camera.height, camera.width):
        raise InvalidInputError(
            f"depth image is {d.shape[1]}×{d.shape[0]}, the depth camera {camera.width}×"
            f"{camera.height}: pass the depth camera's calibration"
        )
    rows, cols = np.mgrid[0 : d.shape[0] : stride, 0 : d.shape[1] : stride]
    z = d[rows, cols]
    ok = np.isfinite(z) & (z > 0)
    if ok.sum() < 100:
        return np.zeros((0, 2, 3))
    uv = np.column_stack([cols[ok], rows[ok]]).astype(np.float64)
    rays = camera.unproject(uv)
    pts = rays / rays[:, 2:3] * z[ok][:, None]
    planes = ransac_planes(pts, threshold_m=threshold_m, rng=rng)
    segs = []
    for i in range(len(planes)):
        for j in range(i + 1, len(planes)):
            (pi, ii), (pj, ij) = planes[i], planes[j]
            direction = np.cross(pi[:3], pj[:3])
            s = np.linalg.norm(direction)
            if s < np.sin(np.radians(min_angle_deg)):
                continue
            direction /= s
            # a point on both planes: least-norm solution of the 2 plane equations
            a = np.stack([pi[:3], pj[:3]])
            p0 = np.linalg.lstsq(a, -np.array([pi[3], pj[3]]), rcond=None)[0]
            spans = []
            for idx in (ii, ij):
                q = pts[idx] - p0
                t = q @ direction
                dist = np.linalg.norm(q - t[:, None] * direction, axis=1)
                near = t[dist < band_m]
                if len(near) < 10:
                    break
                spans.append(np.percentile(near, [1.0, 99.0]))
            if len(spans) < 2:
                continue
            lo = max(spans[0][0], spans[1][0])
            hi = min(spans[0][1], spans[1][1])
            if hi - lo < min_length_m:
                continue
            segs.append([p0 + lo * direction, p0 + hi * direction])
    return np.asarray(segs, dtype=np.float64).reshape(-1, 2, 3)


def _refine_segment(grad_mag: np.ndarray, seg: np.ndarray, half_px: int = 3) -> np.ndarray | None:
    """Refit a segment to sub-pixel gradient maxima sampled across it (parabolic peaks)."""
    p0, p1 = seg
    length = float(np.linalg.norm(p1 - p0))
    if length < 4:
        return None
    t_dir = (p1 - p0) / length
    normal = np.array([-t_dir[1], t_dir[0]])
    n_samples = max(int(length / 2), 4)
    ts = np.linspace(0.1, 0.9, n_samples)
    offs = np.arange(-half_px, half_px + 1, dtype=np.float64)
    centres = p0[None] + ts[:, None] * (p1 - p0)[None]
    grid = centres[:, None, :] + offs[None, :, None] * normal[None, None, :]
    vals = cv2.remap(
        grad_mag.astype(np.float32),
        grid[..., 0].astype(np.float32),
        grid[..., 1].astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    k = np.argmax(vals, axis=1)
    good = (k > 0) & (k < len(offs) - 1)
    if good.sum() < 3:
        return None
    kk = k[good]
    r = np.arange(len(k))[good]
    c_m, c_0, c_p = vals[r, kk - 1], vals[r, kk], vals[r, kk + 1]
    den = c_m - 2 * c_0 + c_p
    delta = np.where(den < 0, 0.5 * (c_m - c_p) / np.where(den < 0, den, -1.0), 0.0)
    pts = centres[good] + (offs[kk] + np.clip(delta, -0.5, 0.5))[:, None] * normal
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    direction = vt[0]
    s0 = float((p0 - c) @ direction)
    s1 = float((p1 - c) @ direction)
    return np.array([c + s0 * direction, c + s1 * direction])


def thermal_lines(
    image: np.ndarray,
    *,
    min_length_px: float = 25.0,
    blur_sigma_px: float = 1.0,
) -> np.ndarray:
    """Straight borders of warm and cold regions in an (undistorted) thermal image.

    LSD (OpenCV's line segment detector) on a 1–99 % stretched 8-bit copy, then each segment
    refitted to the sub-pixel maxima of the gradient magnitude of the float image across it.

    Parameters
    ----------
    image : (H, W) float °C (or counts) — an undistorted thermal image.
    min_length_px : shorter segments are dropped.

    Returns
    -------
    (M, 2, 2) float64, pixels (u, v) — segment end points.
    """
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2:
        raise InvalidInputError(f"thermal image must be (H, W), got shape {img.shape}")
    img = np.where(np.isfinite(img), img, np.nanmedian(img))
    lo, hi = np.percentile(img, [1.0, 99.0])
    grey = np.clip((img - lo) / max(hi - lo, 1e-9) * 255.0, 0, 255).astype(np.uint8)
    lsd = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD)
    found = lsd.detect(grey)[0]
    if found is None:
        return np.zeros((0, 2, 2))
    raw = found.reshape(-1, 2, 2).astype(np.float64)
    smooth = cv2.GaussianBlur(img, (0, 0), blur_sigma_px) if blur_sigma_px > 0 else img
    gx = cv2.Sobel(smooth, cv2.CV_64F, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_64F, 0, 1, ksize=3)
    mag = np.hypot(gx, gy)
    out = []
    for seg in raw:
        if np.linalg.norm(seg[1] - seg[0]) < min_length_px:
            continue
        ref = _refine_segment(mag, seg)
        out.append(ref if ref is not None else seg)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2, 2)
