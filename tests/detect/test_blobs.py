"""The blob stage's morphology: openings and closings of any kernel size keep blobs in place."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit.detect import BlobConfig, HotSpotDetector
from thermokit.detect._blobs import clean_mask


def _rectangle_image(
    col0: int, row0: int, col1: int, row1: int, shape: tuple[int, int] = (60, 120)
) -> np.ndarray:
    """Cold background with one warm rectangle, inclusive pixel ranges; columns wrap."""
    image = np.full(shape, 12.0, np.float32)
    cols = np.arange(col0, col1 + 1) % shape[1]
    image[row0 : row1 + 1, cols] = 33.0
    return image


@pytest.mark.parametrize("close_px", [0, 2, 3, 4, 5])
@pytest.mark.parametrize("open_px", [0, 2, 3, 4, 5, 6])
def test_no_kernel_size_moves_the_box_of_a_rectangle(open_px: int, close_px: int) -> None:
    # an even kernel used to shift every box by +1 px (erode and dilate with the same anchor)
    image = _rectangle_image(40, 10, 51, 41)
    blob = BlobConfig(open_px=open_px, close_px=close_px, split=False)
    dets = HotSpotDetector(blob=blob)(image)
    assert len(dets) == 1
    np.testing.assert_array_equal(dets.xyxy[0], [39.5, 9.5, 51.5, 41.5])


@pytest.mark.parametrize("open_px", [2, 3, 4])
def test_rectangle_across_the_seam_keeps_its_box(open_px: int) -> None:
    w = 120
    image = _rectangle_image(w - 5, 10, w + 6, 41, shape=(60, w))
    blob = BlobConfig(open_px=open_px, close_px=open_px, split=False)
    dets = HotSpotDetector(blob=blob, wrap=True)(image)
    assert len(dets) == 1
    np.testing.assert_array_equal(dets.xyxy[0], [w - 5.5, 9.5, w + 6.5, 41.5])


@pytest.mark.parametrize("size", [2, 3, 4, 6])
def test_opening_is_an_opening(size: int) -> None:
    # anti-extensive (never adds a pixel) and idempotent, and removes specks smaller than it
    rng = np.random.default_rng(3)
    mask = (rng.random((50, 70)) < 0.3).astype(np.uint8)
    mask[10:30, 20:35] = 1
    config = BlobConfig(open_px=size, close_px=0)
    opened, _ = clean_mask(mask, config, wrap=False)
    assert not (opened & ~mask.astype(bool)).any()
    again, _ = clean_mask(opened, config, wrap=False)
    np.testing.assert_array_equal(again, opened)
    block = opened[10:30, 20:35].astype(bool)
    assert block.any(axis=0).all() and block.any(axis=1).all()  # the block keeps its extent
    assert block[3:-3, 3:-3].all()
    speck = np.zeros((20, 20), np.uint8)
    speck[5, 5] = 1
    assert not clean_mask(speck, config, wrap=False)[0].any()


@pytest.mark.parametrize("size", [2, 4])
def test_closing_fills_a_gap_without_growing_the_blob(size: int) -> None:
    mask = np.zeros((40, 40), np.uint8)
    mask[5:30, 10:15] = 1
    mask[5:30, 16:21] = 1  # one-column gap
    _, closed = clean_mask(mask, BlobConfig(open_px=0, close_px=size), wrap=False)
    rows, cols = np.nonzero(closed)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (5, 29, 10, 20)
    assert closed[5:30, 15].all()
