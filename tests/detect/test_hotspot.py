"""HotSpotDetector on synthetic people (°C and 8-bit), seams, masks, NaN, splitting."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.detect._scenes import person_scene, xyxy_of
from tests.tolerances import BOX_IOU_FOUND
from thermokit import InvalidInputError
from thermokit.detect import BlobConfig, Detections, HotSpotDetector
from thermokit.track import box_iou


def _match_all(dets: Detections, boxes: list) -> np.ndarray:
    """Best IoU of each true box with any detection."""
    truth = np.array([xyxy_of(b) for b in boxes])
    return box_iou(truth, dets.xyxy).max(axis=1)


def test_finds_each_person_with_statistics(rng: np.random.Generator) -> None:
    people = [(40, 200, 90), (120, 210, 100), (200, 190, 70), (280, 220, 110)]
    image, boxes = person_scene(rng, people)
    dets = HotSpotDetector()(image)
    assert len(dets) == 4
    assert np.all(_match_all(dets, boxes) >= BOX_IOU_FOUND)
    np.testing.assert_array_less(dets.xyxy[:-1, 0], dets.xyxy[1:, 0])  # sorted by x1
    # heads are at 34 °C ± 0.3, bodies at 31 °C ± 0.3
    assert np.all((dets.data["temperature_max_c"] > 33.5) & (dets.data["temperature_max_c"] < 36))
    assert np.all((dets.data["temperature_mean_c"] > 30.5) & (dets.data["temperature_mean_c"] < 33))
    assert np.all(dets.confidence >= 0.9) and np.all(dets.confidence <= 1.0)
    assert dets.data["area_px"].dtype.kind == "i" and np.all(dets.data["area_px"] > 100)


def test_background_relative_threshold(rng: np.random.Generator) -> None:
    # warm room (27 °C): the fixed window alone (>= 24 °C) would make everything foreground
    image, boxes = person_scene(rng, [(100, 200, 100)], background_c=27.0, body_c=33.0)
    dets = HotSpotDetector(delta_c=3.0)(image)
    assert len(dets) == 1
    assert _match_all(dets, boxes)[0] >= BOX_IOU_FOUND


def test_empty_and_all_nan_frames(rng: np.random.Generator) -> None:
    cool = (18 + rng.normal(0, 0.3, (120, 160))).astype(np.float32)
    for image in (cool, np.full((120, 160), np.nan, np.float32)):
        dets = HotSpotDetector()(image)
        assert len(dets) == 0
        assert set(dets.data) == {"temperature_max_c", "temperature_mean_c", "area_px"}


def test_nan_pixels_are_ignored(rng: np.random.Generator) -> None:
    image, boxes = person_scene(rng, [(100, 200, 100), (220, 200, 100)])
    image[:, 150:170] = np.nan  # an invalid band between the two
    image[150:160, 95:105] = np.nan  # a hole inside the first person
    dets = HotSpotDetector()(image)
    assert len(dets) == 2
    assert np.all(np.isfinite(dets.data["temperature_mean_c"]))
    assert np.all(_match_all(dets, boxes) >= BOX_IOU_FOUND)


def test_valid_mask_static_and_per_frame(rng: np.random.Generator) -> None:
    image, _ = person_scene(rng, [(60, 200, 100), (240, 200, 100)])
    static = np.ones(image.shape, bool)
    static[:, :160] = False
    assert len(HotSpotDetector(valid_mask=static)(image)) == 1
    per_frame = np.zeros(image.shape, bool)  # e.g. a NUC frame: nothing is valid
    assert len(HotSpotDetector()(image, valid_mask=per_frame)) == 0
    with pytest.raises(InvalidInputError, match="valid_mask must have shape"):
        HotSpotDetector()(image, valid_mask=np.ones((3, 3), bool))


def test_splits_two_people_side_by_side(rng: np.random.Generator) -> None:
    # bodies 16 % of the height wide on each side of the axis: 28 px apart they touch
    image, boxes = person_scene(rng, [(150, 210, 110), (178, 210, 110)])
    merged = HotSpotDetector(blob=BlobConfig(split=False))(image)
    assert len(merged) == 1  # the scene really is one blob
    split = HotSpotDetector()(image)
    assert len(split) == 2
    assert np.all(_match_all(split, boxes) >= 0.6)


def test_single_people_are_never_split(rng: np.random.Generator) -> None:
    for _ in range(10):
        height = rng.uniform(60, 120)
        image, _ = person_scene(rng, [(160, 220, height)])
        assert len(HotSpotDetector()(image)) == 1


def test_person_cut_by_the_seam_is_one_detection(rng: np.random.Generator) -> None:
    w = 770
    image, boxes = person_scene(
        rng, [(w - 3, 200, 100), (400, 200, 100)], shape=(240, w), wrap=True
    )
    plain = HotSpotDetector()(image)
    assert len(plain) == 3  # without wrap the seam cuts it in two
    dets = HotSpotDetector(wrap=True)(image)
    assert len(dets) == 2
    seam = dets[dets.xyxy[:, 2] > w - 0.5]
    assert len(seam) == 1
    assert -0.5 <= seam.xyxy[0, 0] < w - 0.5
    assert boxes[0][2] >= w  # the scene's truth wraps too
    np.testing.assert_allclose(seam.xyxy[0], xyxy_of(boxes[0]), atol=2.0)


def test_agc_uint8_frames(rng: np.random.Generator) -> None:
    image, boxes = person_scene(rng, [(100, 200, 100), (230, 200, 90)])
    agc = np.clip((image - 15.0) * 12.0, 0, 255).astype(np.uint8)
    dets = HotSpotDetector()(agc)
    assert len(dets) == 2
    assert {"intensity_max", "intensity_mean"} <= set(dets.data)
    assert "temperature_max_c" not in dets.data  # 8-bit levels are not °C
    assert np.all(_match_all(dets, boxes) >= BOX_IOU_FOUND)


def test_size_filter_hook(rng: np.random.Generator) -> None:
    image, _ = person_scene(rng, [(60, 200, 60), (200, 220, 120)])

    def tall(d: Detections) -> np.ndarray:
        return (d.xyxy[:, 3] - d.xyxy[:, 1]) > 90

    dets = HotSpotDetector(size_filter=tall)(image)
    assert len(dets) == 1 and dets.xyxy[0, 3] - dets.xyxy[0, 1] > 90
    with pytest.raises(InvalidInputError, match="size_filter must return"):
        HotSpotDetector(size_filter=lambda d: np.ones(1))(image)


def test_pixel_size_filters(rng: np.random.Generator) -> None:
    image, _ = person_scene(rng, [(60, 200, 40), (200, 220, 120)])
    dets = HotSpotDetector(blob=BlobConfig(min_height_px=60))(image)
    assert len(dets) == 1


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros((10, 10), np.uint16), "raw counts"),
        (np.zeros((10, 10, 3), np.float32), r"shape \(H, W\)"),
        (np.zeros((10, 10), np.int32), "uint8, uint16 or float32"),
    ],
)
def test_bad_images(image: np.ndarray, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        HotSpotDetector()(image)


def test_bad_config() -> None:
    with pytest.raises(InvalidInputError, match="window_c"):
        HotSpotDetector(window_c=(40, 24))
    with pytest.raises(InvalidInputError, match="min_aspect"):
        BlobConfig(min_aspect=3, max_aspect=2)


def test_real_thermal_frame_smoke(shared_data: Path) -> None:
    """Optris raw counts (no °C conversion known): AGC to 8-bit, the warm monitor is found."""
    raw = cv2.imread(
        str(shared_data / "thermal_video" / "optris" / "frame000000.png"), cv2.IMREAD_UNCHANGED
    )
    assert raw is not None and raw.dtype == np.uint16
    lo, hi = np.percentile(raw, [1, 99])
    agc = np.clip((raw - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)
    objects = BlobConfig(min_aspect=0.1, max_aspect=10.0, split=False)
    dets = HotSpotDetector(blob=objects)(agc)
    assert len(dets) >= 1
    assert np.all(dets.data["intensity_max"] > np.median(agc))
