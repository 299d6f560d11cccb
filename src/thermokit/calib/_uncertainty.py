"""How precisely a calibrated model projects: the parameter covariance mapped to pixels.

Parameter standard deviations say little by themselves (σ(k3) = 0.003 is harmless at the
image centre and several pixels at the corners of a 105° lens). What a user needs is, at
each pixel, how far the calibrated model may be from the true lens there. For a pixel
``uv``, its ray ``r`` under the estimated model is held fixed and the projection
``π(r; θ)`` is linearised in the intrinsic parameters ``θ``: ``J = ∂π/∂θ`` (2 × P, from
``cv2.projectPoints`` / ``cv2.fisheye.projectPoints``), and the 2 × 2 covariance of the
projected point is ``J Σ Jᵀ`` with ``Σ`` the intrinsics covariance of the calibration
(board poses marginalised). The returned value is ``sqrt(trace(J Σ Jᵀ))``, the RMS length
of the projection error there. It comes from the calibration data alone, and is the
ground truth a calibration's dense-grid error scatters around: where it is larger than the
accuracy a job needs, the views do not constrain the lens there (typically the corners).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import cv2
import numpy as np

from thermokit._check import check_points
from thermokit._errors import InvalidInputError
from thermokit.calib._refine import _project
from thermokit.camera import PinholeCamera
from thermokit.geometry import rvec_tvec_from_transform

if TYPE_CHECKING:
    from thermokit.calib._intrinsics_result import IntrinsicsResult

#: Worst projection uncertainty (1σ, px) above which a calibration carries a warning.
MAX_PROJECTION_SIGMA_PX = 1.0


def projection_uncertainty_px(result: IntrinsicsResult, uv: np.ndarray) -> np.ndarray:
    """1-σ projection uncertainty of a calibrated camera at pixels ``uv`` (module docstring).

    Parameters
    ----------
    result : a calibration with a covariance (:attr:`IntrinsicsResult.covariance`).
    uv : (M, 2) float64 pixels (column, row).

    Returns
    -------
    (M,) float64 RMS projection error length, pixels; NaN where the model has no ray.

    Raises
    ------
    InvalidInputError
        The calibration has no covariance (``weighted=False`` fisheye), or bad ``uv``.
    """
    uv = check_points(uv, "uv", 2)
    if result.covariance is None:
        raise InvalidInputError(
            "this calibration carries no parameter covariance (fisheye with "
            "weighted=False): calibrate with the default weighted refinement"
        )
    return projection_sigma_px(result.camera, result.model, result.covariance, uv)


def projection_sigma_px(camera: PinholeCamera, model: str, cov: np.ndarray, uv: np.ndarray
                        ) -> np.ndarray:  # fmt: skip
    """:func:`projection_uncertainty_px` from its parts.

    ``cov`` : (P, P) in the order fx, fy, cx, cy, distortion coefficients; ``uv`` : (M, 2)
    checked pixels.
    """
    out = np.full(len(uv), np.nan)
    if len(uv) == 0:
        return out
    rays, ok = camera.unproject(uv, return_valid=True)
    if not ok.any():
        return out
    pts = np.ascontiguousarray(rays[ok] / rays[ok, 2:3], dtype=np.float64)
    k = np.asarray(camera.K, dtype=np.float64)
    dist = np.asarray(camera.distortion.coefficients, dtype=np.float64)
    n_par = cov.shape[0]
    zero = np.zeros(3)
    if model == "fisheye":
        _, jac = cv2.fisheye.projectPoints(pts.reshape(1, -1, 3), zero.reshape(1, 1, 3),
                                           zero.reshape(1, 1, 3), k, dist)  # fmt: skip
        jac = jac[:, :n_par]  # fx, fy, cx, cy, k1…k4
    else:
        _, jac = cv2.projectPoints(pts, zero, zero, k, dist)
        jac = jac[:, 6 : 6 + n_par]  # after rvec, tvec: fx, fy, cx, cy, distortion…
    jac = jac.reshape(-1, 2, n_par)
    per_point = np.einsum("mip,pq,miq->m", jac, cov, jac)
    out[ok] = np.sqrt(np.clip(per_point, 0.0, None))
    return out


def grid_uv(resolution_wh: tuple[int, int], step_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Column and row centres every ``step_px``, the outermost pixel centres included."""
    if not step_px > 0:
        raise InvalidInputError(f"step_px must be > 0, got {step_px}")
    w, h = resolution_wh
    return (np.unique(np.r_[np.arange(0.0, w - 1, step_px), w - 1.0]),
            np.unique(np.r_[np.arange(0.0, h - 1, step_px), h - 1.0]))  # fmt: skip


def uncertainty_grid(result: IntrinsicsResult, step_px: float = 8.0
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`projection_uncertainty_px` on a pixel grid that includes the outermost pixels.

    Returns
    -------
    u : (C,) column centres; v : (R,) row centres; sigma : (R, C) float64 pixels.
    """
    u, v = grid_uv(result.camera.resolution_wh, step_px)
    uu, vv = np.meshgrid(u, v)
    sigma = projection_uncertainty_px(result, np.stack([uu.ravel(), vv.ravel()], 1))
    return u, v, sigma.reshape(uu.shape)


def _view_jacobians(result: IntrinsicsResult, v: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """View ``v`` of a calibration: residuals and their derivatives, at the calibration's solution.

    Residuals (2N,), their derivatives by the intrinsics (2N, P) and by the board pose (rvec,
    tvec) (2N, 6).
    """
    mask = result.point_masks[v]
    obj = np.ascontiguousarray(result.views[v].object_points[mask], dtype=np.float64)
    pose6 = np.concatenate(rvec_tvec_from_transform(result.cam_from_board[v]))
    k = np.asarray(result.camera.K, dtype=np.float64)
    dist = np.asarray(result.camera.distortion.coefficients, dtype=np.float64)
    n_par = 4 + len(dist)
    uv, jac = _project(result.model == "fisheye", obj, pose6, k, dist)
    j_theta, j_pose = jac[:, :n_par], jac[:, n_par:]
    res = (uv - result.views[v].image_points[mask]).ravel()
    return res, j_theta, j_pose


def intrinsics_information(result: IntrinsicsResult, exclude: Sequence[int] = ()) -> np.ndarray:
    """Information of a calibration's intrinsics from its views except ``exclude``.

    Information is the inverse covariance. Each view contributes ``(A − B C⁻¹ Bᵀ) / σ_v²`` —
    its Gauss–Newton block with its own board pose marginalised (``A = JθᵀJθ``, ``B = JθᵀJp``,
    ``C = JpᵀJp``) — and the sum is scaled by the reduced χ² of all views, as
    :attr:`IntrinsicsResult.covariance` is: without ``exclude`` the result is the inverse of
    that covariance. The views are independent given the intrinsics, so leaving some out gives
    the information of the others alone (what a joint optimisation that uses those views again
    may take as a prior).

    Parameters
    ----------
    result : a calibration with per-view noise levels (:attr:`IntrinsicsResult.view_sigma_px`).
    exclude : indices into ``result.views`` to leave out.

    Returns
    -------
    (P, P) float64 in the order of :attr:`IntrinsicsResult.std` (may be singular when too few
    views remain).
    """
    sigma = result.view_sigma_px
    if sigma is None:
        raise InvalidInputError(
            "this calibration carries no per-view noise levels (weighted=False): calibrate "
            "with the default weighted refinement"
        )
    skip = set(exclude)
    n_par = 4 + len(np.asarray(result.camera.distortion.coefficients))
    info = np.zeros((n_par, n_par))
    chi, n_res = 0.0, 0
    for v in range(len(result.views)):
        res, j_theta, j_pose = (a / sigma[v] for a in _view_jacobians(result, v))
        chi += float(res @ res)
        n_res += len(res)
        if v in skip:
            continue
        b = j_theta.T @ j_pose
        info += j_theta.T @ j_theta - b @ np.linalg.solve(j_pose.T @ j_pose, b.T)
    chi2 = chi / max(n_res - n_par - 6 * len(result.views), 1)
    return info / chi2
