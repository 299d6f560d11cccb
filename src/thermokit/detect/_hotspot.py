"""People as warm blobs: temperature window + background-relative threshold + blob stage."""

from __future__ import annotations

import numpy as np

from thermokit._check import check_array, check_image, check_positive
from thermokit._errors import InvalidInputError
from thermokit.detect._blobs import (
    BlobConfig,
    SizeFilter,
    apply_size_filter,
    clean_mask,
    detections_from_blobs,
    find_blobs,
    seam_shift,
)
from thermokit.detect._detections import Detections


class HotSpotDetector:
    """Detect people as warm connected regions in one thermal frame.

    Two input kinds:

    - **°C frames** (float32/float64): a pixel is foreground when it lies in
      ``[max(window_c[0], background + delta_c), window_c[1]]``, where ``background`` is the
      median of the valid pixels (sub-sampled by ``background_stride``). Statistics go to
      ``data["temperature_max_c"]`` / ``data["temperature_mean_c"]`` (float32, °C).
    - **8-bit AGC frames** (uint8): a relative threshold
      ``max(agc_min_level, background + agc_delta)`` levels; statistics go to
      ``data["intensity_max"]`` / ``data["intensity_mean"]`` (AGC levels, not °C).

    NaN pixels and pixels outside ``valid_mask`` are never foreground. The blob stage
    (morphology, 8-connected components, splitting of side-by-side people, size / aspect
    filters in pixels) is configured by ``blob``; ``data["area_px"]`` holds the
    foreground pixel count. ``confidence`` grows with the contrast of the blob's mean over the
    threshold: ``clip(0.5 + (mean - threshold) / (2 * confidence_scale), 0, 1)``.

    Parameters
    ----------
    window_c : (float, float)
        Plausible apparent temperature of people, °C (clothing is cooler than skin).
    delta_c : float
        Minimum excess over the background median, °C.
    agc_delta : float
        Minimum excess over the background median for uint8 frames, AGC levels.
    agc_min_level : float
        Absolute lower bound of the uint8 threshold, AGC levels.
    blob : BlobConfig
        Morphology, splitting and size filters (pixels).
    wrap : bool
        The frame is a 360° panorama: columns 0 and W - 1 are neighbours. A person cut by the
        seam is one detection with ``x1`` in ``[-0.5, W - 0.5)`` and ``x2`` beyond the right
        edge (``x2 > W - 0.5`` means the box continues at column 0).
    valid_mask : (H, W) bool, optional
        Static validity (True = use the pixel), e.g. invalid panorama sectors; combined with
        the per-frame mask passed to ``__call__``.
    confidence_scale_c : float
        Contrast over the threshold, °C, over which ``confidence`` rises from 0.5 to 1.
    agc_confidence_scale : float
        The same for uint8 frames, AGC levels.
    size_filter : callable, optional
        ``size_filter(detections) -> (N,) bool`` keep mask, applied last (hook for a localiser
        that filters on metric size).
    background_stride : int
        Sub-sampling step of the background median (speed).

    Examples
    --------
    Two warm people (33 °C and 31 °C) on an 18 °C background:

    >>> import numpy as np
    >>> from thermokit.detect import HotSpotDetector
    >>> frame_c = np.full((120, 160), 18.0, np.float32)
    >>> frame_c[40:80, 30:42] = 33.0
    >>> frame_c[50:90, 100:110] = 31.0
    >>> detections = HotSpotDetector()(frame_c)
    >>> len(detections)
    2
    >>> detections.xyxy  # pixel edges: columns 30..41 span 29.5..41.5
    array([[ 29.5,  39.5,  41.5,  79.5],
           [ 99.5,  49.5, 109.5,  89.5]], dtype=float32)
    >>> detections.data["temperature_max_c"].tolist()
    [33.0, 31.0]
    """

    def __init__(
        self,
        *,
        window_c: tuple[float, float] = (24.0, 40.0),
        delta_c: float = 3.0,
        agc_delta: float = 40.0,
        agc_min_level: float = 0.0,
        blob: BlobConfig | None = None,
        wrap: bool = False,
        valid_mask: np.ndarray | None = None,
        confidence_scale_c: float = 4.0,
        agc_confidence_scale: float = 40.0,
        size_filter: SizeFilter | None = None,
        background_stride: int = 4,
    ) -> None:
        lo, hi = (float(v) for v in window_c)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InvalidInputError(f"window_c must be (low, high) with low < high, got {window_c}")
        if delta_c < 0 or agc_delta < 0:
            raise InvalidInputError("delta_c and agc_delta must be >= 0")
        if int(background_stride) < 1:
            raise InvalidInputError(f"background_stride must be >= 1, got {background_stride}")
        self.window_c = (lo, hi)
        self.delta_c = float(delta_c)
        self.agc_delta = float(agc_delta)
        self.agc_min_level = float(agc_min_level)
        self.blob = blob if blob is not None else BlobConfig()
        self.wrap = bool(wrap)
        self.confidence_scale_c = check_positive(confidence_scale_c, "confidence_scale_c")
        self.agc_confidence_scale = check_positive(agc_confidence_scale, "agc_confidence_scale")
        self.size_filter = size_filter
        self.background_stride = int(background_stride)
        self.valid_mask = (
            None
            if valid_mask is None
            else check_array(valid_mask, "valid_mask", (None, None), dtype=bool)
        )

    def __call__(self, image: np.ndarray, valid_mask: np.ndarray | None = None) -> Detections:
        """Detect warm people in one frame.

        Parameters
        ----------
        image : (H, W) float32/float64 °C, or (H, W) uint8 AGC levels
        valid_mask : (H, W) bool, optional
            Per-frame validity (True = use), ANDed with the constructor's mask.

        Returns
        -------
        Detections
            Boxes in pixels (``xyxy`` float32), sorted by ``x1``; empty when nothing is warm.
        """
        image = check_image(image, "image")
        if image.dtype == np.uint16:
            raise InvalidInputError(
                "image is uint16 raw counts: convert it to °C (thermokit.thermal) or to 8-bit "
                "AGC levels first"
            )
        valid = self._valid(image.shape, valid_mask)
        if image.dtype == np.uint8:
            values = image
            stat_names = ("intensity_max", "intensity_mean")
            background = self._background(values, valid)
            if background is None:
                return self._empty(stat_names)
            lo = max(self.agc_min_level, background + self.agc_delta)
            hi = 255.0
            scale = self.agc_confidence_scale
        else:
            values = image.astype(np.float32, copy=False)
            stat_names = ("temperature_max_c", "temperature_mean_c")
            background = self._background(values, valid)
            if background is None:
                return self._empty(stat_names)
            lo = max(self.window_c[0], background + self.delta_c)
            hi = self.window_c[1]
            scale = self.confidence_scale_c
        if lo > hi:
            return self._empty(stat_names)
        inside = values >= lo  # NaN compares false: never foreground
        inside &= values <= hi
        if valid is not None:
            inside &= valid
        opened, closed = clean_mask(inside.view(np.uint8), self.blob, wrap=self.wrap)
        if valid is not None:  # closing must not invent pixels in invalid / NaN areas
            closed &= valid.view(np.uint8)
        shift = 0
        if self.wrap:
            found = seam_shift(closed)
            shift = 0 if found is None else found
            if shift:
                closed = np.concatenate([closed[:, shift:], closed[:, :shift]], axis=1)
                opened = np.concatenate([opened[:, shift:], opened[:, :shift]], axis=1)
                values = np.concatenate([values[:, shift:], values[:, :shift]], axis=1)
        blobs = find_blobs(closed, opened, values, self.blob)
        dets = detections_from_blobs(
            blobs,
            col_offset=shift,
            width=image.shape[1] if self.wrap else None,
            threshold=lo,
            confidence_scale=scale,
            stat_names=stat_names,
        )
        if len(dets):
            dets = dets[np.argsort(dets.xyxy[:, 0], kind="stable")]
        return apply_size_filter(dets, self.size_filter)

    def _valid(self, shape: tuple[int, ...], valid_mask: np.ndarray | None) -> np.ndarray | None:
        """(H, W) bool mask of usable pixels (NaN is excluded by the comparisons)."""
        masks = [m for m in (self.valid_mask, valid_mask) if m is not None]
        if not masks:
            return None
        out = np.ones(shape, bool)
        for m in masks:
            m = np.asarray(m, dtype=bool)
            if m.shape != shape:
                raise InvalidInputError(f"valid_mask must have shape {shape}, got {m.shape}")
            out &= m
        return out

    def _background(self, values: np.ndarray, valid: np.ndarray | None) -> float | None:
        """Median of the valid pixels (sub-sampled; all pixels if the sample has none)."""
        for s in dict.fromkeys((self.background_stride, 1)):
            sample = values[::s, ::s]
            ok = np.isfinite(sample) if sample.dtype.kind == "f" else np.ones(sample.shape, bool)
            if valid is not None:
                ok &= valid[::s, ::s]
            picked = sample[ok]
            if picked.size:
                return float(np.median(picked))
        return None

    @staticmethod
    def _empty(stat_names: tuple[str, str]) -> Detections:
        f32 = ((), np.dtype(np.float32))
        return Detections.empty(
            {stat_names[0]: f32, stat_names[1]: f32, "area_px": ((), np.dtype(np.int64))}
        )
