"""Detection: the ``Detections`` currency, MOTChallenge files and people detectors.

- :class:`Detections` — boxes in pixels with parallel per-detection arrays.
- :func:`read_mot` / :func:`read_mot_report` / :func:`write_mot` — MOTChallenge text files.
- :class:`HotSpotDetector` — warm blobs in °C or 8-bit AGC frames (360° panoramas included).
- :class:`ForegroundDetector` — MOG2 / KNN background subtraction for static cameras.
- :class:`OnnxDetector` — YOLOv8-family ONNX exports through onnxruntime (optional extra).
- :class:`BlobConfig` — morphology, splitting and pixel size filters of the blob stage.
- :class:`FrameDetector` — one of them over a camera's frames of any pixel type (°C, 8-bit,
  16-bit raw counts); what ``thermokit detect`` runs.
"""

from thermokit.detect._blobs import BlobConfig, SizeFilter
from thermokit.detect._detections import Detections
from thermokit.detect._foreground import ForegroundDetector
from thermokit.detect._hotspot import HotSpotDetector
from thermokit.detect._mot import (
    MotReadReport,
    MotReadWarning,
    read_mot,
    read_mot_report,
    write_mot,
)
from thermokit.detect._onnx import OnnxDetector, letterbox_params
from thermokit.detect._sequence import DETECTOR_NAMES, FrameDetector

__all__ = [
    "DETECTOR_NAMES",
    "BlobConfig",
    "Detections",
    "ForegroundDetector",
    "FrameDetector",
    "HotSpotDetector",
    "MotReadReport",
    "MotReadWarning",
    "OnnxDetector",
    "SizeFilter",
    "letterbox_params",
    "read_mot",
    "read_mot_report",
    "write_mot",
]
