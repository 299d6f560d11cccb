"""One plane's homography from matched targets: normalised DLT, RANSAC, Levenberg–Marquardt.

The model is ``site_xy ~ H · [u, v, 1]`` (undistorted pixels → the plane's site x, y in
metres; z follows from the plane's height model). It is *fitted* in the other direction,
``uv ~ G · [x, y, 1]`` with ``G = H⁻¹``, and refined by Levenberg–Marquardt on the
**reprojection error in pixels**: the surveyed points are centimetre-accurate, the
detections carry the noise, so the pixel error is the one to minimise (the maximum-likelihood
estimate for independent, equal pixel noise). Errors are *reported* in metres.

Refusals (:class:`~thermokit.CalibrationError`): fewer than 4 points, (nearly) collinear
points, a homography that mirrors the plane (the camera would look at it from below — the
correspondences are wrong or the x/y columns swapped) or whose horizon line runs through
the points.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.geometry import fit_homography

#: Collinearity gate: the second singular value of the centred points over the first.
COLLINEAR_RATIO = 0.03
_RANSAC_MAX_SUBSETS = 300


def _hartley(xy: np.ndarray) -> np.ndarray:
    c = xy.mean(axis=0)
    d = np.linalg.norm(xy - c, axis=1).mean()
    s = np.sqrt(2.0) / max(d, 1e-12)
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def project_h(h: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Apply a (3, 3) homography to (N, 2) points (no checks; NaN at infinity)."""
    p = np.c_[xy, np.ones(len(xy))] @ h.T
    with np.errstate(divide="ignore", invalid="ignore"):
        out = p[:, :2] / p[:, 2:3]
    return out


def homographies_from_4(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Exact homographies ``dst ~ H · src`` for batches of 4 point pairs.

    Parameters
    ----------
    src, dst : (B, 4, 2) float64

    Returns
    -------
    H : (B, 3, 3) float64 (NaN for degenerate quadruples)
    """

    def basis(p: np.ndarray) -> np.ndarray:
        hom = np.concatenate([p, np.ones((*p.shape[:2], 1))], axis=2)  # (B, 4, 3)
        a = np.transpose(hom[:, :3], (0, 2, 1))  # columns p1 p2 p3
        with np.errstate(all="ignore"):
            det = np.linalg.det(a)
            good = np.abs(det) > 1e-12
            a_safe = np.where(good[:, None, None], a, np.eye(3))
            lam = np.linalg.solve(a_safe, hom[:, 3][:, :, None])[:, :, 0]
        m = a * lam[:, None, :]
        m[~good] = np.nan
        return m

    ms, md = basis(src), basis(dst)
    with np.errstate(all="ignore"):
        ok = np.all(np.isfinite(ms), axis=(1, 2))
        ms_safe = np.where(ok[:, None, None], ms, np.eye(3))
        h = md @ np.linalg.inv(ms_safe)
    h[~ok] = np.nan
    return h


def check_spread(xy: np.ndarray, what: str) -> None:
    """Refuse fewer than 4 or (nearly) collinear points; ``what`` names them in the message."""
    if len(xy) < 4:
        raise CalibrationError(
            f"{what}: {len(xy)} matched point(s), a plane homography needs ≥ 4 spread over the "
            "plane: place more buckets / marks on it (or check why they were not found)"
        )
    c = xy - xy.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    if s[0] <= 0 or s[1] / s[0] < COLLINEAR_RATIO:
        raise CalibrationError(
            f"{what}: the {len(xy)} points lie (nearly) on one line (spread ratio "
            f"{s[1] / max(s[0], 1e-12):.3f} < {COLLINEAR_RATIO}): a homography is undetermined "
            "across that line — add targets off the line, spread over the plane"
        )


def orientation_problem(h_site_from_px: np.ndarray, uv: np.ndarray) -> str | None:
    """Why ``H`` (pixels → plane x, y) is not a camera looking down at the plane, or None.

    A camera above a plane sees it mirrored with respect to the site's x east / y north
    (image u right, v down), so the map's Jacobian determinant is negative at every point.
    A positive one means the plane is seen from below (wrong correspondences, swapped x/y);
    mixed signs mean the horizon line runs through the points.
    """
    w = np.c_[uv, np.ones(len(uv))] @ h_site_from_px[2]
    sign = np.sign(np.linalg.det(h_site_from_px)) * np.sign(w) ** 3
    if np.all(sign < 0):
        return None
    if np.all(sign > 0):
        return (
            "the homography flips the plane (it maps the image mirrored, as seen from below "
            "the ground): the matches are wrong, or the survey's x/y (east/north) columns are "
            "swapped"
        )
    return "the plane's horizon line runs through the points: the homography is not valid there"


@dataclass(frozen=True)
class PlaneFit:
    """A plane homography and how well it fits its points.

    Attributes
    ----------
    site_from_px : (3, 3) float64, undistorted pixels → plane site x, y, metres
    inliers : (N,) bool
    residual_px : (N,) float64, reprojection error of every point (inliers and outliers)
    """

    site_from_px: np.ndarray
    inliers: np.ndarray
    residual_px: np.ndarray


def _refine(g0: np.ndarray, xy: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """LM on the pixel reprojection error of ``uv ~ G · xy``; returns the refined G."""
    t_xy, t_uv = _hartley(xy), _hartley(uv)
    gn = t_uv @ g0 @ np.linalg.inv(t_xy)
    gn = gn / np.linalg.norm(gn)
    fixed = int(np.argmax(np.abs(gn)))
    gn = gn / gn.flat[fixed]
    free = [k for k in range(9) if k != fixed]
    xyn = np.c_[xy, np.ones(len(xy))] @ t_xy.T
    inv_t_uv = np.linalg.inv(t_uv)

    def model(p: np.ndarray) -> np.ndarray:
        g = np.empty(9)
        g[fixed] = 1.0
        g[free] = p
        return inv_t_uv @ g.reshape(3, 3)

    def resid(p: np.ndarray) -> np.ndarray:
        q = xyn @ model(p).T
        return (q[:, :2] / q[:, 2:3] - uv).ravel()

    p0 = gn.ravel()[free]
    if len(xy) * 2 < 8:  # pragma: no cover - callers pass ≥ 4 points
        return g0
    method = "lm" if len(xy) * 2 >= 8 else "trf"
    sol = least_squares(resid, p0, method=method, x_scale="jac")
    g = model(sol.x) @ t_xy
    return g / g[2, 2] if abs(g[2, 2]) > 1e-12 else g


def fit_plane(
    uv: np.ndarray,
    xy: np.ndarray,
    *,
    ransac_threshold_px: float = 2.0,
    what: str = "plane",
    rng: np.random.Generator | None = None,
) -> PlaneFit:
    """Fit one plane's homography: normalised DLT + RANSAC, then LM on the pixel error.

    Parameters
    ----------
    uv : (N, 2) float64, detections, undistorted pixels
    xy : (N, 2) float64, their surveyed site x, y, metres
    ransac_threshold_px : inlier gate on the reprojection error, pixels
    what : names the plane in error messages (``camera 'thermal', plane 'lot'``)

    Raises
    ------
    CalibrationError
        < 4 points or inliers, collinear points, a mirrored / horizon-crossing homography.
    """
    n = len(uv)
    check_spread(xy, what)
    rng = np.random.default_rng(0) if rng is None else rng
    best = np.ones(n, bool)
    if n > 4:
        subsets = list(itertools.combinations(range(n), 4))
        if len(subsets) > _RANSAC_MAX_SUBSETS:
            pick = rng.choice(len(subsets), _RANSAC_MAX_SUBSETS, replace=False)
            subsets = [subsets[k] for k in pick]
        idx = np.array(subsets)
        gs = homographies_from_4(xy[idx], uv[idx])
        hom = np.c_[xy, np.ones(n)]
        with np.errstate(all="ignore"):
            q = np.einsum("bij,nj->bni", gs, hom)
            err = np.linalg.norm(q[:, :, :2] / q[:, :, 2:3] - uv[None], axis=2)
        inl = np.nan_to_num(err, nan=np.inf) < ransac_threshold_px
        count = inl.sum(axis=1)
        med = np.nanmedian(np.where(inl, err, np.nan), axis=1) if inl.any() else np.zeros(len(gs))
        score = count - np.nan_to_num(med, nan=1.0) / (ransac_threshold_px + 1e-9)
        k = int(np.argmax(score))
        if count[k] >= 4:
            best = inl[k]
    try:
        for _ in range(3):  # refit on the inliers, re-gate with the refined model
            check_spread(xy[best], what + " (RANSAC inliers)")
            g0, _ = fit_homography(xy[best], uv[best], method="dlt")
            g = _refine(g0, xy[best], uv[best])
            res = np.linalg.norm(project_h(g, xy) - uv, axis=1)
            new = np.nan_to_num(res, nan=np.inf) < ransac_threshold_px
            new |= best & (np.nan_to_num(res, nan=np.inf) < 1.5 * ransac_threshold_px)
            if new.sum() < 4 or np.array_equal(new, best):
                break
            best = new
    except InvalidInputError as exc:  # the DLT's own degeneracy check
        raise CalibrationError(f"{what}: {exc}") from None
    h = np.linalg.inv(g)
    h = h / h[2, 2] if abs(h[2, 2]) > 1e-12 else h
    problem = orientation_problem(h, uv[best])
    while problem and best.sum() > 4:  # one wrong match can bend the fit: drop the worst
        trials = []
        for i in np.flatnonzero(best):
            keep = best.copy()
            keep[i] = False
            try:
                g_i = _refine(fit_homography(xy[keep], uv[keep], method="dlt")[0], xy[keep],
                              uv[keep])  # fmt: skip
            except InvalidInputError:
                continue
            h_i = np.linalg.inv(g_i)
            r_i = np.linalg.norm(project_h(g_i, xy) - uv, axis=1)
            if orientation_problem(h_i, uv[keep]) is None:
                trials.append((float(np.sqrt(np.mean(r_i[keep] ** 2))), i, g_i, r_i))
        if not trials:
            break
        _, i, g, res = min(trials, key=lambda t: t[0])
        best[i] = False
        h = np.linalg.inv(g)
        h = h / h[2, 2] if abs(h[2, 2]) > 1e-12 else h
        problem = orientation_problem(h, uv[best])
    if problem:
        raise CalibrationError(f"{what}: {problem}")
    return PlaneFit(h, best, res)


def loo_errors_m(
    uv: np.ndarray, xy: np.ndarray, xyz_m: np.ndarray, height: np.ndarray
) -> np.ndarray:
    """Leave-one-out errors: refit without point i (DLT + LM), map its pixel, compare, metres.

    Parameters
    ----------
    uv, xy : (N, 2) inlier detections and their site x, y
    xyz_m : (N, 3) surveyed site points
    height : (3,) the plane's ``z = a·x + b·y + c`` coefficients

    Returns
    -------
    errors : (N,) float64, 3D distance, metres (NaN for all when N < 5: nothing to refit on)
    """
    n = len(uv)
    out = np.full(n, np.nan)
    if n < 5:
        return out
    for i in range(n):
        keep = np.arange(n) != i
        try:
            g0, _ = fit_homography(xy[keep], uv[keep], method="dlt")
            g = _refine(g0, xy[keep], uv[keep])
        except InvalidInputError:
            continue
        p = project_h(np.linalg.inv(g), uv[i : i + 1])[0]
        z = height[0] * p[0] + height[1] * p[1] + height[2]
        out[i] = float(np.linalg.norm(np.r_[p, z] - xyz_m[i]))
    return out


def fit_height(xyz_m: np.ndarray, *, tilt_tolerance_m: float = 0.02) -> np.ndarray:
    """The plane's height model from its surveyed points: ``(a, b, c)`` with ``z = a·x + b·y + c``.

    A level plane (``a = b = 0``, ``c`` = median z) unless a tilted plane fits the points
    better by more than ``tilt_tolerance_m`` RMS (a ramp) and there are ≥ 3 points.
    """
    z = xyz_m[:, 2]
    level = np.array([0.0, 0.0, float(np.median(z))])
    if len(z) < 3:
        return level
    a = np.c_[xyz_m[:, :2], np.ones(len(z))]
    coef, *_ = np.linalg.lstsq(a, z, rcond=None)
    rms_level = float(np.sqrt(np.mean((z - level[2]) ** 2)))
    rms_tilt = float(np.sqrt(np.mean((a @ coef - z) ** 2)))
    return coef if rms_level - rms_tilt > tilt_tolerance_m else level
