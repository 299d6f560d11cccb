"""Where a target's blob centre lies relative to its surveyed ground point, and the camera pose.

A surveyed point is the target's *ground* point (the bucket's base centre, the mark's
centre), but a detector measures the centroid of what it sees: for a bucket (a vertical
cylinder, radius r, height h) that is its silhouette — the convex hull of its top and bottom
circles — whose centre lies above and beyond the base point in the image. Seen from a 10 m
mast at 20 m, a 0.3 m bucket's blob centre is ~0.35 m beyond its base on the ground: ignoring
it gives a homography of a plane ~0.15 m *above* the ground, self-consistent (a small
leave-one-out error) but wrong for feet on the ground.

So :func:`target_offsets_px` predicts, from a camera pose, each target's blob centre minus
its projected ground point, and the calibration subtracts it before fitting the ground
homographies; the pose comes from the planes' homographies and is refined by PnP
(:func:`pose_from_homography`, :func:`refine_pose`). A flat mark's offset is the (tiny)
perspective shift of an ellipse's centroid.
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit.geometry import invert_transform

_SAMPLES = 72


def _project(k: np.ndarray, cam_from_site: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    p = xyz @ cam_from_site[:3, :3].T + cam_from_site[:3, 3]
    z = np.maximum(p[..., 2:3], 1e-6)
    q = (p / z) @ k.T
    return q[..., :2]


def project_points(k: np.ndarray, cam_from_site: np.ndarray, xyz_m: np.ndarray) -> np.ndarray:
    """Site points (N, 3) metres → (N, 2) undistorted pixels (pinhole ``K``; NaN behind)."""
    p = xyz_m @ cam_from_site[:3, :3].T + cam_from_site[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = (p / p[:, 2:3]) @ k.T
    out = q[:, :2]
    out[p[:, 2] <= 1e-6] = np.nan
    return out


def _polygon_centroid(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    if abs(area) < 1e-12:
        return poly.mean(axis=0)
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def target_offsets_px(
    k: np.ndarray,
    cam_from_site: np.ndarray,
    xyz_m: np.ndarray,
    kind: np.ndarray,
    height: np.ndarray,
    *,
    bucket_radius_m: float,
    bucket_height_m: float,
    mark_size_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Blob centre minus projected ground point of each target, undistorted pixels.

    Parameters
    ----------
    k : (3, 3) undistorted intrinsics
    cam_from_site : (4, 4) camera pose
    xyz_m : (N, 3) surveyed ground points, site metres
    kind : (N,) ``bucket`` (vertical cylinder) or anything else (a flat disc on the plane)
    height : (N, 3) the plane coefficients ``z = a·x + b·y + c`` at each point (its tilt)

    Returns
    -------
    offsets : (N, 2) float64 pixels
    diameter_px : (N,) float64, the blob's expected equivalent diameter, pixels
    """
    ang = np.linspace(0.0, 2.0 * np.pi, _SAMPLES, endpoint=False)
    ring = np.c_[np.cos(ang), np.sin(ang)]
    out = np.zeros((len(xyz_m), 2))
    diam = np.zeros(len(xyz_m))
    for i, (p, kd, hc) in enumerate(zip(xyz_m, kind, height, strict=True)):
        if kd == "bucket":
            r = bucket_radius_m
            base = np.c_[p[0] + r * ring[:, 0], p[1] + r * ring[:, 1], np.full(_SAMPLES, p[2])]
            top = base + np.array([0.0, 0.0, bucket_height_m])
            pts = _project(k, cam_from_site, np.r_[base, top]).astype(np.float32)
            hull = cv2.convexHull(pts).reshape(-1, 2).astype(np.float64)
            centre = _polygon_centroid(hull)
            poly = hull
        else:
            r = mark_size_m / 2.0
            dx, dy = r * ring[:, 0], r * ring[:, 1]
            disc = np.c_[p[0] + dx, p[1] + dy, p[2] + hc[0] * dx + hc[1] * dy]
            poly = _project(k, cam_from_site, disc)
            centre = _polygon_centroid(poly)
        out[i] = centre - _project(k, cam_from_site, p[None])[0]
        x, y = poly[:, 0], poly[:, 1]
        area = abs(float((x * np.roll(y, -1) - np.roll(x, -1) * y).sum())) / 2.0
        diam[i] = np.sqrt(4.0 * area / np.pi)
    return out, diam


def pose_from_homography(
    k: np.ndarray, g_px_from_site: np.ndarray, height: np.ndarray
) -> np.ndarray:
    """Camera pose ``cam_from_site`` (4, 4) from one plane's site x, y → pixel homography.

    The plane is ``z = a·x + b·y + c`` (``height``); ``K⁻¹ G ∝ [R·(1,0,a), R·(0,1,b),
    R·(0,0,c) + t]``. The rotation is the orthogonal Procrustes fit of the first two columns
    (their cross product as the third); the sign puts the plane in front of the camera.
    """
    a, b, c = (float(v) for v in height)
    m = np.linalg.inv(k) @ g_px_from_site
    e1, e2 = np.array([1.0, 0.0, a]), np.array([0.0, 1.0, b])
    lam = np.sqrt(np.linalg.norm(m[:, 0]) * np.linalg.norm(m[:, 1]) / (
        np.linalg.norm(e1) * np.linalg.norm(e2)))  # fmt: skip
    for sign in (1.0, -1.0):
        mm = sign * m / lam
        src = np.c_[e1, e2, np.cross(e1, e2)]
        dst = np.c_[mm[:, 0], mm[:, 1], np.cross(mm[:, 0], mm[:, 1])]
        u, _, vt = np.linalg.svd(dst @ src.T)
        rot = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
        t = mm[:, 2] - rot @ np.array([0.0, 0.0, c])
        if t[2] > 0:  # the site origin's plane point in front of the camera
            break
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot, t
    return out


def refine_pose(
    k: np.ndarray, cam_from_site: np.ndarray, xyz_m: np.ndarray, uv: np.ndarray
) -> np.ndarray:
    """Levenberg–Marquardt PnP (``cv2.solvePnP``, iterative, from the given pose)."""
    if len(xyz_m) < 4:
        return cam_from_site
    rvec, _ = cv2.Rodrigues(cam_from_site[:3, :3])
    tvec = cam_from_site[:3, 3].reshape(3, 1).copy()
    ok, rvec, tvec = cv2.solvePnP(
        xyz_m.astype(np.float64), uv.astype(np.float64), k, None, rvec, tvec,
        useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE,
    )  # fmt: skip
    if not ok:
        return cam_from_site
    out = np.eye(4)
    out[:3, :3] = cv2.Rodrigues(rvec)[0]
    out[:3, 3] = np.ravel(tvec)
    return out


def site_from_cam(cam_from_site: np.ndarray) -> np.ndarray:
    """The inverse pose (the camera's position and orientation in the site frame)."""
    return invert_transform(cam_from_site)
