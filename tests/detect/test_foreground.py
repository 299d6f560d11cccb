"""ForegroundDetector: a person walking in front of a static, warm-ish background."""

from __future__ import annotations

import numpy as np
import pytest

from tests.detect._scenes import person_scene, xyxy_of
from tests.tolerances import BOX_IOU_FOUND
from thermokit import InvalidInputError
from thermokit.detect import ForegroundDetector
from thermokit.track import box_iou


def _static_background(shape: tuple[int, int] = (120, 160)) -> np.ndarray:
    rows = np.arange(shape[0])[:, None] * np.ones(shape[1])
    # a warm radiator (static, 35 °C) that a temperature window alone would report
    base = 18.0 + 3.0 * rows / shape[0]
    base[20:50, 10:40] = 35.0
    return base


@pytest.mark.parametrize("method", ["mog2", "knn"])
def test_moving_person_found_static_hot_object_ignored(
    rng: np.random.Generator, method: str
) -> None:
    base = _static_background()
    detector = ForegroundDetector(method=method, history=50)
    counts = [
        len(detector((base + rng.normal(0, 0.2, base.shape)).astype(np.float32))) for _ in range(40)
    ]
    assert sum(counts[20:]) == 0  # once learnt, the static radiator is background
    for step in range(5):
        person, boxes = person_scene(
            rng, [(70 + 4 * step, 110, 60)], shape=base.shape, background_c=0.0, noise_c=0.0
        )
        frame = np.where(person > 5, person, base + rng.normal(0, 0.2, base.shape))
        dets = detector(frame.astype(np.float32))
    assert len(dets) == 1
    assert box_iou(xyxy_of(boxes[0])[None], dets.xyxy)[0, 0] >= BOX_IOU_FOUND
    assert dets.data["temperature_max_c"][0] > 33.0
    assert 0.5 < dets.confidence[0] <= 1.0


def test_uint8_input_and_valid_mask(rng: np.random.Generator) -> None:
    shape = (100, 120)
    valid = np.ones(shape, bool)
    valid[:, 60:] = False
    detector = ForegroundDetector(history=30, valid_mask=valid)
    for _ in range(30):
        detector(np.clip(rng.normal(60, 2, shape), 0, 255).astype(np.uint8))
    frame = np.clip(rng.normal(60, 2, shape), 0, 255).astype(np.uint8)
    frame[30:90, 20:40] = 200  # in the valid half
    frame[30:90, 80:100] = 200  # in the masked half
    dets = detector(frame)
    assert len(dets) == 1
    assert dets.xyxy[0, 2] < 60
    assert "intensity_max" in dets.data


def test_errors() -> None:
    with pytest.raises(InvalidInputError, match="'mog2' or 'knn'"):
        ForegroundDetector(method="gmg")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="raw counts"):
        ForegroundDetector()(np.zeros((8, 8), np.uint16))
    with pytest.raises(InvalidInputError, match="valid_mask has shape"):
        ForegroundDetector(valid_mask=np.ones((4, 4), bool))(np.zeros((8, 8), np.uint8))
