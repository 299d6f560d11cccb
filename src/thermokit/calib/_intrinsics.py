"""Intrinsic calibration of one thermal camera from board views.

Models
------
``radtan5``
    OpenCV's ``k1 k2 p1 p2 k3`` (``cv2.calibrateCamera``). A 105° lens with k1 ≈ −0.4 is far
    from OpenCV's distortion-free initialisation, so the solve is staged: first k1, k2 only
    (tangential and k3 fixed at zero), then every coefficient from that guess; the direct
    solve is tried too and the lower RMS wins. The starts run a few iterations each and the
    best two are solved to convergence (same minimum, a third of the cost).
``rational8``
    ``CALIB_RATIONAL_MODEL`` (k1…k6, p1, p2), started from the radtan5 solution.
``fisheye``
    ``cv2.fisheye.calibrate`` with ``CALIB_RECOMPUTE_EXTRINSIC | CALIB_FIX_SKEW``, started
    from the radtan5 focal length and principal point.

Board poses: OpenCV initialises every view's pose from a homography under a distortion-free
camera, and on a 105° lens a tilted view can start on the wrong side of the planar pose
ambiguity (a 60° error) and stay there, dragging the intrinsics into a false minimum
(focal errors of 0.5–1 % with exact points). After every solve each view's pose is
re-estimated under the current intrinsics from both IPPE solutions (``cv2.solvePnPGeneric``
+ ``solvePnPRefineLM``); when one fits clearly better the poses are replaced and the
intrinsics re-solved from them by a plain bundle adjustment (:func:`refine_intrinsics`
with equal weights), until no view changes.

Robustness: views are dropped one at a time while the worst per-view RMS is an outlier
(above :data:`OUTLIER_FACTOR` × the median and :data:`OUTLIER_FLOOR_PX`), and single points
with a reprojection error above :data:`POINT_OUTLIER_FACTOR` × the overall RMS (and 1 px)
are dropped from their view. Uncertainties are the standard deviations of the intrinsics
from the Jacobian of all reprojections, ``σ² (JᵀJ)⁻¹`` with ``σ² = Σr² / (2N − P)``: equal
weights on the ``weighted=False`` path, each view weighted by its own noise level by
default (see :mod:`._refine`).

Circle boards: a circle's image centroid is not the image of its centre (perspective and
lens distortion, up to ~2 px on a close, tilted board in the image corner). Once the
outliers are settled, the bias is predicted from the solution, subtracted from the measured
centres and the camera solved again, :data:`_BIAS_ROUNDS` times (:mod:`._circle_bias`).
The result's ``views`` hold the corrected centres (their ``method`` ends in ``+unbiased``).
Views that carry their frame are then measured again with centroid windows shaped by that
solution's projection, and the camera solved once more, started from that solution
(:mod:`._remeasure`; ``+remeasured``).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.calib._circle_bias import CIRCLE_KINDS, circle_centre_bias_px
from thermokit.calib._detection import BoardDetection, Rejection
from thermokit.calib._intrinsics_result import COVARIANCE_KEY, IntrinsicsResult
from thermokit.calib._refine import refine_intrinsics
from thermokit.calib._remeasure import remeasured_views
from thermokit.calib._uncertainty import MAX_PROJECTION_SIGMA_PX, grid_uv, projection_sigma_px
from thermokit.calib._views import detect_views
from thermokit.camera import (
    FisheyeDistortion,
    PinholeCamera,
    RadTanDistortion,
    load,
    load_matrix,
)
from thermokit.geometry import transform_from_rvec_tvec
from thermokit.thermal import ThermalFrame

MODELS = ("radtan5", "rational8", "fisheye")
#: Fewest views a calibration accepts (each view adds 6 unknowns of its own).
MIN_VIEWS = 6
#: Fewer views than this gives a warning (poorly constrained distortion).
RECOMMENDED_VIEWS = 15
OUTLIER_FACTOR = 3.0
OUTLIER_FLOOR_PX = 0.3
POINT_OUTLIER_FACTOR = 5.0
MAX_OUTLIER_FRACTION = 0.3
#: Coverage of the image (fraction of a 8 × 6 grid of cells holding board points) below
#: which the result carries a warning.
MIN_COVERAGE = 0.5
COVERAGE_GRID = (8, 6)
#: A distortion coefficient with a larger standard deviation is not determined.
MAX_COEFF_STD = 1.0
_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
_FOCAL_STARTS = (0.4, 0.6, 0.8, 1.0, 1.3)  # × image width
#: The multi-start's starts run this many iterations; the :data:`_POLISHED` best are then
#: solved to convergence. On the simulated 640×512 circle-board views 15 iterations already
#: rank a start that converges to the best minimum first (8 do not always).
_EXPLORE_ITERATIONS = 15
_EXPLORE_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, _EXPLORE_ITERATIONS, 1e-12)
_POLISHED = 2
#: A re-estimated view pose replaces the solver's when its RMS is below this × the old one.
REPOSE_GAIN = 0.9
_REPOSE_ROUNDS = 3
#: Rounds of circle-centre bias correction (predicted from the current solution, then
#: solved again; the bias changes by < 1 % between rounds).
_BIAS_ROUNDS = 2
_PARAM_NAMES = {
    "radtan5": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"),
    "rational8": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
    "fisheye": ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"),
}

#: Distortion terms ``fix=`` / ``--fix`` can hold at zero, per model (p1 and p2 go together:
#: OpenCV fixes the tangential terms as a pair).
FIXABLE = {model: names[4:] for model, names in _PARAM_NAMES.items()}
_CV_FIX = {"k1": cv2.CALIB_FIX_K1, "k2": cv2.CALIB_FIX_K2, "k3": cv2.CALIB_FIX_K3,
           "k4": cv2.CALIB_FIX_K4, "k5": cv2.CALIB_FIX_K5, "k6": cv2.CALIB_FIX_K6,
           "p1": cv2.CALIB_FIX_TANGENT_DIST, "p2": cv2.CALIB_FIX_TANGENT_DIST}  # fmt: skip
_CV_FISHEYE_FIX = {"k1": cv2.fisheye.CALIB_FIX_K1, "k2": cv2.fisheye.CALIB_FIX_K2,
                   "k3": cv2.fisheye.CALIB_FIX_K3, "k4": cv2.fisheye.CALIB_FIX_K4}  # fmt: skip
#: The order in which terms are best dropped when the views do not determine them.
_DROP_ORDER = {"rational8": ("k6", "k5", "k4"), "radtan5": ("k3", "p1", "k2"),
               "fisheye": ("k4", "k3", "k2")}  # fmt: skip


def check_fix(model: str, fix: Sequence[str]) -> tuple[str, ...]:
    """The distortion terms to hold at zero, checked against ``model``'s terms.

    Raises
    ------
    InvalidInputError
        A term the model does not have, or only one of ``p1`` / ``p2``.
    """
    terms = tuple(dict.fromkeys(str(t).strip().lower() for t in fix))
    valid = FIXABLE.get(model, ())
    unknown = [t for t in terms if t not in valid]
    if unknown:
        raise InvalidInputError(
            f"cannot fix {', '.join(unknown)}: the distortion terms of the {model} model are "
            f"{', '.join(valid)}"
        )
    if ("p1" in terms) != ("p2" in terms):
        raise InvalidInputError("p1 and p2 are fixed together: pass --fix p1 --fix p2")
    return terms


def _fix_flags(model: str, fix: Sequence[str]) -> int:
    table = _CV_FISHEYE_FIX if model == "fisheye" else _CV_FIX
    flags = 0
    for term in fix:
        flags |= table[term]
    return flags


def _fixed_indices(model: str, fix: Sequence[str]) -> list[int]:
    """Indices of the fixed terms in ``fx, fy, cx, cy, dist…`` (:func:`refine_intrinsics`)."""
    names = _PARAM_NAMES[model]
    return [names.index(t) for t in fix]


@dataclass(frozen=True)
class IntrinsicsPrior:
    """A camera's intrinsics and their covariance, e.g. read from a calibration file.

    Read with :func:`load_intrinsics`: what :func:`thermokit.calib.calibrate_rig` needs to
    refine them under their own uncertainty (``intrinsics={camera_id: prior}``).

    Attributes
    ----------
    camera : the calibrated camera.
    covariance : (4 + D, 4 + D) float64 covariance of ``fx, fy, cx, cy`` and the distortion
        coefficients.
    views, view_sigma_px : none (a file keeps no views: none of the rig's views is counted
        twice, so the intrinsics should come from another capture).
    """

    camera: PinholeCamera
    covariance: np.ndarray
    views: tuple[BoardDetection, ...] = ()
    view_sigma_px: np.ndarray | None = None


def load_intrinsics(path: str | Path) -> tuple[PinholeCamera, IntrinsicsPrior | None]:
    """A camera calibration file and, when it holds one, its intrinsics' covariance.

    The covariance (in files written by :meth:`IntrinsicsResult.save`) comes as an
    :class:`IntrinsicsPrior`; None otherwise, e.g. files written by other tools.

    Raises
    ------
    ThermokitIOError
        Unreadable or malformed file.
    InvalidInputError
        Not a pinhole camera, or a covariance that does not match its parameters (not
        square, wrong size, not symmetric positive definite).
    """
    p = Path(path)
    camera = load(p)
    if not isinstance(camera, PinholeCamera):
        raise InvalidInputError(f"{p} is not a pinhole camera calibration")
    cov = load_matrix(p, COVARIANCE_KEY)
    if cov is None:
        return camera, None
    n = 4 + len(camera.distortion.coefficients)
    if cov.shape != (n, n) or not np.all(np.isfinite(cov)):
        raise InvalidInputError(
            f"{p}: {COVARIANCE_KEY} is {cov.shape[0]}×{cov.shape[-1]}, the camera has {n} "
            "parameters (fx, fy, cx, cy, distortion): re-save the calibration, or remove "
            f"{COVARIANCE_KEY} to use the intrinsics as fixed"
        )
    sym = (cov + cov.T) / 2
    free = np.any(sym != 0, axis=0)  # terms fixed at calibration (--fix) have zero rows
    if (not np.allclose(cov, sym, rtol=1e-6, atol=0.0)
            or np.linalg.eigvalsh(sym[np.ix_(free, free)]).min() <= 0):  # fmt: skip
        raise InvalidInputError(
            f"{p}: {COVARIANCE_KEY} is not symmetric positive definite: re-save the "
            f"calibration, or remove {COVARIANCE_KEY} to use the intrinsics as fixed"
        )
    return camera, IntrinsicsPrior(camera, sym)


# ------------------------------------------------------------------------------- solvers
@dataclass
class _Solution:
    k: np.ndarray
    dist: np.ndarray
    rvecs: list[np.ndarray]
    tvecs: list[np.ndarray]
    rms: float
    std: np.ndarray | None = None


def _as_cv(obj: list[np.ndarray], img: list[np.ndarray], fisheye: bool):
    if fisheye:
        return ([o.reshape(1, -1, 3).astype(np.float64) for o in obj],
                [i.reshape(1, -1, 2).astype(np.float64) for i in img])  # fmt: skip
    return ([o.astype(np.float32) for o in obj], [i.astype(np.float32) for i in img])


def _pinhole(obj, img, size, flags, k=None, dist=None, criteria=_CRITERIA) -> _Solution:
    o, i = _as_cv(obj, img, False)
    k0 = np.eye(3) if k is None else k.copy()
    n_dist = 8 if flags & cv2.CALIB_RATIONAL_MODEL else 5  # OpenCV returns 14 (zeros after)
    d0 = np.zeros(n_dist) if dist is None else dist[:n_dist].copy()
    rms, k1, d1, rv, tv = cv2.calibrateCamera(o, i, size, k0, d0, flags=flags, criteria=criteria)
    return _Solution(k1, d1.ravel()[:n_dist], list(rv), list(tv), float(rms))


def _staged(obj, img, size, k0: np.ndarray | None, fix: int = 0, criteria=_CRITERIA) -> _Solution:
    """k1, k2 first (tangential and k3 at zero), then every radtan5 coefficient not fixed."""
    flags = cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST | (fix & ~cv2.CALIB_FIX_TANGENT_DIST)
    if k0 is not None:
        flags |= cv2.CALIB_USE_INTRINSIC_GUESS
    first = _pinhole(obj, img, size, flags, k0, np.zeros(5), criteria)
    return _pinhole(obj, img, size, cv2.CALIB_USE_INTRINSIC_GUESS | fix, first.k, first.dist,
                    criteria)  # fmt: skip


def _radtan5(obj, img, size, guess: _Solution | None, fix: int = 0) -> _Solution:
    """Calibrate radtan5 from a guess, or by multi-start; the lowest RMS wins.

    Multi-start: OpenCV's own initialisation (direct and staged) and staged solves from focal
    lengths of 0.4 … 1.3 × the image width (wide-angle thermal lenses sit far from OpenCV's
    distortion-free start and a single start can end in a false minimum with k1 too negative).
    Every start runs :data:`_EXPLORE_ITERATIONS` iterations; the :data:`_POLISHED` lowest
    RMS are then solved to convergence from there.
    """
    if guess is not None:
        flags = cv2.CALIB_USE_INTRINSIC_GUESS | fix
        return _pinhole(obj, img, size, flags, guess.k, guess.dist[:5])
    w, h = size
    candidates = []
    starts: list[np.ndarray | None] = [None]
    for f_rel in _FOCAL_STARTS:
        starts.append(np.array([[f_rel * w, 0, (w - 1) / 2], [0, f_rel * w, (h - 1) / 2],
                                [0, 0, 1.0]]))  # fmt: skip
    for k0 in starts:
        try:
            candidates.append(_staged(obj, img, size, k0, fix, _EXPLORE_CRITERIA))
        except cv2.error:
            continue
    with contextlib.suppress(cv2.error):
        candidates.append(_pinhole(obj, img, size, fix, criteria=_EXPLORE_CRITERIA))
    polished = []
    for c in sorted((c for c in candidates if np.isfinite(c.rms)), key=lambda c: c.rms):
        with contextlib.suppress(cv2.error):
            polished.append(_pinhole(obj, img, size, cv2.CALIB_USE_INTRINSIC_GUESS | fix,
                                     c.k, c.dist))  # fmt: skip
        if len(polished) == _POLISHED:
            break
    if not polished:
        raise cv2.error("every start of the radtan5 calibration failed")
    return min(polished, key=lambda c: c.rms)


def _rational8(obj, img, size, guess: _Solution | None, fix: int = 0) -> _Solution:
    if guess is None or len(guess.dist) < 8:
        base = _radtan5(obj, img, size, None, fix) if guess is None else guess
        dist = np.zeros(8)
        dist[: min(5, len(base.dist))] = base.dist[:5]
        guess = _Solution(base.k, dist, base.rvecs, base.tvecs, base.rms)
    flags = cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_USE_INTRINSIC_GUESS | fix
    return _pinhole(obj, img, size, flags, guess.k, guess.dist[:8])


def _fisheye(obj, img, size, guess: _Solution | None, fix: int = 0) -> _Solution:
    if guess is None or len(guess.dist) != 4:
        base = _radtan5(obj, img, size, None) if guess is None else guess
        guess = _Solution(base.k, np.zeros(4), base.rvecs, base.tvecs, base.rms)
    o, i = _as_cv(obj, img, True)
    flags = (cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
             | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS | fix)  # fmt: skip
    rms, k, d, rv, tv = cv2.fisheye.calibrate(
        o, i, size, guess.k.copy(), guess.dist.reshape(4, 1).copy(), flags=flags,
        criteria=_CRITERIA,
    )  # fmt: skip
    return _Solution(k, d.ravel(), list(rv), list(tv), float(rms))


_SOLVERS = {"radtan5": _radtan5, "rational8": _rational8, "fisheye": _fisheye}


def _view_rms(model: str, sol: _Solution, obj: np.ndarray, img: np.ndarray, rvec, tvec) -> float:
    trial = _Solution(sol.k, sol.dist, [rvec], [tvec], sol.rms)
    return float(np.sqrt(np.mean(np.sum((_reproject(model, trial, obj, 0) - img) ** 2, axis=1))))


def _best_pose(model: str, sol: _Solution, obj: np.ndarray, img: np.ndarray):
    """The better of the two IPPE poses of one view under ``sol``'s intrinsics, refined."""
    o = np.ascontiguousarray(obj, dtype=np.float64)
    if model == "fisheye":  # IPPE on normalised, undistorted coordinates
        xy = cv2.fisheye.undistortPoints(img.reshape(-1, 1, 2).astype(np.float64), sol.k,
                                         sol.dist).reshape(-1, 2)  # fmt: skip
        k, dist = np.eye(3), np.zeros(5)
    else:
        xy, k, dist = np.asarray(img, dtype=np.float64), sol.k, sol.dist
    try:
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(o, xy, k, dist, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error:
        return None
    best = None
    for r, t in zip(rvecs, tvecs, strict=True):
        r, t = cv2.solvePnPRefineLM(o, xy, k, dist, r.copy(), t.copy())
        err = _view_rms(model, sol, obj, img, r, t)
        if np.isfinite(err) and (best is None or err < best[0]):
            best = (err, r, t)
    return best


def _settle_poses(model: str, sol: _Solution, obj: list[np.ndarray], img: list[np.ndarray],
                  held: Sequence[int] = ()) -> _Solution:  # fmt: skip
    """Re-seed the board poses that sit in a false minimum and re-solve (module docstring)."""
    for _ in range(_REPOSE_ROUNDS):
        rvecs, tvecs = list(sol.rvecs), list(sol.tvecs)
        current = [float(np.sqrt(np.mean(e**2))) for e in _errors(model, sol, obj, img)]
        changed = 0
        for v, (o, i) in enumerate(zip(obj, img, strict=True)):
            best = _best_pose(model, sol, o, i)
            if best is not None and best[0] < REPOSE_GAIN * current[v]:
                rvecs[v], tvecs[v] = best[1], best[2]
                changed += 1
        if not changed:
            break
        ref = refine_intrinsics(obj, img, sol.k, sol.dist, rvecs, tvecs,
                                fisheye=model == "fisheye", rounds=0, fixed=held)  # fmt: skip
        errs = np.concatenate([e ** 2 for e in _errors(model, _Solution(
            ref.k, ref.dist, ref.rvecs, ref.tvecs, 0.0), obj, img)])  # fmt: skip
        sol = _Solution(ref.k, ref.dist, ref.rvecs, ref.tvecs, float(np.sqrt(errs.mean())))
    return sol


def _reproject(model: str, sol: _Solution, obj: np.ndarray, view: int) -> np.ndarray:
    if model == "fisheye":
        uv, _ = cv2.fisheye.projectPoints(
            obj.reshape(1, -1, 3), sol.rvecs[view].reshape(1, 1, 3),
            sol.tvecs[view].reshape(1, 1, 3), sol.k, sol.dist,
        )  # fmt: skip
    else:
        uv, _ = cv2.projectPoints(obj, sol.rvecs[view], sol.tvecs[view], sol.k, sol.dist)
    return uv.reshape(-1, 2)


def _errors(model: str, sol: _Solution, obj, img) -> list[np.ndarray]:
    """Per view: (N,) reprojection error norms, pixels."""
    return [np.linalg.norm(_reproject(model, sol, o, v) - i, axis=1)
            for v, (o, i) in enumerate(zip(obj, img, strict=True))]  # fmt: skip


def _fisheye_std(sol: _Solution, obj, img) -> np.ndarray:
    """Standard deviations of fx, fy, cx, cy, k1…k4 from the full reprojection Jacobian."""
    n_views = len(obj)
    n_par = 8 + 6 * n_views
    rows, res = [], []
    for v in range(n_views):
        uv, jac = cv2.fisheye.projectPoints(
            obj[v].reshape(1, -1, 3), sol.rvecs[v].reshape(1, 1, 3),
            sol.tvecs[v].reshape(1, 1, 3), sol.k, sol.dist,
        )  # fmt: skip
        # jacobian columns: fx, fy, cx, cy, k1..k4, rvec (3), tvec (3), alpha
        block = np.zeros((jac.shape[0], n_par))
        block[:, :8] = jac[:, :8]
        block[:, 8 + 6 * v : 14 + 6 * v] = jac[:, 8:14]
        rows.append(block)
        res.append((uv.reshape(-1, 2) - img[v]).ravel())
    jmat, r = np.vstack(rows), np.concatenate(res)
    dof = max(len(r) - n_par, 1)
    sigma2 = float(r @ r) / dof
    try:
        cov = np.linalg.inv(jmat.T @ jmat) * sigma2
    except np.linalg.LinAlgError:
        return np.full(8, np.inf)
    return np.sqrt(np.clip(np.diag(cov)[:8], 0.0, None))


def _camera(model: str, sol: _Solution, size: tuple[int, int]) -> PinholeCamera:
    k = sol.k.copy()
    k[0, 1] = 0.0  # zero skew (fisheye: CALIB_FIX_SKEW keeps it 0)
    dist = FisheyeDistortion(sol.dist[:4]) if model == "fisheye" else RadTanDistortion(sol.dist)
    return PinholeCamera(k, size, dist)


def _coverage(views: list[BoardDetection], masks: list[np.ndarray], size) -> float:
    w, h = size
    cols, rows = COVERAGE_GRID
    pts = np.concatenate([v.image_points[m] for v, m in zip(views, masks, strict=True)])
    ci = np.clip((pts[:, 0] + 0.5) / w * cols, 0, cols - 1).astype(int)
    ri = np.clip((pts[:, 1] + 0.5) / h * rows, 0, rows - 1).astype(int)
    return len(set(zip(ci.tolist(), ri.tolist(), strict=True))) / (cols * rows)


# --------------------------------------------------------------------------- public API
def _split_resolutions(
    detections: Sequence[BoardDetection], resolution_wh: tuple[int, int] | None
) -> tuple[list[BoardDetection], list[Rejection], tuple[int, int]]:
    counts = Counter(d.resolution_wh for d in detections)
    size = resolution_wh or counts.most_common(1)[0][0]
    keep = [d for d in detections if d.resolution_wh == size]
    others = [
        Rejection(d.source, f"resolution {d.resolution_wh[0]}×{d.resolution_wh[1]} differs "
                  f"from the {size[0]}×{size[1]} of the other views (mixed cameras?)")
        for d in detections if d.resolution_wh != size
    ]  # fmt: skip
    return keep, others, size


def _too_few(n_usable: int, n_total: int, rejected: Sequence[Rejection], board: BoardSpec,
             min_views: int) -> CalibrationError:  # fmt: skip
    reasons = Counter(r.kind for r in rejected)
    top = "; ".join(f"{n}× {why}" for why, n in reasons.most_common(3))
    return CalibrationError(
        f"only {n_usable} usable board view(s) in {n_total} frame(s), need at least "
        f"{min_views}: check the board spec {board} (cols × rows = "
        f"{'inner corners' if board.kind == 'chess' else 'points'} per row × rows), the "
        "polarity (warm features on a cool board or the inverse; try --polarity normal or "
        "inverted) and that the board is heated / backlit enough to show contrast"
        + (f". Rejections: {top}" if top else "")
    )


def calibrate_detections(
    detections: Sequence[BoardDetection],
    model: str = "radtan5",
    *,
    rejected: Sequence[Rejection] = (),
    resolution_wh: tuple[int, int] | None = None,
    min_views: int = MIN_VIEWS,
    reject_outliers: bool = True,
    weighted: bool = True,
    n_frames: int | None = None,
    circle_bias: bool = True,
    remeasure: bool = True,
    fix: Sequence[str] = (),
) -> IntrinsicsResult:
    """Calibrate one camera from validated board views (see the module docstring).

    Parameters
    ----------
    detections : views of one board (e.g. from :func:`detect_views`).
    model : ``radtan5``, ``rational8`` or ``fisheye``.
    rejected : rejections from detection, carried into the result.
    resolution_wh : the camera's resolution (default: the most common among the views;
        views of another resolution are rejected).
    min_views : fewest usable views accepted.
    reject_outliers : drop outlier views and points (see the module docstring).
    weighted : finish with the weighted refinement of :mod:`._refine` (each view weighted by
        its own noise level, uncertainties from its Jacobian); ``False`` keeps OpenCV's
        equally weighted solution and its standard deviations.
    n_frames : how many frames the views came from (for messages; default: views +
        rejections).
    circle_bias : for circle boards, correct the measured centres for the perspective and
        lens bias of a circle's image centroid (see :mod:`._circle_bias`) and solve again;
        ``False`` for features that are not flat disks on the board (e.g. light bulbs).
    remeasure : for circle views that carry their frame (``BoardDetection.image``), measure
        the centroids again with windows shaped by the first solution's projection and solve
        again (:mod:`._remeasure`); the result's views then end in ``+remeasured``.
    fix : distortion terms of ``model`` held at zero (:data:`FIXABLE`, e.g. ``("k3",)``):
        fewer unknowns when the views do not determine every term. Their standard
        deviation (and covariance) is zero.

    Raises
    ------
    CalibrationError
        Fewer than ``min_views`` usable views (the message says how many, and what to
        check), or the optimisation failed.
    InvalidInputError
        Unknown model, a term ``model`` does not have in ``fix``, or views of different
        boards.
    """

    def calibrate(views: Sequence[BoardDetection], start: _Solution | None) -> IntrinsicsResult:
        return _calibrate(views, model, rejected=rejected, resolution_wh=resolution_wh,
                          min_views=min_views, reject_outliers=reject_outliers,
                          weighted=weighted, n_frames=n_frames,
                          circle_bias=circle_bias, fix=fix, start=start)  # fmt: skip

    result = calibrate(detections, None)
    if not remeasure:
        return result
    again = remeasured_views(detections, result.views, result.cam_from_board, result.camera)
    if again is None:
        return result
    # the remeasured centres move by hundredths of a pixel: the first solution is the start
    # (no multi-start again)
    k = result.camera.K.copy()
    start = _Solution(k, np.asarray(result.camera.distortion.coefficients, dtype=np.float64),
                      [], [], result.rms_px)  # fmt: skip
    try:
        return calibrate(again, start)
    except CalibrationError:  # the first solution stands
        return result


def _calibrate(
    detections: Sequence[BoardDetection],
    model: str,
    *,
    rejected: Sequence[Rejection],
    resolution_wh: tuple[int, int] | None,
    min_views: int,
    reject_outliers: bool,
    weighted: bool,
    n_frames: int | None,
    circle_bias: bool,
    fix: Sequence[str],
    start: _Solution | None = None,
) -> IntrinsicsResult:
    if model not in MODELS:
        raise InvalidInputError(f"unknown model {model!r}: choose one of {', '.join(MODELS)}")
    fix = check_fix(model, fix)
    flags, held = _fix_flags(model, fix), _fixed_indices(model, fix)
    rejected = list(rejected)
    n_total = n_frames if n_frames is not None else len(detections) + len(rejected)
    if not detections:
        raise _too_few_board(rejected, n_total, min_views)
    boards = {d.board for d in detections}
    if len(boards) > 1:
        raise InvalidInputError(f"views of different boards: {', '.join(map(str, boards))}")
    board = boards.pop()
    views, others, size = _split_resolutions(detections, resolution_wh)
    rejected += others
    if len(views) < min_views:
        raise _too_few(len(views), n_total, rejected, board, min_views)
    obj_all = [v.object_points for v in views]
    img_all = [v.image_points for v in views]
    masks = [np.ones(len(v), dtype=bool) for v in views]
    active = list(range(len(views)))
    solver = _SOLVERS[model]

    def solve(guess: _Solution | None) -> _Solution:
        obj = [obj_all[k][masks[k]] for k in active]
        img = [img_all[k][masks[k]] for k in active]
        try:
            return _settle_poses(model, solver(obj, img, size, guess, flags), obj, img, held)
        except cv2.error as exc:
            raise CalibrationError(
                f"the {model} optimisation failed on {len(active)} views ({exc.err}): check "
                "that the views are not all taken from the same direction, or try "
                "another --model"
            ) from None

    sol = solve(start)
    if reject_outliers:
        max_drop = int(MAX_OUTLIER_FRACTION * len(active))
        dropped = 0
        while True:
            obj = [obj_all[k][masks[k]] for k in active]
            img = [img_all[k][masks[k]] for k in active]
            errs = _errors(model, sol, obj, img)
            # single bad points (a clutter blob, a half-occluded circle) inside good views;
            # the limit comes from the median error, which one bad view cannot inflate
            typical = 1.4826 * float(np.median(np.concatenate(errs))) / np.sqrt(np.log(4.0))
            point_limit = max(POINT_OUTLIER_FACTOR * typical, 1.0)
            changed = False
            for pos, k in enumerate(active):
                idx = np.nonzero(masks[k])[0]
                bad = idx[errs[pos] > point_limit]
                if len(bad) and masks[k].sum() - len(bad) >= 0.8 * len(masks[k]):
                    masks[k][bad] = False
                    changed = True
            if changed:
                sol = solve(sol)
                continue
            view_rms = np.array([np.sqrt(np.mean(e**2)) for e in errs])
            worst = int(np.argmax(view_rms))
            limit = max(OUTLIER_FACTOR * float(np.median(view_rms)), OUTLIER_FLOOR_PX)
            if view_rms[worst] > limit and dropped < max_drop and len(active) > min_views:
                k = active.pop(worst)
                rejected.append(Rejection(
                    views[k].source or f"view {k}",
                    f"outlier view: RMS reprojection error {view_rms[worst]:.2f} px > "
                    f"{limit:.2f} px ({OUTLIER_FACTOR:g}× the median view)",
                ))  # fmt: skip
                dropped += 1
                sol = solve(sol)
                continue
            break
    debias = circle_bias and board.kind in CIRCLE_KINDS
    if debias:
        raw = list(img_all)
        for _ in range(_BIAS_ROUNDS):
            camera = _camera(model, sol, size)
            for pos, k in enumerate(active):
                pose = transform_from_rvec_tvec(sol.rvecs[pos], sol.tvecs[pos])
                img_all[k] = raw[k] - circle_centre_bias_px(camera, pose, board)
            sol = solve(sol)
    obj = [obj_all[k][masks[k]] for k in active]
    img = [img_all[k][masks[k]] for k in active]
    sigma = None
    if weighted:
        ref = refine_intrinsics(obj, img, sol.k, sol.dist, sol.rvecs, sol.tvecs,
                                fisheye=model == "fisheye", fixed=held)  # fmt: skip
        sol = _Solution(ref.k, ref.dist, ref.rvecs, ref.tvecs, sol.rms)
        std, sigma, cov = ref.std_intrinsics, ref.sigma_px, ref.cov_intrinsics
    elif model == "fisheye":
        std, cov = _fisheye_std(sol, obj, img), None
    else:  # OpenCV's equally weighted cost; σ from its Jacobian (poses kept, not re-seeded)
        ref = refine_intrinsics(obj, img, sol.k, sol.dist, sol.rvecs, sol.tvecs,
                                fisheye=False, rounds=0, fixed=held)  # fmt: skip
        sol = _Solution(ref.k, ref.dist, ref.rvecs, ref.tvecs, sol.rms)
        std, cov = ref.std_intrinsics, ref.cov_intrinsics
    names = _PARAM_NAMES[model]
    std_map = {n: float(s) for n, s in zip(names, np.ravel(std)[: len(names)], strict=False)}
    errs = _errors(model, sol, obj, img)
    per_view = np.array([np.sqrt(np.mean(e**2)) for e in errs])
    rms = float(np.sqrt(np.mean(np.concatenate(errs) ** 2)))
    camera = _camera(model, sol, size)
    used = [dataclasses.replace(views[k], image_points=img_all[k],  # the centres solved for
                                method=f"{views[k].method}+unbiased")
            if debias else views[k] for k in active]  # fmt: skip
    used_masks = [masks[k] for k in active]
    poses = [transform_from_rvec_tvec(r, t) for r, t in zip(sol.rvecs, sol.tvecs, strict=True)]
    coverage = _coverage(used, used_masks, size)
    n_par = len(names)
    covariance = None if cov is None else np.asarray(cov, dtype=np.float64)[:n_par, :n_par]
    warnings = _warnings(len(used), coverage, std_map, camera, rms, model, fix)
    if covariance is not None and np.all(np.isfinite(covariance)):
        u, v = grid_uv(size, 8.0)
        uu, vv = np.meshgrid(u, v)
        grid = np.stack([uu.ravel(), vv.ravel()], 1)
        worst_px = float(np.nanmax(projection_sigma_px(camera, model, covariance, grid)))
        if worst_px > MAX_PROJECTION_SIGMA_PX:
            warnings.append(
                f"projection uncertainty up to {worst_px:.1f} px (1σ) where the views "
                "leave the lens unconstrained (see uncertainty.png; usually the corners): add "
                "views with the board in those parts of the image"
            )
    return IntrinsicsResult(camera, model, board, rms, used, per_view, poses, used_masks, std_map,
                            rejected, coverage, warnings, sigma, covariance)  # fmt: skip


def _too_few_board(rejected: Sequence[Rejection], n_total: int, min_views: int) -> CalibrationError:
    reasons = Counter(r.kind for r in rejected)
    top = "; ".join(f"{n}× {why}" for why, n in reasons.most_common(3))
    return CalibrationError(
        f"no usable board view in {n_total} frame(s), need at least {min_views}: check the "
        "board spec (cols × rows = points, or inner corners for chess, per row × rows), the "
        "polarity (try --polarity normal or inverted) and that the board is heated / "
        "backlit enough to show contrast" + (f". Rejections: {top}" if top else "")
    )


def _simpler(model: str, fix: Sequence[str]) -> str:
    """Advice for a model with more distortion terms than the views determine."""
    if model == "rational8":
        return "use --model radtan5"
    for term in _DROP_ORDER[model]:
        if term not in fix:
            flag = "--fix p1 --fix p2" if term == "p1" else f"--fix {term}"
            return f"hold {'p1, p2' if term == 'p1' else term} at zero with {flag}"
    rest = [t for t in FIXABLE[model] if t not in fix]
    return f"hold more of {', '.join(rest)} with --fix" if rest else "check the views"


def _warnings(n_views: int, coverage: float, std: dict[str, float], camera: PinholeCamera,
              rms: float, model: str = "radtan5",
              fix: Sequence[str] = ()) -> list[str]:  # fmt: skip
    out = []
    if n_views < RECOMMENDED_VIEWS:
        out.append(
            f"only {n_views} views used (recommended ≥ {RECOMMENDED_VIEWS}): the distortion "
            "may be poorly constrained"
        )
    if coverage < MIN_COVERAGE:
        out.append(
            f"board points cover only {100 * coverage:.0f} % of the image: add views with the "
            "board near the edges and corners, where distortion is strongest"
        )
    rel_f = max(std.get("fx", 0.0) / camera.fx, std.get("fy", 0.0) / camera.fy)
    if not rel_f <= 0.005:
        out.append(f"focal length uncertainty {100 * rel_f:.2f} % (> 0.5 %)")
    c_std = max(std.get("cx", 0.0), std.get("cy", 0.0))
    if not c_std <= 2.0:
        out.append(f"principal point uncertainty {c_std:.1f} px (> 2 px)")
    if rms > 0.5:
        out.append(f"RMS reprojection error {rms:.2f} px (> 0.5 px): blurred or noisy views?")
    loose = {k: v for k, v in std.items() if k[0] in "kps" and not v <= MAX_COEFF_STD}
    if loose:
        worst = max(loose, key=lambda k: loose[k])
        out.append(
            f"distortion coefficients ill-determined (σ({worst}) = {loose[worst]:.3g}): the "
            f"{model} model has more freedom than the views constrain — "
            f"{_simpler(model, fix)}, or add views"
        )
    return out


def calibrate_intrinsics(
    images: Sequence[np.ndarray | ThermalFrame],
    board: BoardSpec | str,
    model: str = "radtan5",
    *,
    names: Sequence[str] | None = None,
    polarity: str = "auto",
    min_views: int = MIN_VIEWS,
    reject_outliers: bool = True,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    circle_bias: bool = True,
    fix: Sequence[str] = (),
) -> IntrinsicsResult:
    """Detect the board in every image and calibrate the camera.

    Parameters
    ----------
    images : (H, W) uint16 / uint8 / float frames or :class:`ThermalFrame` s of one camera.
        Frames without a (valid) board, constant or NUC frames and frames of another
        resolution are skipped and listed in :attr:`IntrinsicsResult.rejected`.
    board : the board (``BoardSpec`` or its text, e.g. ``"acircles:4x11:30mm"``).
    model : ``radtan5``, ``rational8`` or ``fisheye``.
    names : a label per image for reports (default ``image 0``, ``image 1`` …).
    polarity : ``auto``, ``normal`` or ``inverted`` (see :func:`detect_board`).
    min_views : fewest usable views accepted.
    reject_outliers : drop outlier views and points.
    workers : threads for detection.
    progress : called as ``progress(done, total)`` after each image.
    circle_bias : for circle boards, correct the measured centres for the perspective and
        lens bias of a flat disk (see :func:`calibrate_detections`); turn it off for features
        that are not flat disks.
    fix : distortion terms of ``model`` held at zero, e.g. ``("k3",)`` (see
        :func:`calibrate_detections`).

    Raises
    ------
    CalibrationError
        Fewer than ``min_views`` usable views: the message says how many were found and
        what to check (board spec, polarity, heating).
    InvalidInputError
        Unknown model, or a term in ``fix`` the model does not have.

    Examples
    --------
    Eight drawn views of a ``chess:7x5:30mm`` board, tilted up to 35°, seen by a known
    60° camera (soft-edged squares instead of a renderer):

    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from thermokit.boards import BoardSpec
    >>> from thermokit.calib import calibrate_intrinsics
    >>> from thermokit.camera import PinholeCamera
    >>> from thermokit.geometry import apply_homography, transform_from
    >>> truth = PinholeCamera.from_hfov((320, 240), 60.0)
    >>> board = BoardSpec.parse("chess:7x5:30mm")
    >>> def view(tilt_deg, axis, x_m, y_m):
    ...     rot = Rotation.from_rotvec(np.deg2rad(tilt_deg) * np.array(axis)).as_matrix()
    ...     cam_from_board = transform_from(rot, [x_m, y_m, 0.55]) @ transform_from(
    ...         np.eye(3), -board.center_m)
    ...     board_from_image = np.linalg.inv(truth.K @ cam_from_board[:3, [0, 1, 3]])
    ...     x, y = (apply_homography(board_from_image, truth.pixel_grid()) / board.pitch_m).T
    ...     inside = (x > -1) & (x < board.cols) & (y > -1) & (y < board.rows)
    ...     level = np.where(inside, np.tanh(5 * np.sin(np.pi * x) * np.sin(np.pi * y)), 1.0)
    ...     return (110 + 90 * level).reshape(240, 320).astype(np.uint8)
    >>> poses = [(0, (1, 0, 0), 0, 0), (30, (1, 0, 0), 0.05, 0), (-30, (1, 0, 0), -0.05, 0.02),
    ...          (30, (0, 1, 0), 0, 0.04), (-30, (0, 1, 0), 0.04, -0.03),
    ...          (35, (0.7, 0.7, 0), -0.04, 0.03), (35, (0.7, -0.7, 0), 0.05, 0.03),
    ...          (30, (-0.7, 0.7, 0), -0.05, -0.04)]
    >>> result = calibrate_intrinsics([view(*p) for p in poses], board, "radtan5")
    >>> len(result.views), len(result.rejected)
    (8, 0)
    >>> bool(abs(result.camera.fx - truth.fx) < 0.5), bool(result.rms_px < 0.1)
    (True, True)
    """
    spec = board if isinstance(board, BoardSpec) else BoardSpec.parse(board)
    if model not in MODELS:
        raise InvalidInputError(f"unknown model {model!r}: choose one of {', '.join(MODELS)}")
    fix = check_fix(model, fix)  # before the detection, which takes time
    detections, rejected = detect_views(
        images, spec, names=names, polarity=polarity, workers=workers, progress=progress
    )
    if len(detections) < min_views:
        raise _too_few(len(detections), len(images), rejected, spec, min_views)
    return calibrate_detections(
        detections, model, rejected=rejected, min_views=min_views,
        reject_outliers=reject_outliers, n_frames=len(images), circle_bias=circle_bias,
        fix=fix,
    )  # fmt: skip
