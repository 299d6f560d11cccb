"""Moving people for static cameras: OpenCV background subtraction + the blob stage."""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from thermokit._check import check_array, check_image, check_positive
from thermokit._errors import InvalidInputError
from thermokit.detect._blobs import (
    BlobConfig,
    SizeFilter,
    apply_size_filter,
    clean_mask,
    find_blobs,
)
from thermokit.detect._detections import Detections


class ForegroundDetector:
    """Detect moving warm objects with ``cv2.createBackgroundSubtractorMOG2`` / ``KNN``.

    The background model lives inside the detector: feed it every frame of one static camera,
    in order. °C frames are mapped linearly from ``celsius_range`` to 8-bit before the
    subtractor (a fixed mapping, so the model does not drift with AGC); uint8 frames are used
    as they are. The foreground mask then goes through the same blob stage as
    :class:`HotSpotDetector` (morphology, components, splitting, pixel size filters).

    Parameters
    ----------
    method : {"mog2", "knn"}
    history : int
        Frames of the background model.
    var_threshold : float, optional
        MOG2 ``varThreshold`` (squared Mahalanobis distance, default 16) or KNN
        ``dist2Threshold`` (squared 8-bit distance, default 400).
    learning_rate : float
        Passed to ``apply``; -1 = automatic (1 / history).
    celsius_range : (float, float)
        °C mapped to 8-bit levels 0 and 255.
    blob : BlobConfig
    valid_mask : (H, W) bool, optional
        True = use the pixel.
    confidence_scale : float
        8-bit contrast between the blob and the background model over which ``confidence``
        rises from 0.5 to 1.
    size_filter : callable, optional
        ``size_filter(detections) -> (N,) bool``, applied last.

    Notes
    -----
    Shadow detection is off: thermal images have no cast shadows, and MOG2's shadow label
    (127) would otherwise leak into the mask.
    """

    def __init__(
        self,
        *,
        method: Literal["mog2", "knn"] = "mog2",
        history: int = 500,
        var_threshold: float | None = None,
        learning_rate: float = -1.0,
        celsius_range: tuple[float, float] = (0.0, 50.0),
        blob: BlobConfig | None = None,
        valid_mask: np.ndarray | None = None,
        confidence_scale: float = 20.0,
        size_filter: SizeFilter | None = None,
    ) -> None:
        self._subtractor: cv2.BackgroundSubtractor
        if method == "mog2":
            thr = 16.0 if var_threshold is None else float(var_threshold)
            self._subtractor = cv2.createBackgroundSubtractorMOG2(
                history=int(history), varThreshold=thr, detectShadows=False
            )
        elif method == "knn":
            thr = 400.0 if var_threshold is None else float(var_threshold)
            self._subtractor = cv2.createBackgroundSubtractorKNN(
                history=int(history), dist2Threshold=thr, detectShadows=False
            )
        else:
            raise InvalidInputError(f"method must be 'mog2' or 'knn', got {method!r}")
        lo, hi = (float(v) for v in celsius_range)
        if not lo < hi:
            raise InvalidInputError(f"celsius_range must be (low, high), got {celsius_range}")
        self.method = method
        self.learning_rate = float(learning_rate)
        self.celsius_range = (lo, hi)
        self.blob = blob if blob is not None else BlobConfig()
        self.confidence_scale = check_positive(confidence_scale, "confidence_scale")
        self.size_filter = size_filter
        self.valid_mask = (
            None
            if valid_mask is None
            else check_array(valid_mask, "valid_mask", (None, None), dtype=bool)
        )

    def __call__(self, image: np.ndarray) -> Detections:
        """Update the background model with ``image`` and return its moving blobs.

        Parameters
        ----------
        image : (H, W) float32/float64 °C, or (H, W) uint8 levels

        Returns
        -------
        Detections
            ``data`` has ``temperature_max_c`` / ``temperature_mean_c`` (°C input) or
            ``intensity_max`` / ``intensity_mean`` (uint8 input), and ``area_px``.
        """
        image = check_image(image, "image")
        if image.dtype == np.uint16:
            raise InvalidInputError(
                "image is uint16 raw counts: convert it to °C (thermokit.thermal) or to 8-bit first"
            )
        if self.valid_mask is not None and self.valid_mask.shape != image.shape:
            raise InvalidInputError(
                f"valid_mask has shape {self.valid_mask.shape}, image {image.shape}"
            )
        if image.dtype == np.uint8:
            values = image
            frame8 = image
            valid = None
            stat_names = ("intensity_max", "intensity_mean")
        else:
            values = image.astype(np.float32, copy=False)
            lo, hi = self.celsius_range
            finite = np.isfinite(values)
            scaled = np.where(finite, (values - lo) * (255.0 / (hi - lo)), 0.0)
            frame8 = np.clip(scaled, 0, 255).astype(np.uint8)
            valid = None if finite.all() else finite
            stat_names = ("temperature_max_c", "temperature_mean_c")
        if self.valid_mask is not None:
            valid = self.valid_mask if valid is None else valid & self.valid_mask
        fg = self._subtractor.apply(frame8, learningRate=self.learning_rate) == 255
        if valid is not None:
            fg &= valid
        mask = fg.view(np.uint8)
        opened, mask = clean_mask(mask, self.blob, wrap=False)
        if valid is not None:
            mask[~valid] = 0
        blobs = find_blobs(mask, opened, values, self.blob)
        n = len(blobs.col0)
        if n:
            background8 = self._subtractor.getBackgroundImage()
            if background8.ndim == 3:
                background8 = background8[..., 0]
            contrast = np.empty(n, np.float32)
            for i in range(n):
                rows = slice(blobs.row0[i], blobs.row1[i] + 1)
                cols = slice(blobs.col0[i], blobs.col1[i] + 1)
                sel = opened[rows, cols] > 0
                diff = frame8[rows, cols][sel].astype(np.float32) - background8[rows, cols][sel]
                contrast[i] = float(np.abs(diff.mean())) if diff.size else 0.0
            conf = np.clip(0.5 + contrast / (2.0 * self.confidence_scale), 0.0, 1.0)
        else:
            conf = np.zeros(0, np.float32)
        xyxy = np.stack(
            [blobs.col0 - 0.5, blobs.row0 - 0.5, blobs.col1 + 0.5, blobs.row1 + 0.5], axis=1
        ).astype(np.float32)
        dets = Detections._trusted(
            xyxy.reshape(-1, 4),
            conf.astype(np.float32),
            np.zeros(n, np.int64),
            np.full(n, -1, np.int64),
            {
                stat_names[0]: blobs.value_max,
                stat_names[1]: blobs.value_mean,
                "area_px": blobs.area_px,
            },
        )
        return apply_size_filter(dets, self.size_filter)
