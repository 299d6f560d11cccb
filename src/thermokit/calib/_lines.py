"""Thermal ↔ depth extrinsics from pairs of natural lines (no calibration target).

A 3D line segment measured by the depth camera (a plane intersection: wall–wall, wall–floor,
the edge of a cupboard) and the same edge seen in the thermal image as a 2D line (the border
of a warm and a cold region) constrain the transform ``thermal_from_depth``: the 3D segment,
moved into the thermal frame and projected, must lie on the 2D line. Each pair gives two
constraints (the distances of the projected segment's ends to the line), so three pairs in
general position fix the six degrees of freedom; more pairs, from several frames of a rigid
rig, average the noise. The transform is refined by non-linear least squares (scipy, robust
loss) of those distances; pairs come from given correspondences or from an initial guess
(:func:`pair_lines`).

2D lines are expected in an *undistorted* thermal image (pinhole ``K``), as
:func:`thermal_lines` returns them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, linear_sum_assignment
from scipy.spatial.transform import Rotation

from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.geometry import transform_from

MIN_PAIRS = 3
_SAMPLES = 5  # points along each 3D segment whose distance to the 2D line is a residual


@dataclass(frozen=True)
class LinesExtrinsics:
    """Result of :func:`calibrate_lines_extrinsics`.

    Attributes
    ----------
    thermal_from_depth : (4, 4) float64 — maps depth-camera points into the thermal camera.
    residuals_px : (N, 5) float64 — signed distance of 5 points along each projected 3D
        segment to its 2D line, pixels.
    rms_px : float — RMS of the inlier residuals.
    inliers : (N,) bool — pairs whose residuals are within the robust threshold.
    rotation_sigma_deg, translation_sigma_m : float — 1-σ from the Gauss–Newton covariance.
    pairs : (N, 2) int64 — (3D index, 2D index) of each pair used.
    warnings : list of str.
    """

    thermal_from_depth: np.ndarray
    residuals_px: np.ndarray
    rms_px: float
    inliers: np.ndarray
    rotation_sigma_deg: float
    translation_sigma_m: float
    pairs: np.ndarray
    warnings: list[str] = field(default_factory=list)


def _check_segments(value: object, name: str, dim: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[1:] != (2, dim):
        raise InvalidInputError(f"{name} must be (N, 2, {dim}) segment end points, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} holds non-finite end points: drop those segments")
    return arr


def _lines_uv(segments_uv: np.ndarray) -> np.ndarray:
    """(N, 3) homogeneous lines a·u + b·v + c = 0 with a² + b² = 1."""
    p = np.concatenate([segments_uv, np.ones((*segments_uv.shape[:2], 1))], axis=2)
    ln = np.cross(p[:, 0], p[:, 1])
    return ln / np.linalg.norm(ln[:, :2], axis=1, keepdims=True)


def _samples(segments_depth: np.ndarray) -> np.ndarray:
    s = np.linspace(0.0, 1.0, _SAMPLES)[None, :, None]
    return segments_depth[:, :1] * (1 - s) + segments_depth[:, 1:] * s  # (N, S, 3)


def _project(k: np.ndarray, pts_cam: np.ndarray) -> np.ndarray:
    z = np.maximum(pts_cam[..., 2], 1e-6)
    u = k[0, 0] * pts_cam[..., 0] / z + k[0, 1] * pts_cam[..., 1] / z + k[0, 2]
    v = k[1, 1] * pts_cam[..., 1] / z + k[1, 2]
    return np.stack([u, v], axis=-1)


def _residuals(x: np.ndarray, pts: np.ndarray, lines: np.ndarray, k: np.ndarray) -> np.ndarray:
    rot = Rotation.from_rotvec(x[:3]).as_matrix()
    cam = pts @ rot.T + x[3:]
    uv = _project(k, cam)
    return (
        uv[..., 0] * lines[:, None, 0] + uv[..., 1] * lines[:, None, 1] + lines[:, None, 2]
    ).ravel()


def _jacobian(x: np.ndarray, pts: np.ndarray, lines: np.ndarray, k: np.ndarray) -> np.ndarray:
    eps = 1e-7
    base = _residuals(x, pts, lines, k)
    cols = []
    for i in range(6):
        dx = np.zeros(6)
        dx[i] = eps
        cols.append((_residuals(x + dx, pts, lines, k) - base) / eps)
    return np.column_stack(cols)


def _check_geometry(segments_depth: np.ndarray) -> None:
    n = len(segments_depth)
    if n < MIN_PAIRS:
        raise CalibrationError(
            f"{n} line pairs, need at least {MIN_PAIRS} (in general position): use more "
            "frames, or a view with more edges (room corners, furniture)"
        )
    d = segments_depth[:, 1] - segments_depth[:, 0]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    sv = np.linalg.svd(d, compute_uv=False)
    # All directions (nearly) parallel: rank ≈ 1 → translation along them is unobservable.
    if sv[1] / sv[0] < np.sin(np.radians(10.0)):
        raise CalibrationError(
            f"all {n} 3D lines are (nearly) parallel: translation along them cannot be "
            "measured; add lines of other directions (e.g. floor and wall edges as well as "
            "vertical corners)"
        )


def calibrate_lines_extrinsics(
    segments_depth: object,
    segments_uv: object,
    camera_matrix: object,
    thermal_from_depth_guess: object | None = None,
    *,
    f_scale_px: float = 1.0,
    inlier_px: float = 3.0,
    max_rotation_sigma_deg: float = 0.3,
    max_translation_sigma_m: float = 0.01,
) -> LinesExtrinsics:
    """``thermal_from_depth`` from paired 3D (depth) and 2D (thermal) line segments.

    Parameters
    ----------
    segments_depth : (N, 2, 3) float64, metres, depth-camera frame — 3D segment end points.
    segments_uv : (N, 2, 2) float64, pixels — the paired 2D segments in the undistorted
        thermal image (only the infinite line through them is used).
    camera_matrix : (3, 3) — the thermal camera's K.
    thermal_from_depth_guess : (4, 4), optional — start (default identity: cameras side by
        side, looking the same way).
    f_scale_px : soft-L1 loss scale (residuals far beyond it count less).
    inlier_px : a pair whose largest residual exceeds this is reported as an outlier.
    max_rotation_sigma_deg, max_translation_sigma_m : a solution less certain than this
        (1-σ, with the residual noise taken as at least 0.1 px) is refused: a few lines can
        fit a wrong transform to a fraction of a pixel.

    Returns
    -------
    LinesExtrinsics

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite values, different pair counts.
    CalibrationError
        Fewer than 3 pairs, all lines parallel, a degenerate (rank-deficient) problem, or a
        weakly constrained one (σ above the limits).
    """
    seg3 = _check_segments(segments_depth, "segments_depth", 3)
    seg2 = _check_segments(segments_uv, "segments_uv", 2)
    if len(seg3) != len(seg2):
        raise InvalidInputError(
            f"{len(seg3)} 3D segments but {len(seg2)} 2D segments: give them as pairs"
        )
    k = np.asarray(camera_matrix, dtype=np.float64)
    if k.shape != (3, 3):
        raise InvalidInputError(f"camera_matrix must be (3, 3), got {k.shape}")
    _check_geometry(seg3)
    guess = np.eye(4) if thermal_from_depth_guess is None else np.asarray(thermal_from_depth_guess)
    x0 = np.concatenate([Rotation.from_matrix(guess[:3, :3]).as_rotvec(), guess[:3, 3]])
    pts = _samples(seg3)
    lines = _lines_uv(seg2)
    sol = least_squares(
        _residuals, x0, args=(pts, lines, k), loss="soft_l1", f_scale=f_scale_px,
        x_scale=np.array([0.01, 0.01, 0.01, 0.01, 0.01, 0.01]), method="trf",
    )  # fmt: skip
    res = _residuals(sol.x, pts, lines, k).reshape(len(seg3), _SAMPLES)
    inliers = np.max(np.abs(res), axis=1) <= inlier_px
    jac = sol.jac
    if (~inliers).any() and inliers.sum() >= MIN_PAIRS:
        # Refit on the pairs that fit, without them pulling (the robust loss only damps them).
        _check_geometry(seg3[inliers])
        sol = least_squares(
            _residuals, sol.x, args=(pts[inliers], lines[inliers], k), loss="soft_l1",
            f_scale=f_scale_px, x_scale=np.full(6, 0.01), method="trf",
        )  # fmt: skip
        res = _residuals(sol.x, pts, lines, k).reshape(len(seg3), _SAMPLES)
        inliers = np.max(np.abs(res), axis=1) <= inlier_px
        jac = _jacobian(sol.x, pts[inliers], lines[inliers], k)
    sv = np.linalg.svd(jac, compute_uv=False)
    if sv[-1] <= 1e-9 * sv[0]:
        raise CalibrationError(
            "the line configuration is degenerate (the lines do not fix all six degrees of "
            "freedom): add lines in other directions and at other depths"
        )
    jac = _jacobian(sol.x, pts[inliers], lines[inliers], k) if inliers.sum() >= MIN_PAIRS else jac
    r_in = res[inliers].ravel()
    rms = float(np.sqrt(np.mean(r_in**2))) if len(r_in) else float("nan")
    sigma2 = float(np.sum(r_in**2)) / max(r_in.size - 6, 1)
    info_inv = np.linalg.inv(jac.T @ jac)
    cov = info_inv * sigma2
    rot_sigma = float(np.degrees(np.sqrt(np.trace(cov[:3, :3]))))
    trans_sigma = float(np.sqrt(np.trace(cov[3:, 3:])))
    floor = info_inv * max(sigma2, 0.1**2)
    rot_floor = float(np.degrees(np.sqrt(np.trace(floor[:3, :3]))))
    trans_floor = float(np.sqrt(np.trace(floor[3:, 3:])))
    if rot_floor > max_rotation_sigma_deg or trans_floor > max_translation_sigma_m:
        raise CalibrationError(
            f"{int(inliers.sum())} line pairs constrain the transform only weakly (1-σ "
            f"{rot_floor:.2f}°, {trans_floor * 1e3:.1f} mm): use more frames (--frames) or "
            "views with more edges in different directions and depths"
        )
    warnings = []
    if (~inliers).any():
        warnings.append(
            f"{int((~inliers).sum())} of {len(inliers)} line pairs do not fit "
            f"(> {inlier_px} px): wrong pairs or an edge that is not a plane intersection"
        )
    transform = transform_from(Rotation.from_rotvec(sol.x[:3]).as_matrix(), sol.x[3:])
    return LinesExtrinsics(
        thermal_from_depth=transform,
        residuals_px=res,
        rms_px=rms,
        inliers=inliers,
        rotation_sigma_deg=rot_sigma,
        translation_sigma_m=trans_sigma,
        pairs=np.column_stack([np.arange(len(seg3)), np.arange(len(seg3))]).astype(np.int64),
        warnings=warnings,
    )


def pair_lines(
    segments_depth: object,
    segments_uv: object,
    camera_matrix: object,
    thermal_from_depth_guess: object,
    *,
    max_distance_px: float = 20.0,
    max_angle_deg: float = 10.0,
) -> np.ndarray:
    """Pair 3D and 2D segments by projecting the 3D ones with a guess of the transform.

    A pair must be within ``max_angle_deg`` in image direction and ``max_distance_px``
    (mean distance of each segment's ends to the other's line) and overlap along the line;
    among those, the assignment of least total distance (Hungarian) wins.

    Returns
    -------
    (P, 2) int64 — (index into segments_depth, index into segments_uv).
    """
    seg3 = _check_segments(segments_depth, "segments_depth", 3)
    seg2 = _check_segments(segments_uv, "segments_uv", 2)
    k = np.asarray(camera_matrix, dtype=np.float64)
    guess = np.asarray(thermal_from_depth_guess, dtype=np.float64)
    if len(seg3) == 0 or len(seg2) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    cam = seg3 @ guess[:3, :3].T + guess[:3, 3]
    front = np.all(cam[..., 2] > 0.05, axis=1)
    proj = _project(k, cam)  # (N, 2, 2)
    l3 = _lines_uv(proj)
    l2 = _lines_uv(seg2)
    d3 = proj[:, 1] - proj[:, 0]
    d2 = seg2[:, 1] - seg2[:, 0]
    cosang = np.abs(d3 @ d2.T) / (
        np.linalg.norm(d3, axis=1)[:, None] * np.linalg.norm(d2, axis=1)[None, :] + 1e-12
    )
    # distance of 2D ends to the projected line and of projected ends to the 2D line
    h2 = np.concatenate([seg2, np.ones((len(seg2), 2, 1))], axis=2)
    h3 = np.concatenate([proj, np.ones((len(proj), 2, 1))], axis=2)
    dist_a = np.abs(np.einsum("nk,mek->nme", l3, h2)).mean(axis=2)
    dist_b = np.abs(np.einsum("mk,nek->nme", l2, h3)).mean(axis=2)
    dist = 0.5 * (dist_a + dist_b)
    # overlap along the 2D segment's direction
    u2 = d2 / (np.linalg.norm(d2, axis=1, keepdims=True) + 1e-12)
    s2 = np.einsum("mek,mk->me", seg2, u2)  # (M, 2)
    s3 = np.einsum("nek,mk->nme", proj, u2)  # (N, M, 2)
    lo = np.maximum(s2.min(axis=1)[None], s3.min(axis=2))
    hi = np.minimum(s2.max(axis=1)[None], s3.max(axis=2))
    ok = (
        front[:, None]
        & (cosang >= np.cos(np.radians(max_angle_deg)))
        & (dist <= max_distance_px)
        & (hi - lo > 0)
    )
    cost = np.where(ok, dist, 1e6)
    rows, cols = linear_sum_assignment(cost)
    keep = ok[rows, cols]
    return np.column_stack([rows[keep], cols[keep]]).astype(np.int64)


def _as_views(value: object, name: str, dim: int) -> list[np.ndarray]:
    if isinstance(value, list | tuple):
        return [_check_segments(v, f"{name}[{i}]", dim) for i, v in enumerate(value)]
    return [_check_segments(value, name, dim)]


def calibrate_from_lines(
    segments_depth: object,
    segments_uv: object,
    camera_matrix: object,
    thermal_from_depth_guess: object | None = None,
    *,
    max_distance_px: float = 20.0,
    max_angle_deg: float = 10.0,
    iterations: int = 5,
    max_rotation_sigma_deg: float = 0.3,
    max_translation_sigma_m: float = 0.01,
) -> LinesExtrinsics:
    """Pair from a guess, refine, re-pair with the refined transform, until the pairs settle.

    Parameters
    ----------
    segments_depth : (N, 2, 3) float64 metres, or a list of them (one per frame of a rigid
        rig) — all 3D segments detected (:func:`depth_lines`), not paired.
    segments_uv : (M, 2, 2) float64 pixels, or a list of them (same frames) — all 2D
        segments detected in the undistorted thermal images (:func:`thermal_lines`).
    camera_matrix, thermal_from_depth_guess : see :func:`calibrate_lines_extrinsics`.
    max_distance_px, max_angle_deg : gate of the first pairing (:func:`pair_lines`); later
        pairings use ``max(3 · RMS, 4 px)`` around the refined transform.
    max_rotation_sigma_deg, max_translation_sigma_m : see :func:`calibrate_lines_extrinsics`.

    Returns
    -------
    LinesExtrinsics
        ``pairs`` is (P, 3): frame, 3D index, 2D index.

    Raises
    ------
    CalibrationError
        Fewer than 3 pairs found (the message says how many and how to loosen the gate).
    """
    views3 = _as_views(segments_depth, "segments_depth", 3)
    views2 = _as_views(segments_uv, "segments_uv", 2)
    if len(views3) != len(views2):
        raise InvalidInputError(
            f"{len(views3)} frames of 3D segments but {len(views2)} of 2D segments"
        )
    k = np.asarray(camera_matrix, dtype=np.float64)
    current = (
        np.eye(4) if thermal_from_depth_guess is None else np.asarray(thermal_from_depth_guess)
    )
    gate = max_distance_px
    pairs = np.zeros((0, 3), dtype=np.int64)
    result: LinesExtrinsics | None = None
    n3 = sum(len(v) for v in views3)
    n2 = sum(len(v) for v in views2)
    if n3 < MIN_PAIRS or n2 < MIN_PAIRS:
        raise CalibrationError(
            f"{n3} 3D lines (depth) and {n2} 2D lines (thermal) detected, need at least "
            f"{MIN_PAIRS} of each: use frames that see room corners or furniture edges "
            "(--frames), or loosen the plane fit (--plane-threshold) for noisy depth"
        )
    for _ in range(max(iterations, 1)):
        found = [
            np.column_stack([np.full(len(p), f), p]) if len(p) else np.zeros((0, 3), np.int64)
            for f, p in enumerate(
                pair_lines(s3, s2, k, current, max_distance_px=gate, max_angle_deg=max_angle_deg)
                for s3, s2 in zip(views3, views2, strict=True)
            )
        ]
        new_pairs = np.concatenate(found).astype(np.int64) if found else pairs
        if len(new_pairs) < MIN_PAIRS:
            raise CalibrationError(
                f"only {len(new_pairs)} of {n3} 3D lines pair with one of {n2} thermal lines "
                f"within {gate:.0f} px (need {MIN_PAIRS}): give a better initial guess "
                "(--initial) or a larger gate (--pair-distance)"
            )
        if result is not None and np.array_equal(new_pairs, pairs):
            break
        pairs = new_pairs
        seg3 = np.stack([views3[f][i] for f, i, _ in pairs])
        seg2 = np.stack([views2[f][j] for f, _, j in pairs])
        result = calibrate_lines_extrinsics(
            seg3, seg2, k, current, max_rotation_sigma_deg=np.inf, max_translation_sigma_m=np.inf
        )
        current = result.thermal_from_depth
        gate = max(3.0 * result.rms_px, 4.0)
    assert result is not None
    # the final pairs, checked for how well they constrain the transform
    seg3 = np.stack([views3[f][i] for f, i, _ in pairs])
    seg2 = np.stack([views2[f][j] for f, _, j in pairs])
    result = calibrate_lines_extrinsics(
        seg3, seg2, k, current, max_rotation_sigma_deg=max_rotation_sigma_deg,
        max_translation_sigma_m=max_translation_sigma_m,
    )  # fmt: skip
    return LinesExtrinsics(
        thermal_from_depth=result.thermal_from_depth,
        residuals_px=result.residuals_px,
        rms_px=result.rms_px,
        inliers=result.inliers,
        rotation_sigma_deg=result.rotation_sigma_deg,
        translation_sigma_m=result.translation_sigma_m,
        pairs=pairs,
        warnings=result.warnings,
    )
