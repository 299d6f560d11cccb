"""Projector calibration as an inverse pinhole from a Gray-code session (Moreno & Taubin 2012).

Per pose: the chessboard's corners in the colour camera (:func:`~thermokit.calib.detect_board`
on the white capture), the same corners in projector pixels (local homographies,
:mod:`._projector_decode`); then the camera's intrinsics (``cv2.calibrateCamera`` on the
views, unless given), the projector's (``cv2.calibrateCamera`` on board points ↔ projector
corners: a projector is a camera that emits), and both refined together with the
projector ↔ camera pose by ``cv2.stereoCalibrate``. The projector's pose to the depth
camera is ``projector_from_rgb @ rgb_from_depth`` (the RGB-D camera's factory extrinsics
the session names).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit._errors import InvalidInputError, PatternNotFoundError
from thermokit.boards import BoardSpec
from thermokit.calib._detect_chess import refine_corners
from thermokit.calib._detection import detect_board
from thermokit.calib._orient import canonical_order
from thermokit.calib._projector_decode import (
    BLACK_THRESHOLD,
    WHITE_THRESHOLD,
    DecodedView,
    decode_view,
    global_homography_corners,
)
from thermokit.calib._projector_session import ProjectorSession, too_few_poses
from thermokit.calib._validate import validate_detection
from thermokit.camera import PinholeCamera, RadTanDistortion, save

#: Fewest usable poses a calibration accepts.
MIN_POSES = 4
#: Fewest decoded corners a view needs to count for the projector.
MIN_VIEW_CORNERS = 12
HOMOGRAPHIES = ("local", "global")
_FLAGS = cv2.CALIB_FIX_K3


@dataclass(frozen=True)
class ViewResidual:
    """One pose's reprojection RMS after the joint refinement (pixels)."""

    pose: int
    corners: int
    camera_rms_px: float
    projector_rms_px: float


@dataclass
class ProjectorCalibration:
    """The result of :func:`calibrate_projector`.

    Attributes
    ----------
    projector, camera : the calibrated models (``camera`` as given when it was)
    projector_from_camera : (4, 4) float64 rigid transform, colour camera → projector
    projector_from_depth : (4, 4) float64 or None (the session names no ``rgb_from_depth``)
    rms_projector_px, rms_camera_px : reprojection RMS of the joint refinement
    rms_stereo_px : OpenCV's RMS of the joint refinement over both devices
    views : per-pose residuals
    skipped : (pose, reason) of the poses left out
    decoded : the decoded views (corners in both devices)
    homography : ``local`` or ``global``
    """

    projector: PinholeCamera
    camera: PinholeCamera
    projector_from_camera: np.ndarray
    projector_from_depth: np.ndarray | None
    rms_projector_px: float
    rms_camera_px: float
    rms_stereo_px: float
    views: list[ViewResidual]
    skipped: list[tuple[int, str]]
    decoded: list[DecodedView] = field(repr=False)
    homography: str = "local"
    corners_dropped: int = 0

    def metadata(self) -> dict[str, Any]:
        """Scalar figures for the calibration file."""
        return {
            "method": f"gray code, {self.homography} homographies (Moreno-Taubin)",
            "rms_projector_px": round(self.rms_projector_px, 4),
            "rms_camera_px": round(self.rms_camera_px, 4),
            "rms_stereo_px": round(self.rms_stereo_px, 4),
            "views": len(self.views),
            "poses_skipped": len(self.skipped),
            "corners_dropped": self.corners_dropped,
        }


def _pinhole(k: np.ndarray, dist: np.ndarray, wh: tuple[int, int]) -> PinholeCamera:
    return PinholeCamera(np.asarray(k, float), (int(wh[0]), int(wh[1])),
                         RadTanDistortion(np.asarray(dist, float).ravel()[:5]))  # fmt: skip


def _rt(r: np.ndarray, t: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = r if np.shape(r) == (3, 3) else cv2.Rodrigues(np.asarray(r, float))[0]
    m[:3, 3] = np.asarray(t, float).ravel()
    return m


def _rms(obj: np.ndarray, img: np.ndarray, rvec: Any, tvec: Any, cam: PinholeCamera) -> float:
    proj, _ = cv2.projectPoints(obj, rvec, tvec, cam.K, _coeffs(cam))
    return float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))


def _coeffs(cam: PinholeCamera) -> np.ndarray:
    return np.asarray(getattr(cam.distortion, "coefficients", np.zeros(5)), float)


def detect_corners(white: np.ndarray, board: BoardSpec, source: str = "") -> np.ndarray:
    """(N, 2) float64 chessboard corners in a white-lit capture, board order.

    The captures under full projector light are clean and contrasted, so OpenCV's classic
    detector (sub-pixel refined, then the same geometric validation as every detection) is
    tried first; :func:`~thermokit.calib.detect_board` (the full chain) when it fails.

    Raises
    ------
    PatternNotFoundError
        Neither finds a valid board.
    """
    ok, found = cv2.findChessboardCorners(
        white, board.pattern_size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if ok and found is not None:
        uv = canonical_order(board, refine_corners(white, np.reshape(found, (-1, 2)), board))
        if validate_detection(board, uv).problem() is None:
            return uv
    return detect_board(white, board, polarity="normal", source=source).image_points


def decode_session(
    session: ProjectorSession,
    *,
    white_threshold: int = WHITE_THRESHOLD,
    black_threshold: int = BLACK_THRESHOLD,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[list[DecodedView], tuple[int, int] | None]:
    """Detect the board and decode the corners of every usable pose (local homographies).

    Poses without a board, or with fewer than :data:`MIN_VIEW_CORNERS` decoded corners, go
    to ``session.skipped``. Returns the views and the captures' (width, height).
    """
    board = session.board
    views: list[DecodedView] = []
    image_wh: tuple[int, int] | None = None
    total = len(session.poses)
    for done, pose in enumerate(session.iter_poses(), start=1):
        image_wh = (pose.white.shape[1], pose.white.shape[0])
        try:
            corners = detect_corners(pose.white, board, f"pose {pose.index}")
        except PatternNotFoundError as exc:
            session.skipped.append((pose.index, f"no board: {exc}"))
            continue
        view = decode_view(pose, corners, board.cols, session.projector_wh,
                           white_threshold=white_threshold,
                           black_threshold=black_threshold)  # fmt: skip
        if int(view.valid.sum()) < MIN_VIEW_CORNERS:
            session.skipped.append(
                (
                    pose.index,
                    f"{int(view.valid.sum())} of {len(view.valid)} corners decoded "
                    f"(< {MIN_VIEW_CORNERS}): is the board lit? lower "
                    "--white-threshold / --black-threshold",
                )
            )
            continue
        views.append(view)
        if progress is not None:
            progress(done, total)
    return views, image_wh


def calibrate_projector(
    session: ProjectorSession,
    *,
    camera: PinholeCamera | None = None,
    homography: str = "local",
    white_threshold: int = WHITE_THRESHOLD,
    black_threshold: int = BLACK_THRESHOLD,
    min_poses: int = MIN_POSES,
    progress: Callable[[int, int], None] | None = None,
) -> ProjectorCalibration:
    """Calibrate the projector (intrinsics, pose to the camera and depth camera).

    Parameters
    ----------
    session : from :func:`~thermokit.calib.open_session`
    camera : the colour camera's intrinsics; None = calibrate them from the same views
    homography : ``local`` (per corner, Moreno–Taubin) or ``global`` (one per view: the
        baseline; biased by the lenses' distortion)
    white_threshold, black_threshold : Gray-code decoding thresholds, grey levels
    min_poses : fewest usable poses (at least 3)
    progress : called with (done, total) poses

    Raises
    ------
    CalibrationError
        Fewer than ``min_poses`` poses with a board and decoded corners (the message lists
        why poses were skipped).
    InvalidInputError
        An unknown ``homography``; a camera model whose size differs from the captures.
    """
    if homography not in HOMOGRAPHIES:
        raise InvalidInputError(f"homography must be one of {', '.join(HOMOGRAPHIES)}, "
                                f"got {homography!r}")  # fmt: skip
    views, image_wh = decode_session(session, white_threshold=white_threshold,
                                     black_threshold=black_threshold,
                                     progress=progress)  # fmt: skip
    return solve_projector(session, views, image_wh, camera=camera, homography=homography,
                           min_poses=min_poses)  # fmt: skip


def solve_projector(
    session: ProjectorSession,
    views: list[DecodedView],
    image_wh: tuple[int, int] | None,
    *,
    camera: PinholeCamera | None = None,
    homography: str = "local",
    min_poses: int = MIN_POSES,
) -> ProjectorCalibration:
    """The calibration from decoded views (:func:`decode_session`).

    See :func:`calibrate_projector`; ``global`` replaces each view's corners by the
    baseline's (one homography per view).
    """
    if homography not in HOMOGRAPHIES:
        raise InvalidInputError(f"homography must be one of {', '.join(HOMOGRAPHIES)}, "
                                f"got {homography!r}")  # fmt: skip
    if len(views) < max(min_poses, 3) or image_wh is None:
        raise too_few_poses(len(views), max(min_poses, 3), session.skipped)
    if camera is not None and camera.resolution_wh != image_wh:
        raise InvalidInputError(
            f"the colour camera's calibration is {camera.resolution_wh[0]}x"
            f"{camera.resolution_wh[1]}, the captures are {image_wh[0]}x{image_wh[1]}: "
            "give the calibration of this camera at this resolution"
        )
    if homography == "global":
        views = [replace(v, projector_uv=global_homography_corners(v)) for v in views]
    return _solve(session, views, image_wh, camera, homography)


def _solve(
    session: ProjectorSession,
    views: list[DecodedView],
    image_wh: tuple[int, int],
    camera: PinholeCamera | None,
    homography: str,
) -> ProjectorCalibration:
    obj_all = session.board.object_points().astype(np.float32)
    pw = session.projector_wh
    obj = [obj_all[v.valid] for v in views]
    cam_pts = [v.camera_uv[v.valid].astype(np.float32) for v in views]
    prj_pts = [v.projector_uv[v.valid].astype(np.float32) for v in views]
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    if camera is None:
        full_obj = [obj_all for _ in views]
        full_cam = [v.camera_uv.astype(np.float32) for v in views]
        _, kc, dc, _, _ = cv2.calibrateCamera(full_obj, full_cam, image_wh, None, None,
                                              flags=_FLAGS, criteria=crit)  # fmt: skip
    else:
        kc, dc = camera.K.copy(), _coeffs(camera)
    _, kp, dp, _, _ = cv2.calibrateCamera(obj, prj_pts, pw, None, None, flags=_FLAGS,
                                          criteria=crit)  # fmt: skip
    flags = cv2.CALIB_FIX_INTRINSIC if camera is not None else (
        cv2.CALIB_USE_INTRINSIC_GUESS | _FLAGS)  # fmt: skip
    out = cv2.stereoCalibrate(obj, cam_pts, prj_pts, kc, dc, kp, dp, image_wh,
                              flags=flags, criteria=crit)  # fmt: skip
    rms, kc, dc, kp, dp, rot, t = out[:7]
    cam_model = camera if camera is not None else _pinhole(kc, dc, image_wh)
    proj_model = _pinhole(kp, dp, pw)
    projector_from_camera = _rt(rot, t)
    residuals: list[ViewResidual] = []
    sq_c, sq_p, n_pts = 0.0, 0.0, 0
    for v, o, c, p in zip(views, obj, cam_pts, prj_pts, strict=True):
        _, rv, tv = cv2.solvePnP(o, c, cam_model.K, _coeffs(cam_model))
        cam_from_board = _rt(rv, tv)
        proj_from_board = projector_from_camera @ cam_from_board
        # one board pose per view, seen by both: the joint model's residuals
        rms_c = _rms(o, c, rv, tv, cam_model)
        rp, _ = cv2.Rodrigues(proj_from_board[:3, :3])
        rms_p = _rms(o, p, rp, proj_from_board[:3, 3], proj_model)
        residuals.append(ViewResidual(v.pose, len(o), rms_c, rms_p))
        sq_c += rms_c**2 * len(o)
        sq_p += rms_p**2 * len(o)
        n_pts += len(o)
    projector_from_depth = None
    if session.rgb_from_depth is not None:
        projector_from_depth = projector_from_camera @ session.rgb_from_depth
    dropped = int(sum(int((~v.valid).sum()) for v in views))
    return ProjectorCalibration(
        proj_model, cam_model, projector_from_camera, projector_from_depth,
        float(np.sqrt(sq_p / n_pts)), float(np.sqrt(sq_c / n_pts)), float(rms), residuals,
        list(session.skipped), views, homography, dropped,
    )  # fmt: skip


def save_projector_calibration(result: ProjectorCalibration, path: str | Path) -> Path:
    """Write the projector as a camera calibration file (``camera_matrix`` …).

    Extra matrices: ``projector_from_rgb`` and, when known, ``projector_from_depth`` (read
    them with :func:`~thermokit.camera.load_transform` ``(path, "projector_from_depth")``,
    e.g. as the SAR set-up's ``projector_from_depth``).
    """
    mats = {"projector_from_rgb": result.projector_from_camera}
    if result.projector_from_depth is not None:
        mats["projector_from_depth"] = result.projector_from_depth
    return save(result.projector, path, camera_id="projector", metadata=result.metadata(),
                matrices=mats)  # fmt: skip


def write_projector_report(result: ProjectorCalibration, path: str | Path) -> Path:
    """A PNG: projector corners per view with magnified residuals, and per-view RMS."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 4.5))
    w, h = result.projector.resolution_wh
    cmap = plt.get_cmap("tab10")
    for k, v in enumerate(result.decoded):
        p = v.projector_uv[v.valid]
        ax0.plot(p[:, 0], p[:, 1], ".", ms=3, color=cmap(k % 10), label=f"pose {v.pose}")
    ax0.set_xlim(0, w)
    ax0.set_ylim(h, 0)
    ax0.set_aspect("equal")
    ax0.set_title(f"corners in the projector ({w}×{h}), RMS {result.rms_projector_px:.3f} px")
    ax0.legend(fontsize=6, loc="lower right")
    idx = np.arange(len(result.views))
    ax1.bar(idx - 0.2, [r.camera_rms_px for r in result.views], 0.4, label="camera")
    ax1.bar(idx + 0.2, [r.projector_rms_px for r in result.views], 0.4, label="projector")
    ax1.set_xticks(idx, [str(r.pose) for r in result.views])
    ax1.set_xlabel("pose")
    ax1.set_ylabel("RMS reprojection error, px")
    ax1.legend()
    ax1.set_title(f"{result.homography} homographies; {len(result.skipped)} poses skipped")
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p
