"""The hot / bright calibration target's centroid in every frame of one stream."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from thermokit._errors import InvalidInputError


@dataclass(frozen=True)
class BlobTrack:
    """Centroid track of the calibration blob in one stream.

    Attributes
    ----------
    timestamps_s : (N,) float64, seconds — frame times of the frames where the blob was found.
    uv : (N, 2) float64, pixels — intensity-weighted centroids (column, row).
    area_px : (N,) float64 — blob areas.
    size_px : (N,) float64, pixels — RMS radius of the blob (intensity-weighted second
        moment): proportional to 1 / distance for a round target, it lets the offset fit
        absorb the parallax between two cameras.
    frames : int — frames looked at; ``skipped`` — frames without a usable blob, with
        ``reasons`` counting why (``no blob``, ``touches border``, ``too large``, ``unreadable``).
    """

    timestamps_s: np.ndarray
    uv: np.ndarray
    area_px: np.ndarray
    size_px: np.ndarray
    frames: int
    skipped: int = 0
    reasons: dict[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.timestamps_s)


def _grey(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 3:
        img = img.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    elif img.ndim != 2:
        raise InvalidInputError(f"images must be (H, W) or (H, W, 3), got shape {img.shape}")
    out = img.astype(np.float32, copy=False)
    return np.where(np.isfinite(out), out, np.float32(np.nanmedian(out)))


def find_blob(
    image: np.ndarray,
    *,
    background: np.ndarray | None = None,
    k_sigma: float = 6.0,
    min_area_px: int = 4,
    max_area_fraction: float = 0.1,
) -> tuple[np.ndarray, float, float] | str:
    """The brightest compact blob: ``(uv (2,), area_px, size_px)`` or the reason for none.

    Pixels above ``median + k_sigma·σ`` (σ from the median absolute deviation, after
    subtracting ``background`` when given) form connected components; the component with the
    largest summed excess wins, and its centroid is weighted by the excess over the threshold
    (sub-pixel, insensitive to the threshold). Rejected: no component of ``min_area_px``,
    a winner touching the image border (centroid biased) or larger than
    ``max_area_fraction`` of the image (a lamp switched on, a NUC frame).
    """
    img = _grey(image)
    if background is not None:
        img = img - background
    med = float(np.median(img))
    sigma = 1.4826 * float(np.median(np.abs(img - med)))
    span = float(img.max() - med)
    sigma = max(sigma, 1e-3 * span, 1e-6)
    thresh = med + k_sigma * sigma
    # The blob is the hot/bright extreme: never accept less than half-way to the maximum.
    thresh = max(thresh, med + 0.5 * span)
    mask = (img > thresh).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return "no blob"
    excess = np.clip(img - thresh, 0.0, None)
    sums = np.bincount(labels.ravel(), weights=excess.ravel(), minlength=n)
    sums[0] = 0.0
    areas = stats[:, cv2.CC_STAT_AREA]
    sums[areas < min_area_px] = 0.0
    best = int(np.argmax(sums))
    if sums[best] <= 0.0:
        return "no blob"
    h, w = img.shape
    x, y, bw, bh = (int(v) for v in stats[best, :4])
    if x == 0 or y == 0 or x + bw == w or y + bh == h:
        return "touches border"
    if areas[best] > max_area_fraction * h * w:
        return "too large"
    # Weights: the full excess over the background level in the blob grown by a margin
    # (its faint flanks included), so the centroid does not depend on the threshold's
    # cut through the sampled profile.
    m = max(2, round(0.5 * np.sqrt(areas[best])))
    x0, y0 = max(x - m, 0), max(y - m, 0)
    x1, y1 = min(x + bw + m, w), min(y + bh + m, h)
    sel = (labels[y0:y1, x0:x1] == best).astype(np.uint8)
    grown = cv2.dilate(sel, np.ones((2 * m + 1, 2 * m + 1), np.uint8)) > 0
    wgt = np.clip(img[y0:y1, x0:x1] - med, 0.0, None) * grown
    x, y, bw, bh = x0, y0, x1 - x0, y1 - y0
    total = float(wgt.sum())
    rows, cols = np.mgrid[y : y + bh, x : x + bw]
    uv = np.array([(wgt * cols).sum() / total, (wgt * rows).sum() / total])
    second = float((wgt * ((cols - uv[0]) ** 2 + (rows - uv[1]) ** 2)).sum() / total)
    return uv, float(areas[best]), float(np.sqrt(second))


def median_background(images: list[np.ndarray]) -> np.ndarray:
    """Per-pixel median of a few frames: the static scene, without a target that moves."""
    return np.median(np.stack([_grey(im) for im in images]), axis=0).astype(np.float32)


def track_blob(
    frames: Sequence[tuple[float, np.ndarray | None]]
    | Callable[[], Iterable[tuple[float, np.ndarray | None]]],
    *,
    background: str = "median",
    background_frames: int = 40,
    k_sigma: float = 6.0,
    min_area_px: int = 4,
) -> BlobTrack:
    """Follow the calibration blob through one stream.

    Parameters
    ----------
    frames : a sequence of ``(timestamp_s, image)``, or a function returning a fresh iterator
        of them (read twice with ``background="median"``, so long recordings need not fit in
        memory); image (H, W) any dtype (thermal °C or counts, grey) or (H, W, 3) RGB, or None
        for an unreadable frame.
    background : ``"median"`` subtracts the per-pixel median of ``background_frames`` evenly
        spread frames (removes static hot / bright things: radiators, lamps; needs a still
        camera); ``"none"`` for a moving camera.
    k_sigma, min_area_px : detection threshold (robust σ) and smallest blob, see
        :func:`find_blob`.

    Returns
    -------
    BlobTrack
        frames without a blob are skipped and counted by reason.
    """
    if background not in ("median", "none"):
        raise InvalidInputError(f"background must be 'median' or 'none', got {background!r}")

    def stream() -> Iterable[tuple[float, np.ndarray | None]]:
        return frames() if callable(frames) else frames

    bg = None
    if background == "median":
        # pass 1: a uniform random sample of the frames (reservoir), not all of them in memory
        gen = np.random.default_rng(0)
        sample: list[np.ndarray] = []
        seen = 0
        for _, im in stream():
            if im is None:
                continue
            seen += 1
            if len(sample) < background_frames:
                sample.append(np.asarray(im))
            else:
                j = int(gen.integers(seen))
                if j < background_frames:
                    sample[j] = np.asarray(im)
        if sample and len({im.shape for im in sample}) == 1:
            bg = median_background(sample)
    times: list[float] = []
    uvs: list[np.ndarray] = []
    areas: list[float] = []
    sizes: list[float] = []
    reasons: dict[str, int] = {}
    n_frames = 0
    for t, image in stream():
        n_frames += 1
        if image is None:
            found: tuple[np.ndarray, float, float] | str = "unreadable"
        else:
            use_bg = bg if bg is not None and bg.shape == np.shape(image)[:2] else None
            found = find_blob(image, background=use_bg, k_sigma=k_sigma, min_area_px=min_area_px)
        if isinstance(found, str):
            reasons[found] = reasons.get(found, 0) + 1
            continue
        times.append(float(t))
        uvs.append(found[0])
        areas.append(found[1])
        sizes.append(found[2])
    order = np.argsort(np.asarray(times, dtype=np.float64), kind="stable")
    return BlobTrack(
        timestamps_s=np.asarray(times, dtype=np.float64)[order],
        uv=np.asarray(uvs, dtype=np.float64).reshape(-1, 2)[order],
        area_px=np.asarray(areas, dtype=np.float64)[order],
        size_px=np.asarray(sizes, dtype=np.float64)[order],
        frames=n_frames,
        skipped=sum(reasons.values()),
        reasons=reasons,
    )
