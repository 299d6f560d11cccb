"""box_iou: planar and across a panorama seam, hand-computed."""

from __future__ import annotations

import numpy as np
import pytest

from tests.tolerances import IOU_ATOL
from thermokit import InvalidInputError
from thermokit.track import box_iou


def test_planar_known_values() -> None:
    a = np.array([[0, 0, 10, 10], [0, 0, 2, 2]])
    b = np.array([[5, 0, 15, 10], [20, 20, 30, 30], [0, 0, 10, 10]])
    iou = box_iou(a, b)
    # 5 x 10 overlap of two 100 px^2 boxes: 50 / 150
    np.testing.assert_allclose(iou[0], [1 / 3, 0, 1], atol=IOU_ATOL)
    # a 2 x 2 box inside a 10 x 10 one: 4 / 100
    np.testing.assert_allclose(iou[1], [0, 0, 0.04], atol=IOU_ATOL)


def test_across_the_seam_known_values() -> None:
    w = 100.0
    b = np.array([[0, 0, 10, 10]])  # just right of the seam
    a = np.array(
        [
            [95, 0, 105, 10],  # wraps: overlaps columns 0..5 of b -> 50 / 150
            [92, 0, 102, 10],  # overlaps 0..2 -> 20 / 180
            [90, 0, 100, 10],  # touches the seam only -> 0
            [-5, 0, 5, 10],  # the same box as the first, written on the left of the seam
        ]
    )
    iou = box_iou(a, b, wrap_width=w)
    np.testing.assert_allclose(iou[:, 0], [1 / 3, 1 / 9, 0, 1 / 3], atol=IOU_ATOL)
    np.testing.assert_allclose(box_iou(a, b)[:, 0], [0, 0, 0, 1 / 3], atol=IOU_ATOL)
    # symmetric
    np.testing.assert_allclose(box_iou(b, a, wrap_width=w)[0], iou[:, 0], atol=IOU_ATOL)


def test_empty_shapes() -> None:
    assert box_iou(np.zeros((0, 4)), np.zeros((3, 4))).shape == (0, 3)
    assert box_iou(np.zeros((2, 4)), np.zeros((0, 4)), wrap_width=10).shape == (2, 0)


def test_zero_area_boxes_give_zero() -> None:
    assert box_iou(np.array([[1, 1, 1, 1]]), np.array([[1, 1, 1, 1]]))[0, 0] == 0.0


def test_errors() -> None:
    with pytest.raises(InvalidInputError, match=r"a_xyxy must have shape \(N, 4\)"):
        box_iou(np.zeros((2, 3)), np.zeros((1, 4)))
    with pytest.raises(InvalidInputError, match="wrap_width must be a finite number > 0"):
        box_iou(np.zeros((1, 4)), np.zeros((1, 4)), wrap_width=0)
