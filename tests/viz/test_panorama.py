"""Detections on the 360° panorama: seam-wrapped boxes, labels, invalid sectors."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.detect import Detections
from thermokit.viz import default_labels, render_panorama, track_rgb

W, H = 360, 120


def background() -> np.ndarray:
    img = np.zeros((H, W, 3), np.uint8)
    img[:] = (40, 0, 120)  # ironbow blue-purple
    return img


def box_mask(img: np.ndarray, tracker_id: int) -> np.ndarray:
    return np.all(img == np.array(track_rgb(tracker_id), np.uint8), axis=2)


def test_no_detections_returns_an_equal_copy() -> None:
    img = background()
    for dets in (None, Detections.empty()):
        out = render_panorama(img, dets)
        assert out is not img and np.array_equal(out, img)


def test_box_is_drawn_on_its_pixels_and_input_untouched() -> None:
    img = background()
    dets = Detections(np.array([[99.5, 39.5, 129.5, 99.5]], np.float32), tracker_id=np.array([3]))
    out = render_panorama(img, dets, labels=[""])
    assert np.array_equal(img, background())
    mask = box_mask(out, 3)
    rows, cols = np.nonzero(mask)
    # covers columns 100..129 and rows 40..99 (pixel centres), line width 2
    assert abs(cols.min() - 100) <= 1 and abs(cols.max() - 129) <= 1
    assert abs(rows.min() - 40) <= 1 and abs(rows.max() - 99) <= 1
    assert not mask[70, 115]  # the inside is not filled


def test_box_across_the_seam_is_drawn_in_two_open_parts() -> None:
    dets = Detections(
        np.array([[W - 10.5, 30.5, W + 9.5, 90.5]], np.float32), tracker_id=np.array([5])
    )
    mask = box_mask(render_panorama(background(), dets, labels=[""]), 5)
    cols = np.flatnonzero(mask.any(axis=0))
    assert set(cols) <= set(range(W - 12, W)) | set(range(12))
    assert mask[60, W - 10] and mask[60, 9]  # the outer sides of both parts
    assert not mask[60, W - 1] and not mask[60, 0]  # open at the seam
    assert mask[31, W - 1] and mask[31, 0]  # top edge continues across


def test_labels_default_and_custom() -> None:
    dets = Detections(
        np.array([[10, 40, 30, 90], [60, 40, 80, 90], [120, 40, 140, 90]], np.float32),
        tracker_id=np.array([3, -1, 7]),
        data={"distance_m": np.array([5.14, 2.0, np.nan])},
    )
    assert default_labels(dets) == ["#3 5.1 m", "2.0 m", "#7"]
    labelled = render_panorama(background(), dets)
    unlabelled = render_panorama(background(), dets, labels=["", "", ""])
    above = (slice(20, 40), slice(8, 60))  # label bar above the first box
    assert not np.array_equal(labelled[above], unlabelled[above])
    # a label bar is filled with the track colour
    assert box_mask(labelled, 3)[20:40].sum() > box_mask(unlabelled, 3)[20:40].sum() + 50


def test_label_of_a_box_at_the_top_goes_below() -> None:
    dets = Detections(np.array([[100, 0, 130, 50]], np.float32), tracker_id=np.array([1]))
    out = render_panorama(background(), dets, labels=["#1 9.9 m"])
    plain = render_panorama(background(), dets, labels=[""])
    diff = np.any(out != plain, axis=2)
    rows = np.flatnonzero(diff.any(axis=1))
    assert rows.min() >= 50


def test_invalid_sectors_are_darkened_and_hatched() -> None:
    img = np.full((H, W, 3), 200, np.uint8)
    invalid = np.zeros((H, W), bool)
    invalid[:, 100:160] = True
    out = render_panorama(img, None, invalid_mask=invalid)
    assert np.array_equal(out[~invalid], img[~invalid])
    inside = out[invalid].astype(float)
    assert inside.mean() < 0.5 * 200
    assert len(np.unique(inside[:, 0])) >= 2  # dark fill plus hatch lines


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ({"panorama_image_rgb": np.zeros((H, W), np.uint8)}, r"\(H, W, 3\)"),
        ({"panorama_image_rgb": np.zeros((H, W, 3), np.float32)}, "uint8"),
        ({"invalid_mask": np.zeros((H, W + 1), bool)}, "invalid_mask"),
        ({"invalid_mask": np.zeros((H, W), np.uint8)}, "invalid_mask"),
        ({"detections": Detections(np.zeros((2, 4), np.float32)), "labels": ["a"]}, "labels"),
    ],
)
def test_errors(args: dict, match: str) -> None:
    call = {"panorama_image_rgb": background(), **args}
    with pytest.raises(InvalidInputError, match=match):
        render_panorama(**call)
