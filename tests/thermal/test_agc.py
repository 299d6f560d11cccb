"""AGC to 8 bit: known stretches, OpenCV parity for histeq, NaN and constant frames, stage."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from thermokit import InvalidInputError
from thermokit.thermal import METHODS, Agc, agc, auto_range

# --- known values -------------------------------------------------------------------------


def test_minmax_known_values() -> None:
    image = np.array([[0.0, 10.0], [20.0, 40.0]], dtype=np.float32)
    # v / 40 * 255: 0, 63.75 -> 64, 127.5 -> 128 (round half to even), 255
    np.testing.assert_array_equal(agc(image, "minmax"), [[0, 64], [128, 255]])


def test_percentile_known_values() -> None:
    image = np.arange(101, dtype=np.uint16).reshape(1, 101)  # 0 … 100
    out = agc(image, "percentile", low_pct=1, high_pct=99)  # range (1, 99)
    # (v - 1) / 98 * 255: 0 and 1 -> 0, 25 -> 62.45 -> 62, 50 -> 127.5 -> 128, 99, 100 -> 255
    assert out.dtype == np.uint8
    assert out.shape == (1, 101)
    assert [out[0, v] for v in (0, 1, 25, 50, 99, 100)] == [0, 0, 62, 128, 255, 255]


def test_fixed_range_in_image_units() -> None:
    image = np.array([[900, 1000, 1250], [1500, 2000, 2100]], dtype=np.uint16)
    # (v - 1000) / 1000 * 255, clipped: 900 -> 0, 1250 -> 63.75 -> 64, 1500 -> 127.5 -> 128
    expected = [[0, 0, 64], [128, 255, 255]]
    for method in ("minmax", "percentile"):
        np.testing.assert_array_equal(agc(image, method, range_=(1000, 2000)), expected)


def test_uint8_full_range_minmax_is_identity() -> None:
    image = np.arange(256, dtype=np.uint8).reshape(16, 16)
    np.testing.assert_array_equal(agc(image, "minmax"), image)


def test_flat_frame_percentiles_fall_back_to_minmax() -> None:
    image = np.zeros((20, 20), dtype=np.uint16)
    image[0, :3] = 500  # < 1 % hot pixels: both percentiles are 0
    out = agc(image, "percentile")
    assert out[0, 0] == 255
    assert out[5, 5] == 0


# --- constant, NaN, empty-ish frames ------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_constant_frame_is_mid_grey(method: str, dtype: type) -> None:
    image = np.full((12, 10), 37, dtype=dtype)
    out = agc(image, method)
    assert out.shape == (12, 10)
    if method == "clahe":  # CLAHE of a flat 128 image stays flat (up to its own rounding)
        assert len(np.unique(out)) == 1
    else:
        assert np.all(out == 128)


@pytest.mark.parametrize("method", METHODS)
def test_single_pixel(method: str) -> None:
    assert agc(np.array([[5.0]], np.float32), method).shape == (1, 1)


def test_nan_is_ignored_in_the_range_and_mapped_to_zero() -> None:
    image = np.array([[0.0, np.nan], [20.0, 40.0]], dtype=np.float32)
    np.testing.assert_array_equal(agc(image, "minmax"), [[0, 0], [128, 255]])
    image[0, 1] = np.inf  # inf is "no data" too, not the hottest pixel
    np.testing.assert_array_equal(agc(image, "minmax"), [[0, 0], [128, 255]])


@pytest.mark.parametrize("method", METHODS)
def test_all_nan_frame_is_black(method: str) -> None:
    out = agc(np.full((4, 4), np.nan, np.float32), method)
    assert out.dtype == np.uint8
    assert not out.any()


def test_constant_with_nan_is_mid_grey_and_zero() -> None:
    image = np.array([[30.0, np.nan]], dtype=np.float32)
    np.testing.assert_array_equal(agc(image, "minmax"), [[128, 0]])


# --- histogram equalisation ---------------------------------------------------------------


def test_histeq_known_values() -> None:
    image = np.array([[10, 20], [20, 30]], dtype=np.uint16)
    # cdf 1, 3, 4 over 10, 20, 30; (cdf - 1) * 255 / (4 - 1) = 0, 170, 255
    expected = [[0, 170], [170, 255]]
    np.testing.assert_array_equal(agc(image, "histeq"), expected)
    np.testing.assert_array_equal(agc(image.astype(np.float32), "histeq"), expected)


def test_histeq_matches_opencv_on_8bit_and_the_16bit_path_agrees(rng: np.random.Generator) -> None:
    image_u8 = np.clip(rng.normal(90, 25, (60, 80)), 0, 255).astype(np.uint8)
    reference = cv2.equalizeHist(image_u8)
    np.testing.assert_array_equal(agc(image_u8, "histeq"), reference)
    # The full-precision path (used for uint16 and float) must give the same answer.
    np.testing.assert_array_equal(agc(image_u8.astype(np.uint16), "histeq"), reference)
    np.testing.assert_array_equal(agc(image_u8.astype(np.float32), "histeq"), reference)


def test_histeq_uses_16bit_precision(rng: np.random.Generator) -> None:
    # 1000 distinct counts within 4 values of their high byte: an 8-bit cast keeps ~4 levels.
    image = (30000 + rng.permutation(1000)).astype(np.uint16).reshape(25, 40)
    assert len(np.unique(image >> 8)) <= 5
    out = agc(image, "histeq")
    assert len(np.unique(out)) > 200
    assert out.min() == 0
    assert out.max() == 255


def test_histeq_nan_pixels_are_zero_and_excluded() -> None:
    image = np.array([[10.0, np.nan], [20.0, 30.0]], dtype=np.float32)
    # over the 3 valid values: cdf 1, 2, 3 -> (cdf - 1) * 255 / 2 = 0, 127.5 -> 128, 255
    np.testing.assert_array_equal(agc(image, "histeq"), [[0, 0], [128, 255]])


def test_histeq_range_clips_before_equalising() -> None:
    image = np.array([[0, 10], [20, 1000]], dtype=np.uint16)
    # clipped to (10, 20): values 10, 10, 20, 20 -> cdf 2, 4 -> 0, 255
    np.testing.assert_array_equal(agc(image, "histeq", range_=(10, 20)), [[0, 0], [255, 255]])


# --- CLAHE --------------------------------------------------------------------------------


def test_clahe_is_clahe_of_the_percentile_stretch(rng: np.random.Generator) -> None:
    image = rng.normal(30.0, 3.0, (64, 96)).astype(np.float32)
    stretched = agc(image, "percentile")
    expected = cv2.createCLAHE(clipLimit=3.0, tileGridSize=(4, 4)).apply(stretched)
    np.testing.assert_array_equal(agc(image, "clahe", clip_limit=3.0, tile_grid=4), expected)


# --- properties ---------------------------------------------------------------------------

finite_images = hnp.arrays(
    np.float32,
    hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=12),
    elements=st.floats(-50.0, 500.0, width=32),
)


@settings(max_examples=60, deadline=None)
@given(image=finite_images, method=st.sampled_from(["minmax", "percentile", "histeq"]))
def test_agc_is_monotonic(image: np.ndarray, method: str) -> None:
    out = agc(image, method)
    order = np.argsort(image, axis=None, kind="stable")
    assert np.all(np.diff(out.ravel()[order].astype(int)) >= 0)


@settings(max_examples=60, deadline=None)
@given(image=finite_images)
def test_minmax_spans_0_to_255(image: np.ndarray) -> None:
    out = agc(image, "minmax")
    if image.min() < image.max():
        assert out[image == image.min()].max() == 0
        assert out[image == image.max()].min() == 255
    else:
        assert np.all(out == 128)


@settings(max_examples=40, deadline=None)
@given(image=finite_images)
def test_auto_range_as_fixed_range_gives_the_same_image(image: np.ndarray) -> None:
    lo, hi = auto_range(image, "percentile")
    if lo < hi:
        np.testing.assert_array_equal(agc(image, range_=(lo, hi)), agc(image))


# --- auto_range ---------------------------------------------------------------------------


def test_auto_range_known_values() -> None:
    image = np.arange(101, dtype=np.float32).reshape(1, 101)
    assert auto_range(image, "minmax") == (0.0, 100.0)
    assert auto_range(image, "percentile", low_pct=5, high_pct=90) == (5.0, 90.0)
    assert auto_range(image, "clahe") == (1.0, 99.0)
    image[0, 0] = np.nan
    assert auto_range(image, "minmax") == (1.0, 100.0)


def test_auto_range_errors() -> None:
    with pytest.raises(InvalidInputError, match="histeq maps values non-linearly"):
        auto_range(np.zeros((2, 2)), "histeq")
    with pytest.raises(InvalidInputError, match="no finite pixel"):
        auto_range(np.full((2, 2), np.nan), "minmax")


# --- bad input ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("image", "kwargs", "match"),
    [
        (np.zeros((4, 4, 3), np.uint8), {}, r"shape \(H, W\), got \(4, 4, 3\)"),
        (np.zeros((0, 4), np.uint8), {}, r"got \(0, 4\)"),
        (np.zeros((4,), np.uint8), {}, r"got \(4,\)"),
        (np.zeros((4, 4), np.int32), {}, "must be uint8, uint16 or float32/float64, got int32"),
        (np.zeros((4, 4), np.uint8), {"method": "gamma"}, r"unknown AGC method 'gamma'"),
        (np.zeros((4, 4), np.uint8), {"low_pct": 99, "high_pct": 1}, "low_pct < high_pct"),
        (np.zeros((4, 4), np.uint8), {"high_pct": 101}, "high_pct <= 100"),
        (np.zeros((4, 4), np.uint8), {"range_": (40, 20)}, "lo < hi"),
        (np.zeros((4, 4), np.uint8), {"range_": (np.nan, 20)}, "finite"),
        (np.zeros((4, 4), np.uint8), {"range_": 20}, r"pair \(lo, hi\)"),
        (np.zeros((4, 4), np.uint8), {"method": "clahe", "clip_limit": 0}, "clip_limit"),
        (np.zeros((4, 4), np.uint8), {"method": "clahe", "tile_grid": 0}, "tile_grid"),
    ],
)
def test_bad_input(image: np.ndarray, kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        agc(image, **kwargs)  # type: ignore[arg-type]


# --- Agc stage ----------------------------------------------------------------------------


def test_stage_without_smoothing_equals_agc(rng: np.random.Generator) -> None:
    stage = Agc("percentile", low_pct=2, high_pct=98)
    for _ in range(3):
        image = rng.normal(30, 5, (20, 30)).astype(np.float32)
        np.testing.assert_array_equal(stage(image), agc(image, low_pct=2, high_pct=98))
        assert stage.last_range == auto_range(image, low_pct=2, high_pct=98)


def test_stage_smoothing_known_values() -> None:
    stage = Agc("minmax", smoothing=0.5)
    assert stage.last_range is None
    first = stage(np.array([[0.0, 100.0]], np.float32))
    np.testing.assert_array_equal(first, [[0, 255]])  # first frame: its own range
    second = stage(np.array([[100.0, 200.0]], np.float32))
    # range 0.5 * (0, 100) + 0.5 * (100, 200) = (50, 150): 100 -> 127.5 -> 128, 200 -> 255
    assert stage.last_range == (50.0, 150.0)
    np.testing.assert_array_equal(second, [[128, 255]])
    # a frame without data is black and leaves the state alone
    assert not stage(np.full((1, 2), np.nan, np.float32)).any()
    assert stage.last_range is None
    stage(np.array([[50.0, 150.0]], np.float32))
    assert stage.last_range == (50.0, 150.0)


def test_stage_fixed_range_and_histeq() -> None:
    image = np.array([[10, 20], [20, 30]], dtype=np.uint16)
    np.testing.assert_array_equal(Agc("histeq")(image), [[0, 170], [170, 255]])
    fixed = Agc(range_=(10, 30))
    np.testing.assert_array_equal(fixed(image), [[0, 128], [128, 255]])
    assert fixed.last_range == (10.0, 30.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"smoothing": 1.0}, r"smoothing must be in \[0, 1\)"),
        ({"smoothing": -0.1}, r"smoothing must be in \[0, 1\)"),
        ({"method": "histeq", "smoothing": 0.5}, "no effect with histeq"),
        ({"range_": (0, 1), "smoothing": 0.5}, "fixed range_"),
        ({"method": "median"}, "unknown AGC method"),
    ],
)
def test_stage_bad_config(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Agc(**kwargs)  # type: ignore[arg-type]


def test_stage_checks_its_input() -> None:
    with pytest.raises(InvalidInputError, match="int32"):
        Agc()(np.zeros((2, 2), np.int32))
