"""A learned detector: YOLOv8-family ONNX exports run with ``onnxruntime`` (optional extra)."""

from __future__ import annotations

import ast
from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit._check import check_image
from thermokit._errors import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.detect._detections import Detections

_PAD_LEVEL = 114  # ultralytics' letterbox grey


def letterbox_params(
    image_hw: tuple[int, int], input_size: int
) -> tuple[float, int, int, int, int]:
    """Scale and padding that fit an (H, W) image into an ``input_size`` square, centred.

    Returns
    -------
    scale : float
        Network pixels per image pixel, ``min(S / H, S / W)``.
    new_w, new_h : int
        Resized image size (``round(W * scale)``, ``round(H * scale)``).
    left, top : int
        Padding before the image in network pixels (ultralytics' ``round(pad / 2 - 0.1)``).
    """
    h, w = image_hw
    scale = min(input_size / h, input_size / w)
    new_w, new_h = round(w * scale), round(h * scale)
    left = round((input_size - new_w) / 2 - 0.1)
    top = round((input_size - new_h) / 2 - 0.1)
    return scale, new_w, new_h, left, top


class OnnxDetector:
    """Run a YOLOv8-style ONNX detector on one image.

    The model takes ``(1, 3, S, S)`` float32 RGB in [0, 1] and returns ``(1, 4 + nc, A)``
    (``cx, cy, w, h`` in network pixels, then one score per class, for A anchors — 8400 at
    S = 640). The detector letterboxes the image (aspect-preserving resize + grey padding),
    decodes the boxes, keeps the best class per anchor above ``conf_threshold``, runs per-class
    NMS (``cv2.dnn.NMSBoxesBatched``) at ``iou_threshold`` and maps the boxes back to the
    original image pixels (clipped to the image).

    Parameters
    ----------
    model_path : path-like
        The ``.onnx`` file (the user supplies the weights).
    class_names : sequence of str, optional
        Names by class index; default: the ``names`` metadata of an ultralytics export, else
        ``class_0 …``. ``data["class_name"]`` carries the name of each detection.
    input_size : int
        Square network input S, used when the model's input size is dynamic.
    conf_threshold, iou_threshold : float
    providers : sequence of str, optional
        onnxruntime execution providers (default: CPU).

    Raises
    ------
    ThermokitError
        ``onnxruntime`` is not installed (``pip install thermokit[onnx]``), or the model does
        not have one image input and a ``(1, 4 + nc, A)`` output.
    ThermokitIOError
        The model file is missing or onnxruntime cannot load it.
    """

    def __init__(
        self,
        model_path: str | PathLike[str],
        *,
        class_names: Sequence[str] | None = None,
        input_size: int = 640,
        conf_threshold: float = 0.25,
        iou_threshold: float = 0.45,
        providers: Sequence[str] | None = None,
    ) -> None:
        if not 0 <= conf_threshold <= 1 or not 0 <= iou_threshold <= 1:
            raise InvalidInputError("conf_threshold and iou_threshold must be in [0, 1]")
        if int(input_size) < 32:
            raise InvalidInputError(f"input_size must be >= 32, got {input_size}")
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise ThermokitError(
                "OnnxDetector needs onnxruntime, an optional extra: pip install 'thermokit[onnx]'"
            ) from exc
        path = Path(model_path)
        if not path.is_file():
            raise ThermokitIOError(
                f"ONNX model {path} not found: export one (e.g. `yolo export format=onnx`) and "
                "pass its path"
            )
        try:
            self._session = ort.InferenceSession(
                str(path), providers=list(providers or ["CPUExecutionProvider"])
            )
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ThermokitIOError(f"onnxruntime cannot load {path}: {exc}") from exc
        inputs = self._session.get_inputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4:
            raise ThermokitError(
                f"{path.name}: expected one (1, 3, S, S) image input, got "
                f"{[(i.name, i.shape) for i in inputs]}"
            )
        self._input_name = inputs[0].name
        shape = inputs[0].shape
        self.input_size = (
            int(shape[2]) if isinstance(shape[2], int) and shape[2] > 0 else int(input_size)
        )
        self.conf_threshold = float(conf_threshold)
        self.iou_threshold = float(iou_threshold)
        names = list(class_names) if class_names is not None else _metadata_names(self._session)
        self._output_rows = self._static_output_rows()
        if names is None and self._output_rows is not None:
            names = [f"class_{i}" for i in range(self._output_rows - 4)]
        rows = self._output_rows
        if names is not None and rows is not None and len(names) != rows - 4:
            raise ThermokitError(
                f"{path.name}: output has {rows - 4} classes but "
                f"{len(names)} class_names were given"
            )
        self.class_names = names
        self.model_path = path

    def _static_output_rows(self) -> int | None:
        outputs = self._session.get_outputs()
        if len(outputs) < 1:
            raise ThermokitError("the ONNX model has no output")
        shape = outputs[0].shape
        if len(shape) != 3:
            raise ThermokitError(
                f"unexpected model output shape {shape}: expected (1, 4 + nc, A) (YOLOv8 export)"
            )
        rows = shape[1]
        if isinstance(rows, int) and rows > 0:
            if rows < 5:
                raise ThermokitError(
                    f"unexpected model output shape {shape}: need 4 box rows + >= 1 class row"
                )
            return rows
        return None

    def __call__(self, image: np.ndarray) -> Detections:
        """Detect objects in one image.

        Parameters
        ----------
        image : (H, W) uint8 grey or (H, W, 3) uint8 RGB
            Thermal AGC frames are grey; they are replicated to three channels.

        Returns
        -------
        Detections
            ``xyxy`` float32 in original image pixels, ``confidence`` = class score,
            ``class_id`` = class index, ``data["class_name"]`` (N,) str.
        """
        image = check_image(image, "image", channels=(1, 3))
        if image.dtype != np.uint8:
            raise InvalidInputError(
                f"image must be uint8 (grey or RGB), got {image.dtype}: apply AGC first"
            )
        h, w = image.shape[:2]
        blob, scale, left, top = self._preprocess(image)
        (raw,) = self._session.run(None, {self._input_name: blob})[:1]
        raw = np.asarray(raw)
        if raw.ndim != 3 or raw.shape[0] != 1 or raw.shape[1] < 5:
            raise ThermokitError(
                f"unexpected model output shape {raw.shape}: expected (1, 4 + nc, A) "
                "(a YOLOv8-family export)"
            )
        if self.class_names is not None and raw.shape[1] - 4 != len(self.class_names):
            raise ThermokitError(
                f"model output has {raw.shape[1] - 4} classes, class_names has "
                f"{len(self.class_names)}"
            )
        xyxy, conf, cls = decode_yolov8(raw[0], self.conf_threshold, self.iou_threshold)
        # letterbox -> original pixels
        xyxy[:, [0, 2]] = np.clip((xyxy[:, [0, 2]] - left) / scale, 0, w)
        xyxy[:, [1, 3]] = np.clip((xyxy[:, [1, 3]] - top) / scale, 0, h)
        names = self.class_names or [f"class_{i}" for i in range(raw.shape[1] - 4)]
        class_name = np.array([names[c] for c in cls], dtype=str).reshape(-1)
        return Detections._trusted(
            xyxy.astype(np.float32),
            conf.astype(np.float32),
            cls.astype(np.int64),
            np.full(len(cls), -1, np.int64),
            {"class_name": class_name},
        )

    def _preprocess(self, image: np.ndarray) -> tuple[np.ndarray, float, int, int]:
        s = self.input_size
        scale, new_w, new_h, left, top = letterbox_params(image.shape[:2], s)
        rgb = image if image.ndim == 3 else np.repeat(image[:, :, None], 3, axis=2)
        if (new_w, new_h) != (image.shape[1], image.shape[0]):
            rgb = cv2.resize(rgb, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
        canvas = np.full((s, s, 3), _PAD_LEVEL, np.uint8)
        canvas[top : top + new_h, left : left + new_w] = rgb
        blob = canvas.transpose(2, 0, 1)[None].astype(np.float32) * (1.0 / 255.0)
        return np.ascontiguousarray(blob), scale, left, top


def decode_yolov8(
    raw: np.ndarray, conf_threshold: float, iou_threshold: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decode one YOLOv8 output and apply per-class NMS.

    Parameters
    ----------
    raw : (4 + nc, A) float
        Rows ``cx, cy, w, h`` (network pixels) then class scores.
    conf_threshold, iou_threshold : float

    Returns
    -------
    xyxy : (K, 4) float64, network pixels
    confidence : (K,) float64
    class_id : (K,) int64
        Sorted by descending confidence.
    """
    pred = np.asarray(raw, dtype=np.float64).T  # (A, 4 + nc)
    scores = pred[:, 4:]
    cls = np.argmax(scores, axis=1)
    conf = scores[np.arange(len(cls)), cls]
    keep = conf >= conf_threshold
    boxes, conf, cls = pred[keep, :4], conf[keep], cls[keep]
    if len(conf) == 0:
        return np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64)
    xyxy = np.empty_like(boxes)
    xyxy[:, :2] = boxes[:, :2] - boxes[:, 2:] / 2
    xyxy[:, 2:] = boxes[:, :2] + boxes[:, 2:] / 2
    rects = [[float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1])] for b in xyxy]
    kept = cv2.dnn.NMSBoxesBatched(
        rects, conf.tolist(), cls.astype(np.int32).tolist(), conf_threshold, iou_threshold
    )
    idx = np.asarray(kept, dtype=np.int64).reshape(-1)
    idx = idx[np.argsort(-conf[idx], kind="stable")]
    return xyxy[idx], conf[idx], cls[idx].astype(np.int64)


def _metadata_names(session: Any) -> list[str] | None:
    """Class names from an ultralytics export's ``names`` metadata (``{0: 'person', ...}``)."""
    try:
        meta = session.get_modelmeta().custom_metadata_map
        parsed = ast.literal_eval(meta["names"])
    except (KeyError, ValueError, SyntaxError, AttributeError):
        return None
    if isinstance(parsed, dict):
        return [str(parsed[k]) for k in sorted(parsed)]
    if isinstance(parsed, list):
        return [str(v) for v in parsed]
    return None
