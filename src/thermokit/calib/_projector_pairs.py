"""Projector calibration from measured 2D/3D pairs (the photo-sensor method).

A light sensor (or a tracked probe) at known 3D points, each found in the projector image by
scanning patterns over it, gives pairs of projector pixel ↔ 3D point (depth-camera frame).
The points are generally not coplanar, so ``cv2.calibrateCamera`` needs an initial guess:
a DLT projection matrix decomposed into K, R, t (a fixed-point initial guess), refined by
PnP; then ``calibrateCamera`` with ``CALIB_USE_INTRINSIC_GUESS`` refines everything on the
single "view" (the points are the board, the projector the camera).

CSV columns: ``u_px, v_px`` (projector pixel), ``x_m, y_m, z_m`` (the point, depth-camera
frame, metres); extra columns are ignored.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit._errors import CalibrationError, InvalidInputError, ThermokitIOError
from thermokit.camera import PinholeCamera, RadTanDistortion

PAIR_COLUMNS = ("u_px", "v_px", "x_m", "y_m", "z_m")
#: Fewest pairs: 6 for the DLT, more to see the lens.
MIN_PAIRS = 12


@dataclass
class PairsCalibration:
    """Projector from 2D/3D pairs: model, pose, residuals.

    Attributes
    ----------
    projector : the calibrated model
    projector_from_depth : (4, 4) float64 (the points' frame → projector)
    rms_px : reprojection RMS, projector pixels
    residuals_px : (N,) float64 each pair's reprojection error
    """

    projector: PinholeCamera
    projector_from_depth: np.ndarray
    rms_px: float
    residuals_px: np.ndarray

    def metadata(self) -> dict[str, Any]:
        return {"method": "2D/3D pairs (DLT + PnP initial guess, calibrateCamera)",
                "rms_projector_px": round(self.rms_px, 4), "pairs": len(self.residuals_px),
                "max_residual_px": round(float(self.residuals_px.max()), 4)}  # fmt: skip


def read_pairs(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a pairs CSV → ((N, 2) projector uv, (N, 3) points, metres)."""
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ThermokitIOError(f"cannot read {p}: {exc}") from exc
    if not rows:
        raise InvalidInputError(f"{p} holds no pairs (header {', '.join(PAIR_COLUMNS)})")
    missing = [c for c in PAIR_COLUMNS if c not in rows[0]]
    if missing:
        raise InvalidInputError(
            f"{p} lacks columns {', '.join(missing)}: a pairs CSV has {', '.join(PAIR_COLUMNS)}"
        )
    try:
        data = np.array([[float(r[c]) for c in PAIR_COLUMNS] for r in rows])
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{p}: a value is not a number ({exc})") from exc
    if not np.isfinite(data).all():
        raise InvalidInputError(f"{p}: NaN or infinite values")
    return data[:, :2], data[:, 2:]


def _normaliser(x: np.ndarray) -> np.ndarray:
    """Hartley normalisation: centroid to 0, mean distance to sqrt(dim)."""
    c = x.mean(0)
    scale = np.sqrt(x.shape[1]) / max(float(np.linalg.norm(x - c, axis=1).mean()), 1e-12)
    m = np.eye(x.shape[1] + 1)
    m[:-1, :-1] *= scale
    m[:-1, -1] = -scale * c
    return m


def _dlt(uv: np.ndarray, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, R, t from the (normalised) DLT projection matrix of the pairs."""
    n = len(uv)
    tu, tx = _normaliser(uv), _normaliser(xyz)
    un = (np.column_stack([uv, np.ones(n)]) @ tu.T)[:, :2]
    xh = np.column_stack([xyz, np.ones(n)]) @ tx.T
    a = np.zeros((2 * n, 12))
    a[0::2, 0:4] = xh
    a[0::2, 8:12] = -un[:, :1] * xh
    a[1::2, 4:8] = xh
    a[1::2, 8:12] = -un[:, 1:] * xh
    pm = np.linalg.inv(tu) @ np.linalg.svd(a)[2][-1].reshape(3, 4) @ tx
    if np.median(np.column_stack([xyz, np.ones(n)]) @ pm[2]) < 0:
        pm = -pm  # the points in front of the projector
    k, r, c = cv2.decomposeProjectionMatrix(pm)[:3]
    sign = np.diag(np.sign(np.diag(k)))
    k, r = k @ sign, sign @ r
    k = k / k[2, 2]
    c = (c[:3] / c[3]).ravel()
    return k, r, -r @ c


def calibrate_from_pairs(
    projector_uv: np.ndarray, points_m: np.ndarray, resolution_wh: tuple[int, int]
) -> PairsCalibration:
    """Calibrate a projector from projector pixel ↔ 3D point pairs.

    Parameters
    ----------
    projector_uv : (N, 2) float64 projector pixels
    points_m : (N, 3) float64 metres, the depth camera's frame (not all on one plane)
    resolution_wh : the projector's resolution

    Raises
    ------
    InvalidInputError
        Shapes differ, fewer than :data:`MIN_PAIRS` pairs, pixels outside the projector.
    CalibrationError
        The points are (nearly) coplanar or collinear, or the fit does not converge.
    """
    uv = np.asarray(projector_uv, float)
    xyz = np.asarray(points_m, float)
    if uv.ndim != 2 or uv.shape[1] != 2 or xyz.shape != (len(uv), 3):
        raise InvalidInputError(
            f"projector_uv must be (N, 2) and points_m (N, 3), got {uv.shape} and {xyz.shape}"
        )
    if len(uv) < MIN_PAIRS:
        raise InvalidInputError(
            f"{len(uv)} pairs, at least {MIN_PAIRS} needed: measure more points"
        )
    w, h = resolution_wh
    if (uv < -0.5).any() or (uv[:, 0] > w - 0.5).any() or (uv[:, 1] > h - 0.5).any():
        raise InvalidInputError(
            f"projector pixels outside the {w}x{h} image: check --projector-size and the "
            "CSV's u_px / v_px columns"
        )
    spread = np.linalg.svd(xyz - xyz.mean(0), compute_uv=False)
    if spread[2] < 0.02 * spread[0]:
        raise CalibrationError(
            "the 3D points lie (nearly) on one plane: measure points at several depths "
            "(or use the Gray-code session)"
        )
    k0, r0, t0 = _dlt(uv, xyz)
    k0[0, 1] = 0.0
    k0[1, 0] = 0.0
    obj = xyz.astype(np.float32)
    img = uv.astype(np.float32)
    ok, rvec, tvec = cv2.solvePnP(obj, img, k0, None, cv2.Rodrigues(r0)[0], t0.reshape(3, 1),
                                  useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)  # fmt: skip
    if not ok:
        raise CalibrationError("PnP on the DLT guess failed: check the pairs")
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
             | cv2.CALIB_USE_EXTRINSIC_GUESS)  # fmt: skip
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 300, 1e-12)
    try:
        rms, k, d, rvecs, tvecs = cv2.calibrateCamera(
            [obj], [img], (int(w), int(h)), k0.copy(), np.zeros(5), [rvec], [tvec],
            flags=flags, criteria=crit,
        )  # fmt: skip
    except cv2.error as exc:
        raise CalibrationError(f"calibrateCamera failed on the pairs: {exc}") from exc
    rot = cv2.Rodrigues(rvecs[0])[0]
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = np.asarray(tvecs[0]).ravel()
    proj, _ = cv2.projectPoints(obj, rvecs[0], tvecs[0], k, d)
    res = np.linalg.norm(proj.reshape(-1, 2) - uv, axis=1)
    cam = PinholeCamera(np.asarray(k, float), (int(w), int(h)),
                        RadTanDistortion(np.asarray(d, float).ravel()[:5]))  # fmt: skip
    return PairsCalibration(cam, pose, float(rms), res)
