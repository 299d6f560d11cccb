"""One detector over one camera's frames, whatever the frames' pixel type."""

from __future__ import annotations

from collections.abc import Callable
from os import PathLike
from typing import Literal

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.detect._detections import Detections
from thermokit.detect._foreground import ForegroundDetector
from thermokit.detect._hotspot import HotSpotDetector
from thermokit.detect._onnx import OnnxDetector
from thermokit.thermal import agc

#: Detector names accepted by :class:`FrameDetector`.
DETECTOR_NAMES: tuple[str, ...] = ("hotspot", "mog2", "onnx")
#: Percentiles of the first uint16 frame mapped to 8-bit levels 0 and 255 (before widening).
COUNTS_PERCENTILES = (0.5, 99.5)
#: The range above is widened by this fraction of its width on each side, so warmer objects
#: entering later are not clipped.
COUNTS_MARGIN = 0.25


class FrameDetector:
    """Detect people in each frame of one camera with a hot-spot, MOG2 or ONNX detector.

    Frames may be float °C, uint8 (grey, palette index, luma, video) or uint16 raw counts
    without a radiometric model. °C and uint8 frames go to the detector as they are (the
    ONNX detector gets °C through a per-frame 1–99 % AGC). uint16 frames go to the hot-spot
    detector through the same per-frame AGC; for MOG2 and ONNX they are mapped to 8 bit with
    one fixed range taken from the first uint16 frame (its 0.5–99.5 percentiles, widened by
    25 % on each side) — fixed, so MOG2's background model does not see the AGC move.

    Parameters
    ----------
    detector : {"hotspot", "mog2", "onnx"}
    model : path-like, optional
        The ONNX file (``detector="onnx"`` only; the user supplies the weights).
    conf_threshold : float
        ONNX score threshold.
    classes : sequence of int, optional
        ONNX class ids to keep (default: all).
    hotspot : HotSpotDetector, optional
        A configured hot-spot detector (default: ``HotSpotDetector()``).
    foreground : ForegroundDetector, optional
        A configured MOG2 detector (default: ``ForegroundDetector(method="mog2")``).

    Raises
    ------
    InvalidInputError
        Unknown detector name, ``model`` missing for ONNX or given for another detector.
    """

    def __init__(
        self,
        detector: Literal["hotspot", "mog2", "onnx"] | str = "hotspot",
        *,
        model: str | PathLike[str] | None = None,
        conf_threshold: float = 0.25,
        classes: list[int] | None = None,
        hotspot: HotSpotDetector | None = None,
        foreground: ForegroundDetector | None = None,
    ) -> None:
        if detector not in DETECTOR_NAMES:
            raise InvalidInputError(
                f"unknown detector {detector!r}: use one of {', '.join(DETECTOR_NAMES)}"
            )
        if detector == "onnx" and model is None:
            raise InvalidInputError(
                "the onnx detector needs a model: pass --model PATH (a YOLOv8-family ONNX export)"
            )
        if detector != "onnx" and model is not None:
            raise InvalidInputError(
                f"--model is for --detector onnx, not {detector}: drop it or pass --detector onnx"
            )
        self.name = detector
        self._classes = None if classes is None else {int(c) for c in classes}
        self._counts_range: tuple[float, float] | None = None
        self._run: Callable[[np.ndarray], Detections]
        if detector == "hotspot":
            self._run = hotspot if hotspot is not None else HotSpotDetector()
        elif detector == "mog2":
            self._run = foreground if foreground is not None else ForegroundDetector()
        else:
            assert model is not None
            onnx = OnnxDetector(model, conf_threshold=conf_threshold)
            self._run = lambda image: onnx(image if image.dtype == np.uint8 else agc(image))

    @property
    def counts_range(self) -> tuple[float, float] | None:
        """(lo, hi) raw counts mapped to 0 and 255 for uint16 frames (None before one)."""
        return self._counts_range

    def __call__(self, image: np.ndarray) -> Detections:
        """Detections in one frame.

        Parameters
        ----------
        image : (H, W) float32/float64 °C, uint8 levels or uint16 raw counts

        Returns
        -------
        Detections
            As the chosen detector returns them (boxes in pixels, ``xyxy`` float32).
        """
        image = np.asarray(image)
        if image.ndim != 2:
            raise InvalidInputError(f"image must be (H, W), got shape {image.shape}")
        if image.dtype == np.uint16:
            image = agc(image) if self.name == "hotspot" else self._counts_to_8bit(image)
        dets = self._run(image)
        if self._classes is not None and len(dets):
            dets = dets[np.isin(dets.class_id, list(self._classes))]
        return dets

    def _counts_to_8bit(self, counts: np.ndarray) -> np.ndarray:
        if self._counts_range is None:
            lo, hi = (float(v) for v in np.percentile(counts, COUNTS_PERCENTILES))
            pad = max(hi - lo, 1.0) * COUNTS_MARGIN
            self._counts_range = (lo - pad, hi + pad)
        return agc(counts, method="minmax", range_=self._counts_range)
