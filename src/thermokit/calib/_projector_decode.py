"""Gray-code decoding and chessboard corners in projector pixels (Moreno & Taubin 2012).

Each camera pixel near a chessboard corner is decoded to the projector pixel that lit it
(OpenCV's ``GrayCodePattern.getProjPixel``; pixels the projector does not light — white −
black below the black threshold, which also drops the board's black squares — are left
out). A **local homography** fitted robustly (RANSAC) to the decoded pixels of a patch
around the corner maps the corner's sub-pixel camera position into the projector: the board
is flat, so within a patch camera → projector is a homography up to the lenses' distortion,
which is negligible over a patch. The baseline, :func:`global_homography_corners`, fits one
homography to all decoded pixels of the board instead, so the lenses' distortion biases it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from thermokit.calib._projector_session import SessionPose

#: Decoding thresholds (grey levels): a bit needs |pattern − inverse| ≥ white threshold, a
#: pixel needs white − black > black threshold.
WHITE_THRESHOLD = 5
BLACK_THRESHOLD = 10
#: RANSAC tolerance of the homographies, projector pixels.
RANSAC_PX = 1.5
#: A corner needs this many inlier pixels in its patch.
MIN_PATCH_PIXELS = 24


@dataclass
class DecodedView:
    """The corners of one pose in camera and projector pixels.

    Attributes
    ----------
    pose : the pose index
    camera_uv : (N, 2) float64 corners in the camera (all the board's corners, board order)
    projector_uv : (N, 2) float64 the same corners in projector pixels (NaN where a corner
        could not be decoded: shadow, too few pixels)
    inliers : (N,) int pixels that supported each corner's homography
    patch_px : the patch half-width used, camera pixels
    decoded : (M, 4) float64 ``u_cam, v_cam, u_proj, v_proj`` of every decoded pixel used
    """

    pose: int
    camera_uv: np.ndarray
    projector_uv: np.ndarray
    inliers: np.ndarray
    patch_px: int
    decoded: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """(N,) bool: corners with a projector position."""
        return np.isfinite(self.projector_uv).all(axis=1)


def _spacing(camera_uv: np.ndarray, cols: int) -> float:
    """Median distance between neighbouring corners, camera pixels."""
    g = camera_uv.reshape(-1, cols, 2)
    d = np.concatenate([np.linalg.norm(np.diff(g, axis=1), axis=2).ravel(),
                        np.linalg.norm(np.diff(g, axis=0), axis=2).ravel()])  # fmt: skip
    return float(np.median(d))


def decode_pixels(
    pose: SessionPose,
    mask: np.ndarray,
    projector_wh: tuple[int, int],
    *,
    white_threshold: int = WHITE_THRESHOLD,
    black_threshold: int = BLACK_THRESHOLD,
) -> np.ndarray:
    """Decode the camera pixels where ``mask`` is set.

    Returns
    -------
    (H, W, 2) float32 projector ``uv`` of each decoded pixel (NaN: not lit or undecodable)
    """
    gc = cv2.structured_light.GrayCodePattern.create(int(projector_wh[0]), int(projector_wh[1]))
    gc.setWhiteThreshold(int(white_threshold))
    gc.setBlackThreshold(int(black_threshold))
    h, w = pose.white.shape
    out = np.full((h, w, 2), np.nan, np.float32)
    lit = pose.white.astype(np.int16) - pose.black.astype(np.int16) > black_threshold
    rows, cols = np.nonzero(mask & lit)
    images = pose.patterns
    get = gc.getProjPixel
    for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
        err, pix = get(images, c, r)
        if not err:
            out[r, c] = pix
    return out


def decode_view(
    pose: SessionPose,
    camera_uv: np.ndarray,
    cols: int,
    projector_wh: tuple[int, int],
    *,
    white_threshold: int = WHITE_THRESHOLD,
    black_threshold: int = BLACK_THRESHOLD,
) -> DecodedView:
    """Corners of one pose in projector pixels by local homographies.

    Parameters
    ----------
    pose : the pose's captures
    camera_uv : (N, 2) float64 the detected chessboard corners, camera pixels, board order
    cols : corners per board row
    projector_wh : the projector's resolution
    """
    h, w = pose.white.shape
    half = int(np.clip(round(0.8 * _spacing(camera_uv, cols)), 4, 40))
    mask = np.zeros((h, w), bool)
    centres = np.rint(camera_uv).astype(int)
    for c, r in centres:
        mask[max(r - half, 0) : r + half + 1, max(c - half, 0) : c + half + 1] = True
    proj = decode_pixels(pose, mask, projector_wh, white_threshold=white_threshold,
                         black_threshold=black_threshold)  # fmt: skip
    out = np.full(camera_uv.shape, np.nan)
    inliers = np.zeros(len(camera_uv), int)
    for k, ((c, r), uv) in enumerate(zip(centres, camera_uv, strict=True)):
        r0, c0 = max(r - half, 0), max(c - half, 0)
        patch = proj[r0 : r + half + 1, c0 : c + half + 1]
        ok = np.isfinite(patch[..., 0])
        if ok.sum() < MIN_PATCH_PIXELS:
            continue
        rr, cc = np.nonzero(ok)
        src = np.stack([cc + c0, rr + r0], 1).astype(np.float64)
        dst = patch[ok].astype(np.float64)
        hom, used = cv2.findHomography(src, dst, cv2.RANSAC, RANSAC_PX)
        if hom is None or used is None:
            continue
        good = used.ravel().astype(bool)
        if good.sum() < MIN_PATCH_PIXELS or not _surrounds(src[good], uv):
            continue
        # refit on the inliers only (least squares), then map the corner
        hom, _ = cv2.findHomography(src[good], dst[good], 0)
        if hom is None:
            continue
        out[k] = cv2.perspectiveTransform(uv[None, None].astype(np.float64), hom)[0, 0]
        inliers[k] = int(good.sum())
    ok_all = np.isfinite(proj[..., 0]) & mask
    rr, cc = np.nonzero(ok_all)
    decoded = np.column_stack([cc, rr, proj[rr, cc, 0], proj[rr, cc, 1]]).astype(np.float64)
    return DecodedView(pose.index, np.asarray(camera_uv, float), out, inliers, half, decoded)


def _surrounds(src: np.ndarray, uv: np.ndarray) -> bool:
    """The support pixels lie on both sides of the corner (no extrapolation)."""
    d = src - uv
    quad = (d[:, 0] > 0).astype(int) * 2 + (d[:, 1] > 0).astype(int)
    counts = np.bincount(quad, minlength=4)
    return int((counts >= 4).sum()) >= 2 and (
        (counts[0] >= 4 and counts[3] >= 4) or (counts[1] >= 4 and counts[2] >= 4)
    )


def global_homography_corners(view: DecodedView) -> np.ndarray:
    """Baseline: one homography per view from all decoded pixels → (N, 2) projector corners."""
    out = np.full(view.camera_uv.shape, np.nan)
    if len(view.decoded) < 4 * MIN_PATCH_PIXELS:
        return out
    hom, _ = cv2.findHomography(view.decoded[:, :2], view.decoded[:, 2:], cv2.RANSAC,
                                   3.0 * RANSAC_PX)  # fmt: skip
    if hom is None:
        return out
    mapped = cv2.perspectiveTransform(view.camera_uv[None].astype(np.float64), hom)[0]
    out[view.valid] = mapped[view.valid]
    return out
