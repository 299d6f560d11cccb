"""Plane-to-plane homographies: normalised DLT, RANSAC (through OpenCV), application."""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from thermokit._check import check_array, check_points
from thermokit._errors import InvalidInputError


def _normaliser(xy: np.ndarray) -> np.ndarray:
    """Hartley normalisation: centroid to origin, mean distance √2."""
    centre = xy.mean(axis=0)
    dist = np.linalg.norm(xy - centre, axis=1).mean()
    if dist < 1e-12:
        raise InvalidInputError("points are all identical: a homography needs spread-out points")
    s = np.sqrt(2.0) / dist
    return np.array([[s, 0, -s * centre[0]], [0, s, -s * centre[1]], [0, 0, 1.0]])


def _dlt(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    t_src, t_dst = _normaliser(src), _normaliser(dst)
    a = np.c_[src, np.ones(len(src))] @ t_src.T
    b = np.c_[dst, np.ones(len(dst))] @ t_dst.T
    zeros = np.zeros((len(a), 3))
    rows1 = np.hstack([zeros, -b[:, 2:3] * a, b[:, 1:2] * a])
    rows2 = np.hstack([b[:, 2:3] * a, zeros, -b[:, 0:1] * a])
    _, sing, vt = np.linalg.svd(np.vstack([rows1, rows2]))
    if sing[-2] < 1e-10 * sing[0]:
        raise InvalidInputError(
            "degenerate point configuration (collinear or repeated points): "
            "a homography needs 4 points with no 3 on a line"
        )
    h = np.linalg.inv(t_dst) @ vt[-1].reshape(3, 3) @ t_src
    return h / h[2, 2] if abs(h[2, 2]) > 1e-12 else h / np.linalg.norm(h)


def fit_homography(
    src_xy: object,
    dst_xy: object,
    *,
    method: Literal["dlt", "ransac"] = "dlt",
    ransac_threshold_px: float = 3.0,
    confidence: float = 0.999,
) -> tuple[np.ndarray, np.ndarray]:
    """Fit ``dst_from_src`` homography with ``dst ~ H @ [src, 1]``.

    ``"dlt"`` is the normalised direct linear transform on all points (least squares in the
    algebraic error); ``"ransac"`` uses ``cv2.findHomography(..., cv2.RANSAC)`` and then
    re-fits by DLT on the inliers.

    Parameters
    ----------
    src_xy, dst_xy : (N, 2) float64, N ≥ 4

    Returns
    -------
    homography : (3, 3) float64, normalised so ``H[2, 2] = 1`` when possible
    inliers : (N,) bool (all True for ``"dlt"``)
    """
    src = check_points(src_xy, "src_xy", 2)
    dst = check_points(dst_xy, "dst_xy", 2)
    if len(src) != len(dst):
        raise InvalidInputError(f"src_xy has {len(src)} points but dst_xy has {len(dst)}")
    if len(src) < 4:
        raise InvalidInputError(f"a homography needs at least 4 point pairs, got {len(src)}")
    if method == "dlt":
        return _dlt(src, dst), np.ones(len(src), dtype=bool)
    if method != "ransac":
        raise InvalidInputError(f"method must be 'dlt' or 'ransac', got {method!r}")
    h, mask = cv2.findHomography(
        src, dst, cv2.RANSAC, float(ransac_threshold_px), confidence=float(confidence)
    )
    if h is None or mask is None:
        raise InvalidInputError(
            "RANSAC found no homography: check the correspondences (too few inliers?)"
        )
    inliers = mask.ravel().astype(bool)
    if inliers.sum() < 4:
        raise InvalidInputError(f"RANSAC kept only {int(inliers.sum())} inliers (need ≥ 4)")
    return _dlt(src[inliers], dst[inliers]), inliers


def apply_homography(homography: object, xy: object) -> np.ndarray:
    """Apply a (3, 3) homography to (N, 2) points; points mapped to infinity become NaN."""
    h = check_array(homography, "homography", (3, 3))
    pts = check_points(xy, "xy", 2)
    hom = np.c_[pts, np.ones(len(pts))] @ h.T
    with np.errstate(divide="ignore", invalid="ignore"):
        out = hom[:, :2] / hom[:, 2:3]
    out[np.abs(hom[:, 2]) < 1e-15] = np.nan
    return out
