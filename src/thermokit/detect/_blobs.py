"""The blob stage shared by the pixel detectors: mask -> clean -> components -> split -> filter.

Internal module: its callers (:class:`HotSpotDetector`, :class:`ForegroundDetector`) check
their input; the functions here trust it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.detect._detections import Detections

#: A hook applied to the final detections, returning a keep mask (N,) bool. Used e.g. by a
#: localiser to filter on metric size (height in metres) instead of pixels.
SizeFilter = Callable[[Detections], np.ndarray]


@dataclass(frozen=True)
class BlobConfig:
    """How foreground pixels become person boxes. All sizes are in pixels.

    Parameters
    ----------
    open_px, close_px : int
        Side of the elliptic kernel of the morphological opening (removes speckle) and closing
        (fills gaps inside a body); 0 or 1 disables the step.
    min_area_px, max_area_px : int, int | None
        Accepted foreground pixel count of one blob (``None`` = no upper limit).
    min_height_px, max_height_px : int, int | None
        Accepted box height.
    min_width_px : int
        Minimum box width.
    min_aspect, max_aspect : float
        Accepted height / width of one (split) blob; an upright person is ~2–4.
    split : bool
        Split blobs that look like several people side by side.
    split_max_aspect : float
        Only blobs with height / width below this are split candidates (wide blobs).
    split_valley_ratio : float
        A column of the head profile (height of the topmost pixel per column) is a split
        point when its (smoothed) height is at most this fraction of the lower of the two
        maxima (heads) on either side; 0.85 splits people touching at the shoulders.
    max_parts : int
        At most this many people come out of one blob.
    """

    open_px: int = 3
    close_px: int = 5
    min_area_px: int = 20
    max_area_px: int | None = None
    min_height_px: int = 6
    max_height_px: int | None = None
    min_width_px: int = 2
    min_aspect: float = 0.7
    max_aspect: float = 8.0
    split: bool = True
    split_max_aspect: float = 2.2
    split_valley_ratio: float = 0.85
    max_parts: int = 4

    def __post_init__(self) -> None:
        for name in ("open_px", "close_px", "min_area_px", "min_height_px", "min_width_px"):
            if int(getattr(self, name)) < 0:
                raise InvalidInputError(
                    f"BlobConfig.{name} must be >= 0, got {getattr(self, name)}"
                )
        if not 0 < self.min_aspect <= self.max_aspect:
            raise InvalidInputError(
                f"BlobConfig needs 0 < min_aspect <= max_aspect, got {self.min_aspect}, "
                f"{self.max_aspect}"
            )
        if not 0 < self.split_valley_ratio < 1:
            raise InvalidInputError(
                f"BlobConfig.split_valley_ratio must be in (0, 1), got {self.split_valley_ratio}"
            )
        if self.max_parts < 1:
            raise InvalidInputError(f"BlobConfig.max_parts must be >= 1, got {self.max_parts}")


@dataclass
class Blobs:
    """Blobs as parallel arrays; boxes are inclusive pixel index ranges (column, row)."""

    col0: np.ndarray  # (K,) int64
    row0: np.ndarray
    col1: np.ndarray  # inclusive
    row1: np.ndarray  # inclusive
    area_px: np.ndarray  # (K,) int64
    value_max: np.ndarray  # (K,) float32, in the unit of the value image
    value_mean: np.ndarray  # (K,) float32


def _kernel(size: int) -> np.ndarray | None:
    """Point-symmetric elliptic structuring element of side ``size`` (None for 0 or 1).

    OpenCV's even-sized ellipses are not symmetric (2 × 2 misses a corner); OR-ing the element
    with its 180° rotation makes it so, like the odd sizes.
    """
    if size <= 1:
        return None
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return np.ascontiguousarray(np.bitwise_or(k, k[::-1, ::-1]))


def _open(mask: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Morphological opening that does not move the mask for any kernel size.

    ``cv2.morphologyEx`` erodes and dilates with the same anchor; for an even side the centre
    anchor is off by half a pixel, so both steps shift the same way and an opened rectangle
    comes out one pixel right of and below the input. Dilating with the anchor reflected
    (offsets negated) is the textbook opening: a rectangle larger than the kernel stays where
    it was, whatever the kernel's parity.
    """
    kh, kw = kernel.shape
    eroded = cv2.erode(mask, kernel, anchor=(kw // 2, kh // 2))
    return cv2.dilate(eroded, kernel, anchor=(kw - 1 - kw // 2, kh - 1 - kh // 2))


def _close(mask: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Morphological closing with the same anchor reflection as :func:`_open`."""
    kh, kw = kernel.shape
    dilated = cv2.dilate(mask, kernel, anchor=(kw // 2, kh // 2))
    return cv2.erode(dilated, kernel, anchor=(kw - 1 - kw // 2, kh - 1 - kh // 2))


def clean_mask(
    mask: np.ndarray, config: BlobConfig, *, wrap: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Opening then closing of a (H, W) uint8 0/1 mask; cyclic in columns when ``wrap``.

    Both steps are symmetric (:func:`_open`): no kernel size, odd or even, moves a blob.

    Returns
    -------
    opened : (H, W) uint8
        The mask without speckle: the pixels that are really warm / moving (statistics and
        split evidence come from these).
    closed : (H, W) uint8
        ``opened`` with small gaps filled: defines which pixels belong to one blob.
    """
    k_open, k_close = _kernel(config.open_px), _kernel(config.close_px)
    pad = max(config.open_px, config.close_px) if wrap else 0
    if pad and mask.shape[1] > pad:
        work = np.concatenate([mask[:, -pad:], mask, mask[:, :pad]], axis=1)
    else:
        pad = 0
        work = mask
    opened = work if k_open is None else _open(work, k_open)
    closed = opened if k_close is None else _close(opened, k_close)
    if pad:
        width = mask.shape[1]
        opened = np.ascontiguousarray(opened[:, pad : pad + width])
        closed = np.ascontiguousarray(closed[:, pad : pad + width])
    return opened, closed


def seam_shift(mask: np.ndarray) -> int | None:
    """Column to roll to position 0 so that no blob crosses the seam of a cyclic mask.

    Returns 0 when no blob touches both column 0 and column W - 1, the first empty column
    otherwise, and ``None`` when every column holds foreground (no seam-free cut exists).
    """
    occupied = np.asarray(mask.any(axis=0))
    if not (occupied[0] and occupied[-1]):
        return 0
    empty = np.flatnonzero(~occupied)
    return int(empty[0]) if empty.size else None


def find_blobs(
    closed: np.ndarray, opened: np.ndarray, values: np.ndarray, config: BlobConfig
) -> Blobs:
    """Connected components of a cleaned mask, split and filtered by size.

    Parameters
    ----------
    closed : (H, W) uint8, 0/1
        Blob membership; only valid, finite pixels.
    opened : (H, W) uint8, 0/1
        The really warm pixels (a subset of ``closed``): boxes, areas, statistics and the
        split evidence are taken from them, so gaps filled by the closing do not count.
    values : (H, W) float32 or uint8
        Image the statistics are taken from (°C or AGC levels).
    config : BlobConfig
    """
    # Labels from cv2.connectedComponents and one box per component from the outer contours
    # (RETR_CCOMP top level = every 8-connected component, also those inside holes): on a
    # sparse people mask this is ~4x faster than connectedComponentsWithStats in OpenCV 5.
    _, labels = cv2.connectedComponents(closed, connectivity=8, ltype=cv2.CV_32S)
    contours, hierarchy = cv2.findContours(closed, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    parts: list[tuple[int, int, int, int, int, float, float]] = []
    for contour, link in zip(contours, hierarchy[0] if len(contours) else (), strict=True):
        if link[3] != -1:  # a hole's boundary
            continue
        x, y, w, h = cv2.boundingRect(contour)
        if w * h < config.min_area_px:
            continue
        label = labels[contour[0, 0, 1], contour[0, 0, 0]]
        sub = labels[y : y + h, x : x + w] == label
        sub &= opened[y : y + h, x : x + w].view(bool)
        vals = values[y : y + h, x : x + w]
        for c0, c1 in _split_columns(sub, config):
            part = sub[:, c0:c1].view(np.uint8)
            n_px = cv2.countNonZero(part)
            if n_px < config.min_area_px:
                continue
            q0, r0, pw, ph = cv2.boundingRect(part)
            part = part[r0 : r0 + ph, q0 : q0 + pw]
            pv = vals[r0 : r0 + ph, c0 + q0 : c0 + q0 + pw]
            v_max = cv2.minMaxLoc(pv, part)[1]
            v_mean = cv2.mean(pv, part)[0]
            q0 += c0
            parts.append((x + q0, y + r0, x + q0 + pw - 1, y + r0 + ph - 1, n_px, v_max, v_mean))
    if not parts:
        z = np.zeros(0, np.int64)
        zf = np.zeros(0, np.float32)
        return Blobs(z, z, z, z, z, zf, zf)
    table = np.array(parts, dtype=np.float64)
    col0, row0, col1, row1, area = (table[:, i].astype(np.int64) for i in range(5))
    width, height = col1 - col0 + 1, row1 - row0 + 1
    aspect = height / width
    ok = (
        (area >= config.min_area_px)
        & (height >= config.min_height_px)
        & (width >= config.min_width_px)
        & (aspect >= config.min_aspect)
        & (aspect <= config.max_aspect)
    )
    if config.max_area_px is not None:
        ok &= area <= config.max_area_px
    if config.max_height_px is not None:
        ok &= height <= config.max_height_px
    return Blobs(
        col0[ok],
        row0[ok],
        col1[ok],
        row1[ok],
        area[ok],
        table[ok, 5].astype(np.float32),
        table[ok, 6].astype(np.float32),
    )


def _split_columns(sub: np.ndarray, config: BlobConfig) -> list[tuple[int, int]]:
    """Column ranges [c0, c1) of the people in one blob (a single range when not split).

    Evidence is the *head profile*: for each column, the height of the topmost foreground
    pixel above the blob's bottom row. People standing side by side give one maximum per head
    with a dip (neck / shoulder gap) between them; a single person's profile has one maximum
    (legs apart or arms out do not raise a second one). Rows below the head do not matter, so
    a gap between the legs never causes a split.
    """
    h, w = sub.shape
    if not config.split or config.max_parts == 1 or h / w >= config.split_max_aspect:
        return [(0, w)]
    profile = np.where(sub.any(axis=0), h - np.argmax(sub, axis=0), 0).astype(np.float64)
    ranges = [(0, w)]
    out: list[tuple[int, int]] = []
    while ranges:
        c0, c1 = ranges.pop()
        if len(out) + len(ranges) + 1 >= config.max_parts:
            out.append((c0, c1))
            continue
        cut = _valley(profile[c0:c1], h, config)
        if cut is None:
            out.append((c0, c1))
        else:
            ranges.extend([(c0, c0 + cut), (c0 + cut, c1)])
    return sorted(out)


def _valley(profile: np.ndarray, height: int, config: BlobConfig) -> int | None:
    """Best split column of a head profile, or ``None`` without evidence.

    Both the shape (the range is wide for its height) and the profile (a column at most
    ``split_valley_ratio`` of the lower of the maxima on either side) must agree, and each part
    must be at least ``height / max_aspect`` wide (a raised arm is not a person).
    """
    w = profile.size
    min_part = max(2, config.min_width_px, int(np.ceil(height / config.max_aspect)))
    if w < 2 * min_part or height / w >= config.split_max_aspect:
        return None
    k = max(1, round(w / 16))
    smooth = np.convolve(profile, np.ones(k) / k, mode="same") if k > 1 else profile
    left_peak = np.maximum.accumulate(smooth)
    right_peak = np.maximum.accumulate(smooth[::-1])[::-1]
    lower_peak = np.minimum(left_peak, right_peak)
    # ratio < 1 needs a higher column on *both* sides of the cut.
    inner = slice(min_part, w - min_part + 1)
    ratio = smooth[inner] / np.maximum(lower_peak[inner], 1e-9)
    best = int(np.argmin(ratio))
    if ratio[best] > config.split_valley_ratio:
        return None
    return best + min_part


def detections_from_blobs(
    blobs: Blobs,
    *,
    col_offset: int,
    width: int | None,
    threshold: float,
    confidence_scale: float,
    stat_names: tuple[str, str],
) -> Detections:
    """Boxes (pixel-edge ``xyxy``), confidence and statistics from blobs.

    ``col_offset`` undoes a seam roll; with ``width`` set, ``x1`` is wrapped into
    ``[-0.5, W - 0.5)`` and ``x2`` may exceed the right edge. ``confidence`` is
    ``clip(0.5 + (mean - threshold) / (2 * confidence_scale), 0, 1)``.
    """
    col0 = blobs.col0 + col_offset
    col1 = blobs.col1 + col_offset
    if width is not None:
        shift = (col0 // width) * width
        col0, col1 = col0 - shift, col1 - shift
    xyxy = np.stack([col0 - 0.5, blobs.row0 - 0.5, col1 + 0.5, blobs.row1 + 0.5], axis=1)
    conf = np.clip(0.5 + (blobs.value_mean - threshold) / (2.0 * confidence_scale), 0.0, 1.0)
    n = len(col0)
    return Detections._trusted(
        xyxy.astype(np.float32),
        conf.astype(np.float32),
        np.zeros(n, np.int64),
        np.full(n, -1, np.int64),
        {
            stat_names[0]: blobs.value_max,
            stat_names[1]: blobs.value_mean,
            "area_px": blobs.area_px,
        },
    )


def apply_size_filter(dets: Detections, size_filter: SizeFilter | None) -> Detections:
    """Keep the detections for which ``size_filter`` returns True (no-op when ``None``)."""
    if size_filter is None or len(dets) == 0:
        return dets
    keep = np.asarray(size_filter(dets))
    if keep.shape != (len(dets),) or keep.dtype != bool:
        raise InvalidInputError(
            f"size_filter must return a ({len(dets)},) bool mask, got {keep.dtype} {keep.shape}"
        )
    return dets[keep]
