"""Image stabilisation against a reference frame: one plane's homography, or the camera's rotation.

A camera on a mast shakes in the wind; a fixed ground-plane homography (pixels → site metres)
is only right for the image it was calibrated on. :class:`Stabilizer` maps every frame back
onto a *reference* frame:

1. Corners of the reference (``cv2.goodFeaturesToTrack`` on the plane's region, once per
   reference) are followed into the current frame with pyramidal Lucas-Kanade, starting from
   where the previous frame's map puts them (so a gust needs no deep pyramid), on images
   reduced to about 320 px width with local contrast (CLAHE) brought up.
2. A robust fit maps the current frame's pixels to the reference's — corners lost behind a
   passing car are outliers: a homography of the plane (``cv2.findHomography``, MAGSAC++,
   then least squares on the inliers), or, in ``rotation`` mode for scenes far away
   (beyond ~50 m, where a mast's sway is a pure rotation), the rotation R with
   H = K R K⁻¹ (3 parameters instead of 8: Kabsch on the inlier bearings).
3. The frame is warped into the reference (``cv2.warpPerspective``) when asked.

The reference is refreshed — the current frame becomes the new reference, chained to the
first so that the output stays in the first reference's pixels — when too many of its
corners are lost (parked cars come and go, the light changes) or when the map has drifted
far from it. A frame whose map cannot be found (a gust blurs it, too few inliers) keeps the
last good map, is counted in :attr:`Stabilizer.failed` and says so in ``ok``.

Images must be undistorted (a homography maps lines to lines); thermal images of any dtype
are brought to 8 bit with the reference frame's own percentile range, so that the
frame-to-frame AGC of a camera does not change the images the flow compares.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from thermokit._check import check_image
from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera

_MODES = ("homography", "rotation")
# Local contrast: thermal scenes hold a few hot objects and a faint background texture; a
# global stretch leaves the texture at a few grey levels, CLAHE brings it up for the corners.
_CLAHE = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8))
# Flow: 11 px windows, 2 pyramid levels above the start guess (the previous frame's map), so
# that a gust of ~10 px between frames is followed; chosen on the parking seed 1 (bench).
_LK_WINDOW = (11, 11)
_LK_LEVELS = 2
_LK_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.01)
#: The flow runs on images about this wide (``downscale`` None): sub-pixel flow on 600
#: corners there gives ~0.05 px maps at 320 px and at 1 MP alike (bench_stabilize).
_WORK_WIDTH_PX = 320
_ROBUST = cv2.RANSAC


@dataclass(frozen=True)
class Stabilized:
    """What :meth:`Stabilizer.update` returns for one frame.

    Attributes
    ----------
    ref_from_frame : (3, 3) float64
        Maps this frame's pixels to the (first) reference frame's pixels.
    image : ndarray or None
        The frame warped into the reference (same dtype and size as the input); None when
        the stabiliser was made with ``warp=False``.
    inliers : int
        Corners that agree with the map (0 when the frame failed).
    ok : bool
        False: no map could be found for this frame; ``ref_from_frame`` is the last good one.
    refreshed : bool
        The reference was refreshed at this frame (it is the new reference).
    """

    ref_from_frame: np.ndarray
    image: np.ndarray | None
    inliers: int
    ok: bool
    refreshed: bool


class Stabilizer:
    """Maps every frame of a shaking camera onto a reference frame (see the module docstring).

    Parameters
    ----------
    mode : {"homography", "rotation"}
        ``homography``: one plane (give its region as ``mask``; e.g. the parking lot);
        ``rotation``: the whole image of a scene far away, the map constrained to a rotation
        of ``camera``.
    camera : PinholeCamera, optional
        The (undistorted) camera; needed for ``rotation``. Its distortion is ignored: pass
        undistorted images.
    mask : (H, W) bool, optional
        Where corners may be taken in the reference (the plane's region); default: the
        whole image.
    max_corners : int
        Corners per reference.
    downscale : int or None
        The flow runs on images reduced by this factor (the map is returned in full-size
        pixels); None: to about 320 px width (1 for 320 × 240, 4 for 1280 × 800).
    ransac_px : float
        Inlier threshold, full-size pixels.
    min_inliers : int
        Fewer inliers: the frame fails (``ok`` False, the last map is kept).
    refresh_fraction : float
        Refresh the reference when the inliers fall below this fraction of those of the
        first frame matched to it.
    refresh_shift_px : float
        Refresh the reference when the map moves the image centre by more than this.
    warp : bool
        Return the warped image (default); False: only the map (the caller maps points).

    Attributes
    ----------
    frames, failed, refreshes : int
        Frames seen; frames without a map; reference refreshes.

    Examples
    --------
    A textured frame and the same frame shifted by (2.5, −1.5) px come back aligned:

    >>> import cv2, numpy as np
    >>> from thermokit.stabilize import Stabilizer
    >>> rng = np.random.default_rng(1)
    >>> ref = cv2.GaussianBlur(rng.uniform(0, 255, (240, 320)).astype(np.float32), (0, 0), 2)
    >>> shifted = cv2.warpAffine(ref, np.float32([[1, 0, 2.5], [0, 1, -1.5]]), (320, 240))
    >>> stab = Stabilizer()
    >>> _ = stab.update(ref)
    >>> out = stab.update(shifted)
    >>> np.round(out.ref_from_frame[:2, 2], 1).tolist(), out.ok
    ([-2.5, 1.5], True)
    """

    def __init__(
        self,
        *,
        mode: Literal["homography", "rotation"] = "homography",
        camera: PinholeCamera | None = None,
        mask: np.ndarray | None = None,
        max_corners: int = 600,
        downscale: int | None = None,
        ransac_px: float = 1.0,
        min_inliers: int = 30,
        refresh_fraction: float = 0.5,
        refresh_shift_px: float = 40.0,
        warp: bool = True,
    ) -> None:
        if mode not in _MODES:
            raise InvalidInputError(f"mode must be one of {', '.join(_MODES)}, got {mode!r}")
        if mode == "rotation" and not isinstance(camera, PinholeCamera):
            raise InvalidInputError(
                "mode='rotation' needs the (undistorted) camera: pass camera=PinholeCamera(...)"
            )
        if int(max_corners) < 8 or int(min_inliers) < 4 or int(min_inliers) > int(max_corners):
            raise InvalidInputError(
                "max_corners must be >= 8 and min_inliers in [4, max_corners]; got "
                f"{max_corners}, {min_inliers}"
            )
        if downscale is not None and (isinstance(downscale, bool) or int(downscale) < 1):
            raise InvalidInputError(f"downscale must be an int >= 1 or None, got {downscale!r}")
        if not ransac_px > 0 or not 0.0 < refresh_fraction < 1.0 or not refresh_shift_px > 0:
            raise InvalidInputError(
                "ransac_px and refresh_shift_px must be > 0 and refresh_fraction in (0, 1); got "
                f"{ransac_px}, {refresh_shift_px}, {refresh_fraction}"
            )
        self.mode = mode
        self.camera = camera
        self.mask = None if mask is None else np.asarray(mask, bool)
        self.max_corners = int(max_corners)
        self.downscale = None if downscale is None else int(downscale)
        self.ransac_px = float(ransac_px)
        self.min_inliers = int(min_inliers)
        self.refresh_fraction = float(refresh_fraction)
        self.refresh_shift_px = float(refresh_shift_px)
        self.warp = bool(warp)
        self.reset()

    def reset(self) -> None:
        """Forget the reference and the counters."""
        self._ref: _Reference | None = None
        self._ref_inliers: int | None = None
        self._anchor_from_ref = np.eye(3)
        self._ref_from_prev = np.eye(3)
        self._shape: tuple[int, int] | None = None
        self.frames = 0
        self.failed = 0
        self.refreshes = 0

    def update(self, image: np.ndarray) -> Stabilized:
        """Map one frame onto the reference; the first frame becomes the reference.

        Parameters
        ----------
        image : (H, W) array (uint8, uint16, float °C) or (H, W, 3) uint8 RGB
            An undistorted frame of the camera; every frame the same size.

        Raises
        ------
        InvalidInputError
            Not an image, a size other than the first frame's, a mask of another size.
        """
        img = check_image(image, "image", channels=(1, 3))
        shape = img.shape[:2]
        if self._shape is None:
            if self.mask is not None and self.mask.shape != shape:
                raise InvalidInputError(
                    f"mask has shape {self.mask.shape}, the frames {shape}: make the plane "
                    "mask at the frames' size"
                )
            if self.camera is not None and self.camera.resolution_wh != (shape[1], shape[0]):
                raise InvalidInputError(
                    f"camera is {self.camera.resolution_wh[0]}x{self.camera.resolution_wh[1]}, "
                    f"the frames {shape[1]}x{shape[0]}"
                )
            self._shape = (int(shape[0]), int(shape[1]))
        elif shape != self._shape:
            raise InvalidInputError(
                f"frame is {shape[1]}x{shape[0]}, the stabiliser's frames "
                f"{self._shape[1]}x{self._shape[0]}: one stabiliser per camera and size"
            )
        self.frames += 1
        if self._ref is None:
            self._ref = self._make_reference(img)
            if self._ref.points.shape[0] < self.min_inliers:
                self.failed += 1
                self._ref = None
                return self._result(img, np.eye(3), 0, ok=False, refreshed=False)
            return self._result(img, np.eye(3), self._ref.points.shape[0], True, True)
        ref = self._ref
        gray = ref.to_small(img)
        found = self._track(ref, gray)
        if found is None:
            self.failed += 1
            return self._result(img, self._anchor_from_ref @ self._ref_from_prev, 0, False, False)
        ref_from_cur, inliers = found
        self._ref_from_prev = ref_from_cur
        anchor_from_cur = self._anchor_from_ref @ ref_from_cur
        refreshed = False
        if self._ref_inliers is None:  # the reference's first match sets what "many" means
            self._ref_inliers = inliers
        if inliers < self.refresh_fraction * self._ref_inliers or self._shift(ref_from_cur):
            new_ref = self._make_reference(img)
            if new_ref.points.shape[0] >= self.min_inliers:
                self._ref, self._anchor_from_ref = new_ref, anchor_from_cur
                self._ref_from_prev = np.eye(3)
                self._ref_inliers = None
                self.refreshes += 1
                refreshed = True
        return self._result(img, anchor_from_cur, inliers, True, refreshed)

    # -- internals ----------------------------------------------------------------------
    def _scale(self) -> int:
        if self.downscale is not None:
            return self.downscale
        assert self._shape is not None
        return max(1, self._shape[1] // _WORK_WIDTH_PX)

    def _make_reference(self, img: np.ndarray) -> _Reference:
        return _Reference.build(img, self._scale(), self.mask, self.max_corners)

    def _track(self, ref: _Reference, gray: np.ndarray) -> tuple[np.ndarray, int] | None:
        d = ref.scale
        s, s_inv = np.diag([1.0 / d, 1.0 / d, 1.0]), np.diag([float(d), float(d), 1.0])
        cur_from_ref = s @ np.linalg.inv(self._ref_from_prev) @ s_inv  # small-image pixels
        p0 = ref.points
        guess = cv2.perspectiveTransform(p0.reshape(-1, 1, 2), cur_from_ref)
        p1, st, _ = cv2.calcOpticalFlowPyrLK(
            ref.image, gray, p0.reshape(-1, 1, 2), guess.copy(), winSize=_LK_WINDOW,
            maxLevel=_LK_LEVELS, flags=cv2.OPTFLOW_USE_INITIAL_FLOW, criteria=_LK_CRITERIA,
        )  # fmt: skip
        good = st.ravel() == 1
        if np.count_nonzero(good) < self.min_inliers:
            return None
        src = p1.reshape(-1, 2)[good] * d  # current frame, full-size pixels
        dst = p0[good] * d  # reference
        h, inl = cv2.findHomography(src, dst, _ROBUST, self.ransac_px)
        if h is None or inl is None or int(inl.sum()) < self.min_inliers:
            return None
        keep = inl.ravel().astype(bool)
        if self.mode == "rotation":
            assert self.camera is not None
            h = _rotation_homography(self.camera, src[keep], dst[keep])
        else:
            h, _ = cv2.findHomography(src[keep], dst[keep], 0)  # least squares on the inliers
        if h is None or not np.isfinite(h).all() or abs(h[2, 2]) < 1e-12:
            return None
        return np.asarray(h / h[2, 2], np.float64), int(keep.sum())

    def _shift(self, ref_from_cur: np.ndarray) -> bool:
        assert self._shape is not None
        h, w = self._shape
        c = np.array([[[(w - 1) / 2.0, (h - 1) / 2.0]]])
        moved = cv2.perspectiveTransform(c, ref_from_cur)
        return bool(np.linalg.norm(moved - c) > self.refresh_shift_px)

    def _result(
        self, img: np.ndarray, anchor_from_cur: np.ndarray, inliers: int, ok: bool, refreshed: bool
    ) -> Stabilized:
        warped = None
        if self.warp:
            h, w = img.shape[:2]
            warped = cv2.warpPerspective(img, anchor_from_cur, (w, h), flags=cv2.INTER_LINEAR)
        return Stabilized(anchor_from_cur.copy(), warped, int(inliers), ok, refreshed)


@dataclass(frozen=True)
class _Reference:
    """A reference frame: its 8-bit (downscaled) image, corners and grey-level range."""

    image: np.ndarray
    points: np.ndarray  # (N, 2) float32, downscaled pixels
    scale: int
    lo: float
    hi: float

    @classmethod
    def build(
        cls, img: np.ndarray, scale: int, mask: np.ndarray | None, max_corners: int
    ) -> _Reference:
        grey = _grey(img)
        finite = np.isfinite(grey)
        lo, hi = (
            (float(np.percentile(grey[finite], 1.0)), float(np.percentile(grey[finite], 99.0)))
            if finite.any()
            else (0.0, 1.0)
        )
        if hi <= lo:
            hi = lo + 1.0
        ref = cls(np.zeros((1, 1), np.uint8), np.zeros((0, 2), np.float32), scale, lo, hi)
        small = ref.to_small(img)
        small_mask = None
        if mask is not None:
            small_mask = cv2.resize(
                mask.astype(np.uint8), (small.shape[1], small.shape[0]),
                interpolation=cv2.INTER_NEAREST,
            )  # fmt: skip
        pts = cv2.goodFeaturesToTrack(
            small, maxCorners=max_corners, qualityLevel=0.001, minDistance=4.0,
            blockSize=5, mask=small_mask,
        )  # fmt: skip
        points = np.zeros((0, 2), np.float32) if pts is None else pts.reshape(-1, 2)
        if len(points):
            crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.01)
            points = cv2.cornerSubPix(small, points.reshape(-1, 1, 2), (3, 3), (-1, -1), crit)
            points = points.reshape(-1, 2).astype(np.float32)
        return cls(small, points, scale, lo, hi)

    def to_small(self, img: np.ndarray) -> np.ndarray:
        """The frame as 8 bit with the reference's range, reduced by :attr:`scale`."""
        grey = _grey(img)
        if self.scale != 1:
            h, w = grey.shape
            grey = cv2.resize(
                grey, (w // self.scale, h // self.scale), interpolation=cv2.INTER_AREA
            )
        alpha = 255.0 / (self.hi - self.lo)
        g = (grey.astype(np.float32) - np.float32(self.lo)) * np.float32(alpha)
        g8 = np.clip(np.nan_to_num(g, nan=0.0), 0, 255).astype(np.uint8)
        return _CLAHE.apply(g8)


def _grey(img: np.ndarray) -> np.ndarray:
    if img.ndim == 3:
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    return img


def _rotation_homography(camera: PinholeCamera, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """H = K R K⁻¹ with R from the bearings of matched pixels (Kabsch, reference ← current)."""
    k = np.asarray(camera.K, np.float64)
    k_inv = np.linalg.inv(k)
    a = np.c_[src, np.ones(len(src))] @ k_inv.T
    b = np.c_[dst, np.ones(len(dst))] @ k_inv.T
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    u, _, vt = np.linalg.svd(b.T @ a)
    r = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt  # b ≈ R a
    return k @ r @ k_inv
