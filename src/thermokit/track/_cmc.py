"""Global camera-motion compensation (CMC) between consecutive frames of one moving camera.

BoT-SORT's ``GMC`` (sparse optical flow variant): corners of the previous frame
(``cv2.goodFeaturesToTrack``) followed into the current one (pyramidal Lucas-Kanade), and a
robust (RANSAC) fit of a similarity, affine or homography map previous -> current. The map is
given to :meth:`ByteTrack.update(..., warp=...) <thermokit.track.ByteTrack.update>`, which
moves the Kalman states by it before association.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.thermal import agc

_MODELS = ("similarity", "affine", "homography")


def to_gray8(image: np.ndarray) -> np.ndarray:
    """Any grey (°C, counts, 8/16-bit) or RGB image -> uint8 grey, 1–99 % stretched.

    The stretch is :func:`thermokit.thermal.agc` (percentile); NaN / inf pixels (invalid
    sensor areas) become 0.
    """
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = cv2.cvtColor(img[:, :, :3].astype(np.float32), cv2.COLOR_RGB2GRAY)
    if img.ndim != 2 or img.size == 0:
        raise InvalidInputError(
            f"camera motion needs a 2-D grey or (H, W, 3) colour image, got shape {img.shape}"
        )
    if img.dtype == np.uint8:
        return img
    if img.dtype not in (np.uint16, np.float32, np.float64):
        img = img.astype(np.float32)
    return agc(img, "percentile", low_pct=1.0, high_pct=99.0)


class CameraMotion:
    """Frame-to-frame camera motion from sparse optical flow (BoT-SORT's GMC).

    Parameters
    ----------
    model : {"similarity", "affine", "homography"}
        Map fitted: rotation + uniform scale + shift (``cv2.estimateAffinePartial2D``, the
        default: a camera that pans, rolls and zooms over distant ground), general affine
        (BoT-SORT's ``sparseOptFlow``) or a homography (a low, tilted camera over flat ground).
    max_corners : int
        Corners tracked per frame (``cv2.goodFeaturesToTrack``).
    quality : float
        Corner quality level relative to the best corner.
    min_distance : float
        Minimum distance between corners in pixels (of the downscaled image).
    downscale : int
        Images are reduced by this factor before the flow (BoT-SORT: 2); the map is returned
        in full-resolution pixels.
    ransac_px : float
        RANSAC inlier threshold in full-resolution pixels.
    min_inliers : int
        Fewer inliers than this: the frame is counted as failed and the identity returned.

    Attributes
    ----------
    frames : int
        Images seen.
    failed : int
        Frames (after the first) whose motion could not be estimated (too few corners or
        inliers, a size change); the identity was returned for them.

    Examples
    --------
    A textured frame shifted by (3, -2) pixels:

    >>> import numpy as np
    >>> from thermokit.track import CameraMotion
    >>> rng = np.random.default_rng(0)
    >>> import cv2
    >>> base = cv2.GaussianBlur(rng.uniform(0, 255, (240, 320)).astype(np.float32), (0, 0), 2)
    >>> moved = cv2.warpAffine(base, np.float32([[1, 0, 3], [0, 1, -2]]), (320, 240))
    >>> cmc = CameraMotion(downscale=1)
    >>> _ = cmc.estimate(base)
    >>> np.round(cmc.estimate(moved)[:2, 2], 1).tolist()
    [3.0, -2.0]
    """

    def __init__(
        self,
        *,
        model: Literal["similarity", "affine", "homography"] = "similarity",
        max_corners: int = 1000,
        quality: float = 0.01,
        min_distance: float = 1.0,
        downscale: int = 2,
        ransac_px: float = 3.0,
        min_inliers: int = 8,
    ) -> None:
        if model not in _MODELS:
            raise InvalidInputError(f"model must be one of {_MODELS}, got {model!r}")
        if int(downscale) < 1 or int(max_corners) < 4 or int(min_inliers) < 3:
            raise InvalidInputError(
                "downscale must be >= 1, max_corners >= 4 and min_inliers >= 3; got "
                f"{downscale}, {max_corners}, {min_inliers}"
            )
        if not 0.0 < quality < 1.0 or ransac_px <= 0 or min_distance < 0:
            raise InvalidInputError(
                f"quality must be in (0, 1), ransac_px > 0 and min_distance >= 0; got "
                f"{quality}, {ransac_px}, {min_distance}"
            )
        self.model = model
        self.max_corners = int(max_corners)
        self.quality = float(quality)
        self.min_distance = float(min_distance)
        self.downscale = int(downscale)
        self.ransac_px = float(ransac_px)
        self.min_inliers = int(min_inliers)
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame and the counters."""
        self._prev: tuple[np.ndarray, np.ndarray | None] | None = None
        self.frames = 0
        self.failed = 0

    def estimate(self, image: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """The (3, 3) map from the previous image's pixels to this one's.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) array
            This frame (any dtype; °C, counts, 8-bit).
        mask : (H, W) bool array, optional
            Where corners may be taken in *this* frame (e.g. False on detected people, who
            move on their own); used for the next call's corners.

        Returns
        -------
        (3, 3) float64
            Identity for the first frame and for frames that fail (counted in ``failed``).
        """
        gray = to_gray8(image)
        d = self.downscale
        small = gray if d == 1 else cv2.resize(gray, (gray.shape[1] // d, gray.shape[0] // d))
        small_mask = None
        if mask is not None:
            m = np.asarray(mask, bool)
            if m.shape != gray.shape:
                raise InvalidInputError(f"mask must have shape {gray.shape}, got {m.shape}")
            small_mask = (m[::d, ::d][: small.shape[0], : small.shape[1]]).astype(np.uint8)
        prev, self._prev = self._prev, (small, small_mask)
        self.frames += 1
        eye = np.eye(3)
        if prev is None:
            return eye
        prev_img, prev_mask = prev
        if prev_img.shape != small.shape:
            self.failed += 1
            return eye
        pts = cv2.goodFeaturesToTrack(
            prev_img,
            maxCorners=self.max_corners,
            qualityLevel=self.quality,
            minDistance=self.min_distance,
            blockSize=3,
            mask=prev_mask,
        )
        if pts is None or len(pts) < self.min_inliers:
            self.failed += 1
            return eye
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(prev_img, small, pts, None)
        ok = status.ravel() == 1
        src, dst = pts[ok].reshape(-1, 2) * d, nxt[ok].reshape(-1, 2) * d
        if len(src) < self.min_inliers:
            self.failed += 1
            return eye
        thr = self.ransac_px
        if self.model == "homography":
            h, inl = cv2.findHomography(src, dst, cv2.RANSAC, thr)
        else:
            fit = (
                cv2.estimateAffinePartial2D if self.model == "similarity" else cv2.estimateAffine2D
            )
            a, inl = fit(src, dst, method=cv2.RANSAC, ransacReprojThreshold=thr)
            h = None if a is None else np.vstack([a, [0.0, 0.0, 1.0]])
        if (
            h is None
            or inl is None
            or int(inl.sum()) < self.min_inliers
            or not np.isfinite(h).all()
        ):
            self.failed += 1
            return eye
        return np.asarray(h, np.float64)
