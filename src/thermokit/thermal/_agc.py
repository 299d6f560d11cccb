"""Automatic gain control: thermal images (uint8, uint16 counts, float °C) to 8-bit display.

Methods
-------
``minmax``
    Linear stretch of the frame's min … max to 0 … 255.
``percentile``
    Linear stretch of the ``low_pct`` … ``high_pct`` percentiles (robust to hot pixels).
    When both percentiles are equal (a mostly flat frame) the full min … max is used.
``histeq``
    Histogram equalisation from the full-precision histogram (every distinct value is its
    own bin, so 16-bit and float images are not cast to 8 bit first); identical to
    ``cv2.equalizeHist`` on uint8 input.
``clahe``
    Percentile stretch to 8 bit, then ``cv2.createCLAHE`` (contrast-limited adaptive
    histogram equalisation).

A fixed ``range_=(lo, hi)`` in the image's own units (counts, °C, grey levels) replaces the
per-frame range of the linear methods and of ``clahe``; for ``histeq`` it clips the values
before equalising. Non-finite pixels (NaN, ±inf) are "no data": they are ignored when the
range is estimated and mapped to 0. A constant frame (all valid pixels equal, no fixed
range) maps to mid-grey 128 instead of dividing by zero; a frame without any valid pixel
maps to all zeros.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, cast

import cv2
import numpy as np

from thermokit._check import check_image, check_positive
from thermokit._errors import InvalidInputError

METHODS = ("minmax", "percentile", "histeq", "clahe")
MID_GREY = 128

Range = tuple[float, float]


def _check_method(method: str) -> str:
    if method not in METHODS:
        raise InvalidInputError(f"unknown AGC method {method!r}: expected one of {list(METHODS)}")
    return method


def _check_percentiles(low_pct: float, high_pct: float) -> tuple[float, float]:
    lo, hi = float(low_pct), float(high_pct)
    if not (0.0 <= lo < hi <= 100.0):
        raise InvalidInputError(
            f"percentiles must satisfy 0 <= low_pct < high_pct <= 100, got {low_pct}, {high_pct}"
        )
    return lo, hi


def check_range(range_: object, name: str = "range_") -> Range:
    """A (lo, hi) pair of finite floats with lo < hi (image units)."""
    try:
        # Anything that is not an iterable of numbers raises TypeError/ValueError right here.
        lo, hi = (float(v) for v in cast(Iterable[Any], range_))
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{name} must be a pair (lo, hi) of numbers, got {range_!r}"
        ) from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InvalidInputError(f"{name} must be finite with lo < hi, got ({lo}, {hi})")
    return lo, hi


def _check_clahe(clip_limit: float, tile_grid: int) -> tuple[float, int]:
    clip = check_positive(clip_limit, "clip_limit")
    if isinstance(tile_grid, bool) or not isinstance(tile_grid, int | np.integer) or tile_grid < 1:
        raise InvalidInputError(f"tile_grid must be an int >= 1, got {tile_grid!r}")
    return clip, int(tile_grid)


def _valid_mask(image: np.ndarray) -> np.ndarray | None:
    """(H, W) bool of finite pixels, or None when every pixel is valid (integer images)."""
    if image.dtype.kind != "f":
        return None
    valid = np.isfinite(image)
    return None if bool(valid.all()) else valid


def _valid_values(image: np.ndarray, valid: np.ndarray | None) -> np.ndarray:
    return image.ravel() if valid is None else image[valid]


def _frame_range(values: np.ndarray, method: str, low_pct: float, high_pct: float) -> Range:
    """Range of non-empty valid values: min/max or percentiles (falling back to min/max)."""
    vmin, vmax = float(values.min()), float(values.max())
    if method == "minmax":
        return vmin, vmax
    lo, hi = (float(v) for v in np.percentile(values, [low_pct, high_pct]))
    if hi <= lo:
        return vmin, vmax
    return lo, hi


def _stretch(image: np.ndarray, valid: np.ndarray | None, lo: float, hi: float) -> np.ndarray:
    """Linear map lo -> 0, hi -> 255 (rounded, clipped); constant range -> mid-grey."""
    if hi <= lo:
        out = np.full(image.shape, MID_GREY, dtype=np.uint8)
    else:
        with np.errstate(invalid="ignore"):  # NaN pixels are overwritten below
            scaled = (image.astype(np.float64) - lo) * 255.0 / (hi - lo)
            out = np.clip(np.rint(scaled), 0, 255).astype(np.uint8)
    if valid is not None:
        out[~valid] = 0
    return out


def _equalize(image: np.ndarray, valid: np.ndarray | None, range_: Range | None) -> np.ndarray:
    """Histogram equalisation with OpenCV's formula on the exact values (no 8-bit cast)."""
    values = _valid_values(image, valid)
    if range_ is not None:
        values = np.clip(values.astype(np.float64), *range_)
    distinct, inverse, counts = np.unique(values, return_inverse=True, return_counts=True)
    if distinct.size == 1:
        return _stretch(image, valid, 0.0, 0.0)
    if image.dtype == np.uint8 and valid is None:
        u8 = image if range_ is None else values.reshape(image.shape).astype(np.uint8)
        return cv2.equalizeHist(np.ascontiguousarray(u8))
    # cv2.equalizeHist: lut[v] = round((cdf[v] - cdf[min]) * 255 / (N - cdf[min])), float32.
    cdf = np.cumsum(counts)
    scale = np.float32(255.0) / np.float32(values.size - counts[0])
    lut = np.rint((cdf - counts[0]).astype(np.float32) * scale).astype(np.uint8)
    out = np.zeros(image.shape, dtype=np.uint8)
    if valid is None:
        out[...] = lut[inverse].reshape(image.shape)
    else:
        out[valid] = lut[inverse]
    return out


def _clahe(
    u8: np.ndarray, valid: np.ndarray | None, clip_limit: float, tile_grid: int
) -> np.ndarray:
    out = cv2.createCLAHE(clipLimit=clip_limit, tileGridSize=(tile_grid, tile_grid)).apply(u8)
    if valid is not None:
        out[~valid] = 0
    return out


def auto_range(
    image: np.ndarray,
    method: str = "percentile",
    *,
    low_pct: float = 1.0,
    high_pct: float = 99.0,
) -> Range:
    """The (lo, hi) range the linear AGC methods would use for this frame.

    Parameters
    ----------
    image : (H, W) uint8, uint16 or float32/64, image units
        Non-finite pixels are ignored.
    method : {"minmax", "percentile", "clahe"}
        ``clahe`` uses the percentile range for its stretch. ``histeq`` has no linear range.
    low_pct, high_pct : float
        Percentiles for ``percentile`` / ``clahe``.

    Returns
    -------
    (lo, hi) : tuple of float, image units
        lo == hi for a constant frame.
    """
    image = check_image(image)
    _check_method(method)
    if method == "histeq":
        raise InvalidInputError(
            "histeq maps values non-linearly and has no (lo, hi) range: use minmax or percentile"
        )
    low_pct, high_pct = _check_percentiles(low_pct, high_pct)
    values = _valid_values(image, _valid_mask(image))
    if values.size == 0:
        raise InvalidInputError("image has no finite pixel: there is no range to estimate")
    return _frame_range(values, method, low_pct, high_pct)


def _agc_checked(
    image: np.ndarray,
    method: str,
    low_pct: float,
    high_pct: float,
    range_: Range | None,
    clip_limit: float,
    tile_grid: int,
) -> tuple[np.ndarray, Range | None]:
    """AGC on validated input; also returns the linear range used (None for histeq / no data)."""
    valid = _valid_mask(image)
    values = _valid_values(image, valid)
    if values.size == 0:
        return np.zeros(image.shape, dtype=np.uint8), None
    if method == "histeq":
        return _equalize(image, valid, range_), None
    lo_hi = range_ if range_ is not None else _frame_range(values, method, low_pct, high_pct)
    out = _stretch(image, valid, *lo_hi)
    if method == "clahe":
        out = _clahe(out, valid, clip_limit, tile_grid)
    return out, lo_hi


def agc(
    image: np.ndarray,
    method: str = "percentile",
    *,
    low_pct: float = 1.0,
    high_pct: float = 99.0,
    range_: tuple[float, float] | None = None,
    clip_limit: float = 2.0,
    tile_grid: int = 8,
) -> np.ndarray:
    """Map a thermal image to 8 bit for display (see the module docstring for the methods).

    Parameters
    ----------
    image : (H, W) uint8, uint16 or float32/64, image units (grey levels, counts or °C)
    method : {"minmax", "percentile", "histeq", "clahe"}
    low_pct, high_pct : float
        Percentiles (0 … 100) for ``percentile`` and ``clahe``.
    range_ : (lo, hi) or None
        Fixed range in the image's units, lo < hi; overrides the per-frame range.
    clip_limit, tile_grid : float, int
        CLAHE contrast limit and tiles per side (``clahe`` only).

    Returns
    -------
    (H, W) uint8
        0 … 255; non-finite pixels are 0, a constant frame is 128.
    """
    image = check_image(image)
    _check_method(method)
    low_pct, high_pct = _check_percentiles(low_pct, high_pct)
    fixed = None if range_ is None else check_range(range_)
    clip_limit, tile_grid = _check_clahe(clip_limit, tile_grid)
    return _agc_checked(image, method, low_pct, high_pct, fixed, clip_limit, tile_grid)[0]


class Agc:
    """AGC stage: ``__call__(image) -> (H, W) uint8``, with optional temporal smoothing.

    Like a camera's AGC, the automatic range can follow the scene slowly instead of
    jumping every frame: with ``smoothing`` = α, the range used for frame t is
    ``α · range(t−1) + (1 − α) · range_of_frame(t)`` (the first frame uses its own range).
    Frames without valid pixels give zeros and leave the state unchanged.

    Parameters
    ----------
    method, low_pct, high_pct, range_, clip_limit, tile_grid
        As in :func:`agc`.
    smoothing : float
        α in [0, 1); 0 = no smoothing. Only for an automatic range of ``minmax``,
        ``percentile`` or ``clahe``.
    """

    def __init__(
        self,
        method: str = "percentile",
        *,
        low_pct: float = 1.0,
        high_pct: float = 99.0,
        range_: tuple[float, float] | None = None,
        smoothing: float = 0.0,
        clip_limit: float = 2.0,
        tile_grid: int = 8,
    ) -> None:
        self._method = _check_method(method)
        self._low_pct, self._high_pct = _check_percentiles(low_pct, high_pct)
        self._range = None if range_ is None else check_range(range_)
        self._clip_limit, self._tile_grid = _check_clahe(clip_limit, tile_grid)
        alpha = float(smoothing)
        if not 0.0 <= alpha < 1.0:
            raise InvalidInputError(f"smoothing must be in [0, 1), got {smoothing!r}")
        if alpha > 0 and (method == "histeq" or self._range is not None):
            raise InvalidInputError(
                "smoothing applies to the automatic range of minmax / percentile / clahe: "
                "it has no effect with histeq or a fixed range_, leave it at 0"
            )
        self._smoothing = alpha
        self._state: Range | None = None
        self._last_range: Range | None = None

    @property
    def last_range(self) -> tuple[float, float] | None:
        """(lo, hi) in image units used for the last frame (None before one / for histeq)."""
        return self._last_range

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """Map ``image`` : (H, W) uint8, uint16 or float32/64 -> (H, W) uint8 (see :func:`agc`)."""
        image = check_image(image)
        fixed = self._range
        if fixed is None and self._smoothing > 0:
            valid = _valid_mask(image)
            values = _valid_values(image, valid)
            if values.size == 0:
                self._last_range = None
                return np.zeros(image.shape, dtype=np.uint8)
            lo, hi = _frame_range(values, self._method, self._low_pct, self._high_pct)
            if self._state is not None:
                a = self._smoothing
                lo = a * self._state[0] + (1.0 - a) * lo
                hi = a * self._state[1] + (1.0 - a) * hi
            self._state = (lo, hi)
            fixed = (lo, hi)
        out, used = _agc_checked(
            image,
            self._method,
            self._low_pct,
            self._high_pct,
            fixed,
            self._clip_limit,
            self._tile_grid,
        )
        self._last_range = used
        return out
