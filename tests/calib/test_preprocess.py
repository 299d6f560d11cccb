"""Thermal preprocessing chain for board detection."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.calib import PREPROCESSING, frame_problem, preprocess
from thermokit.calib._preprocess import (
    CLAHE_MIN_STEP_NOISE,
    preprocessing_chain,
    stretch_step_noise,
)
from thermokit.thermal import agc


def _ramp(dtype: type = np.uint16) -> np.ndarray:
    return (np.arange(64 * 48).reshape(48, 64) * 3 + 1000).astype(dtype)


def test_chain_order_and_polarity_filter() -> None:
    image = _ramp()
    names = [n for n, _ in preprocessing_chain(image)]
    assert names == ["stretch", "stretch-inverted", "clahe", "clahe-inverted"]
    assert [n for n, _ in preprocessing_chain(image, "normal")] == ["stretch", "clahe"]
    assert [n for n, _ in preprocessing_chain(image, "inverted")] == [
        "stretch-inverted",
        "clahe-inverted",
    ]
    assert tuple(PREPROCESSING) == tuple(names)


def test_stretch_is_uint8_and_inversion_is_exact() -> None:
    image = _ramp()
    out = preprocess(image, "stretch")
    assert out.dtype == np.uint8 and out.shape == image.shape
    # 0.1 / 99.9 % percentiles: the ends saturate, the range is used
    assert out.min() == 0 and out.max() == 255
    np.testing.assert_array_equal(preprocess(image, "stretch-inverted"), 255 - out)
    clahe = preprocess(image, "clahe")
    np.testing.assert_array_equal(preprocess(image, "clahe-inverted"), 255 - clahe)


def test_wide_stretch_keeps_a_small_hot_board_contrasty() -> None:
    """Hot holes covering 0.3 % of the frame: the 0.1–99.9 % stretch keeps their contrast.

    The board is just below the ceiling's temperature (the simulator's calibration room): the
    0.1–99.9 % stretch keeps the board-vs-hole contrast, a 1–99 % display stretch squeezes it.
    """
    rng = np.random.default_rng(0)
    room = 2000 + rng.normal(0, 3, (240, 320))
    room[:40] += 300  # a warmer ceiling: the top of a 1–99 % display range
    room[100:130, 100:150] = 2200  # board
    room[104:124:4, 104:144:4] = 3600  # 50 hot holes of 5 px (0.33 % of the frame)
    room[105:125:4, 104:144:4] = 3600
    room[104:124:4, 105:145:4] = 3600
    room[105:125:4, 105:145:4] = 3600
    room[106:126:4, 104:144:4] = 3600
    counts = room.astype(np.uint16)
    out = preprocess(counts, "stretch")
    display = agc(counts, "percentile", low_pct=1, high_pct=99)
    hole, board = (104, 104), (102, 102)
    assert int(out[hole]) - int(out[board]) > 200
    assert int(display[hole]) - int(display[board]) < 100


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_bit_depths(dtype: type) -> None:
    image = (
        _ramp(np.float32).astype(dtype)
        if dtype is not np.uint8
        else (_ramp() % 256).astype(np.uint8)
    )
    for name in PREPROCESSING:
        out = preprocess(image, name)
        assert out.dtype == np.uint8 and out.shape == image.shape


def test_frame_problems() -> None:
    assert frame_problem(_ramp()) is None
    assert "constant frame" in frame_problem(np.full((48, 64), 1234, np.uint16))
    assert "too small" in frame_problem(np.zeros((8, 8), np.uint16))
    assert "no finite value" in frame_problem(np.full((48, 64), np.nan, np.float32))
    rng = np.random.default_rng(3)
    noise = (5000 + rng.normal(0, 10, (48, 64))).astype(np.uint16)
    assert "no contrast above the sensor noise" in frame_problem(noise)
    noise[10:20, 10:30] += 200  # 20 σ of contrast: might be a board
    assert frame_problem(noise) is None


def test_bad_arguments() -> None:
    with pytest.raises(InvalidInputError, match="unknown preprocessing 'sharpen'"):
        preprocess(_ramp(), "sharpen")
    with pytest.raises(InvalidInputError, match="polarity must be one of"):
        list(preprocessing_chain(_ramp(), "both"))


def test_stretch_step_noise_and_the_clahe_switch() -> None:
    """One stretch grey level in noise σ; a flat frame (range < 255 × 0.15 σ) gets no CLAHE."""
    rng = np.random.default_rng(3)
    sigma = 10.0
    noise = rng.normal(6000, sigma, (240, 320))
    flat = noise.astype(np.uint16)
    step = stretch_step_noise(flat)
    # a Gaussian's 0.1 … 99.9 % range is 6.18 σ; the MAD noise estimate sees the rounding too
    assert step == pytest.approx(6.18 / 255, rel=0.1)
    assert step <= CLAHE_MIN_STEP_NOISE
    warm = flat.copy()
    warm[100:140, 100:200] += 2000  # a warm object: 2000 counts ≫ 255 × 0.15 σ
    assert stretch_step_noise(warm) > CLAHE_MIN_STEP_NOISE
    assert [n for n, _ in preprocessing_chain(warm, clahe=False)] == [
        "stretch",
        "stretch-inverted",
    ]
    assert np.isnan(stretch_step_noise(np.full((240, 320), 5, np.uint16)))  # constant frame
