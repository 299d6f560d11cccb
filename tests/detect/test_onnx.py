"""OnnxDetector on tiny ONNX graphs built here whose output tensor is known.

The graphs output a Constant (plus 0 x the mean of the input image, so the input is really
consumed): letterbox -> decode -> NMS -> un-letterbox is checked against boxes computed by
hand from the letterbox geometry.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

from tests.tolerances import ONNX_BOX_PX  # noqa: E402
from thermokit import InvalidInputError, ThermokitError, ThermokitIOError  # noqa: E402
from thermokit.detect import OnnxDetector, letterbox_params  # noqa: E402


def _model(
    path: Path,
    output: np.ndarray,
    *,
    size: int = 640,
    names: str | None = None,
) -> Path:
    """A graph ``images (1, 3, S, S) -> output`` that returns the given constant."""
    const = helper.make_node(
        "Constant", [], ["const"], value=numpy_helper.from_array(output.astype(np.float32))
    )
    mean = helper.make_node("ReduceMean", ["images"], ["mean"], keepdims=0)
    zero = helper.make_node(
        "Constant", [], ["zero"], value=numpy_helper.from_array(np.array(0.0, np.float32))
    )
    scaled = helper.make_node("Mul", ["mean", "zero"], ["nothing"])
    add = helper.make_node("Add", ["const", "nothing"], ["output0"])
    shape = list(output.shape)
    graph = helper.make_graph(
        [const, mean, zero, scaled, add],
        "known_output",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, shape)],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    if names is not None:
        helper.set_model_props(model, {"names": names})
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def _yolo_output(rows: list[tuple[float, float, float, float, list[float]]], anchors: int):
    """(1, 4 + nc, anchors) with the given (cx, cy, w, h, scores) in the first anchors."""
    nc = len(rows[0][4])
    out = np.zeros((1, 4 + nc, anchors), np.float32)
    for i, (cx, cy, w, h, scores) in enumerate(rows):
        out[0, :4, i] = cx, cy, w, h
        out[0, 4:, i] = scores
    return out


def test_letterbox_params_by_hand() -> None:
    # 240 x 320 -> scale 2, resized 640 x 480, 80 px grey bands top and bottom
    assert letterbox_params((240, 320), 640) == (2.0, 640, 480, 0, 80)
    # 480 x 200 -> scale 4/3, resized 267 x 640, left pad round(373 / 2 - 0.1) = 186
    scale, new_w, new_h, left, top = letterbox_params((480, 200), 640)
    assert (new_w, new_h, left, top) == (267, 640, 186, 0)
    assert scale == pytest.approx(4 / 3)


def test_decode_nms_unletterbox(tmp_path: Path) -> None:
    # image 240 x 320: network x = 2 u, network y = 2 v + 80
    rows = [
        # person at (100, 50)-(160, 170): network (200, 180)-(320, 420)
        (260, 300, 120, 240, [0.9, 0.05]),
        # the same person shifted by 2 px, lower score: suppressed by NMS
        (264, 304, 120, 240, [0.8, 0.05]),
        # a class-1 box at the same place: kept (per-class NMS)
        (260, 300, 120, 240, [0.1, 0.7]),
        # below conf_threshold: dropped
        (500, 300, 40, 40, [0.1, 0.2]),
        # partly outside the image: original (-10, 200)-(30, 260) clipped to (0, 200)-(30, 240)
        (20, 540, 80, 120, [0.6, 0.0]),
    ]
    model = _model(tmp_path / "m.onnx", _yolo_output(rows, 8400), names="{0: 'person', 1: 'dog'}")
    det = OnnxDetector(model, conf_threshold=0.25, iou_threshold=0.45)
    assert det.class_names == ["person", "dog"]
    image = np.full((240, 320), 90, np.uint8)
    dets = det(image)
    assert len(dets) == 3
    np.testing.assert_allclose(dets.confidence, [0.9, 0.7, 0.6], rtol=1e-6)
    np.testing.assert_array_equal(dets.class_id, [0, 1, 0])
    assert list(dets.data["class_name"]) == ["person", "dog", "person"]
    np.testing.assert_allclose(dets.xyxy[0], [100, 50, 160, 170], atol=ONNX_BOX_PX)
    np.testing.assert_allclose(dets.xyxy[1], [100, 50, 160, 170], atol=ONNX_BOX_PX)
    np.testing.assert_allclose(dets.xyxy[2], [0, 200, 30, 240], atol=ONNX_BOX_PX)
    # an RGB image of the same size gives the same boxes
    rgb = np.repeat(image[:, :, None], 3, axis=2)
    np.testing.assert_allclose(det(rgb).xyxy, dets.xyxy)


def test_portrait_image_horizontal_padding(tmp_path: Path) -> None:
    # image 480 x 200: network x = 4/3 u + 186, network y = 4/3 v
    u0, v0, u1, v1 = 50.0, 100.0, 150.0, 400.0
    x0, y0, x1, y1 = 4 / 3 * u0 + 186, 4 / 3 * v0, 4 / 3 * u1 + 186, 4 / 3 * v1
    rows = [((x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0, [0.8])]
    det = OnnxDetector(_model(tmp_path / "p.onnx", _yolo_output(rows, 16)))
    assert det.class_names == ["class_0"]
    dets = det(np.zeros((480, 200), np.uint8))
    assert len(dets) == 1
    np.testing.assert_allclose(dets.xyxy[0], [u0, v0, u1, v1], atol=ONNX_BOX_PX)


def test_nothing_above_threshold(tmp_path: Path) -> None:
    rows = [(100, 100, 10, 10, [0.1])]
    det = OnnxDetector(_model(tmp_path / "e.onnx", _yolo_output(rows, 16)), conf_threshold=0.5)
    dets = det(np.zeros((64, 64), np.uint8))
    assert len(dets) == 0 and dets.data["class_name"].shape == (0,)


def test_missing_file_and_runtime(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ThermokitIOError, match="not found"):
        OnnxDetector(tmp_path / "absent.onnx")
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import now raises ImportError
    with pytest.raises(ThermokitError, match=r"pip install 'thermokit\[onnx\]'"):
        OnnxDetector(tmp_path / "absent.onnx")


def test_unreadable_model(tmp_path: Path) -> None:
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(ThermokitIOError, match="cannot load"):
        OnnxDetector(bad)


def test_unexpected_output_shapes(tmp_path: Path) -> None:
    with pytest.raises(ThermokitError, match="unexpected model output shape"):
        OnnxDetector(_model(tmp_path / "a.onnx", np.zeros((1, 3), np.float32)))
    with pytest.raises(ThermokitError, match="need 4 box rows"):
        OnnxDetector(_model(tmp_path / "b.onnx", np.zeros((1, 4, 10), np.float32)))
    with pytest.raises(ThermokitError, match="2 class_names"):
        OnnxDetector(_model(tmp_path / "c.onnx", np.zeros((1, 5, 10))), class_names=["a", "b"])


class _Session:
    """Stands in for a session whose (dynamic) output turns out wrong at run time."""

    def __init__(self, real: object, output: np.ndarray) -> None:
        self._real, self._output = real, output

    def run(self, names: object, feeds: dict) -> list[np.ndarray]:
        assert feeds["images"].shape == (1, 3, 640, 640)
        return [self._output]


def test_output_shape_checked_at_run_time(tmp_path: Path) -> None:
    det = OnnxDetector(_model(tmp_path / "m.onnx", _yolo_output([(1, 1, 1, 1, [0.5])], 4)))
    det._session = _Session(det._session, np.zeros((1, 3, 8), np.float32))
    with pytest.raises(ThermokitError, match="unexpected model output shape"):
        det(np.zeros((32, 32), np.uint8))
    det._session = _Session(det._session, np.zeros((1, 7, 8), np.float32))
    with pytest.raises(ThermokitError, match="3 classes, class_names has 1"):
        det(np.zeros((32, 32), np.uint8))


def test_bad_arguments(tmp_path: Path) -> None:
    model = _model(tmp_path / "m.onnx", _yolo_output([(1, 1, 1, 1, [0.5])], 4))
    with pytest.raises(InvalidInputError, match="conf_threshold"):
        OnnxDetector(model, conf_threshold=2.0)
    with pytest.raises(InvalidInputError, match="must be uint8"):
        OnnxDetector(model)(np.zeros((32, 32), np.float32))
