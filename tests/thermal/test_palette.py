"""Palettes, colorize, colour bar."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.thermal import (
    PALETTES,
    agc,
    apply_palette,
    auto_range,
    colorbar,
    colorize,
    palette_lut,
    with_colorbar,
)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luma of (..., 3) RGB."""
    return rgb.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])


# --- palette_lut --------------------------------------------------------------------------


@pytest.mark.parametrize("name", [*PALETTES, "inferno", "viridis_r"])
def test_lut_shape_and_dtype(name: str) -> None:
    lut = palette_lut(name)
    assert lut.shape == (256, 3)
    assert lut.dtype == np.uint8


def test_ironbow_anchors_and_order() -> None:
    lut = palette_lut("ironbow")
    assert tuple(lut[0]) == (0, 0, 0)  # black
    assert tuple(lut[153]) == (230, 70, 40)  # the red anchor at 0.60 * 255 = 153
    assert tuple(lut[255]) == (255, 255, 255)  # white
    r, g, b = (int(v) for v in lut[38])  # ~ deep blue anchor at 0.15
    assert b > 120 and b > 3 * r and g == 0
    r, g, b = (int(v) for v in lut[115])  # ~ magenta anchor at 0.45
    assert r > 150 and b > 100 and g < 50
    r, g, b = (int(v) for v in lut[191])  # ~ orange anchor at 0.75
    assert r > 240 and 100 < g < 180 and b < 20
    r, g, b = (int(v) for v in lut[230])  # ~ yellow anchor at 0.90
    assert r == 255 and g > 200 and b < 60
    # Luminance rises strictly from cold to hot: the image stays readable in grey.
    assert np.all(np.diff(luminance(lut)) > 0)


def test_white_and_black_hot() -> None:
    ramp = np.arange(256, dtype=np.uint8)
    np.testing.assert_array_equal(palette_lut("white-hot"), np.stack([ramp] * 3, axis=1))
    np.testing.assert_array_equal(palette_lut("black-hot"), np.stack([255 - ramp] * 3, axis=1))


def test_rainbow_goes_blue_green_red() -> None:
    lut = palette_lut("rainbow")
    assert tuple(lut[0]) == (0, 0, 255)
    assert tuple(lut[255]) == (255, 0, 0)
    assert int(lut[128, 1]) == 255 and lut[128, 0] < 10 and lut[128, 2] < 10


def test_matplotlib_colormap_by_name() -> None:
    reference = matplotlib.colormaps["magma"](np.linspace(0, 1, 256))[:, :3] * 255
    np.testing.assert_allclose(palette_lut("magma"), reference, atol=0.5)


@pytest.mark.parametrize("name", ["ironbowz", "", "Ironbow"])
def test_unknown_palette_lists_the_names(name: str) -> None:
    with pytest.raises(
        InvalidInputError, match="use one of ironbow, white-hot, black-hot, rainbow"
    ):
        palette_lut(name)


def test_palette_name_must_be_a_string() -> None:
    with pytest.raises(InvalidInputError, match="must be a string"):
        palette_lut(3)  # type: ignore[arg-type]


# --- apply_palette / colorize -------------------------------------------------------------


def test_apply_palette_known_values() -> None:
    image = np.array([[0, 100], [200, 255]], dtype=np.uint8)
    out = apply_palette(image, "white-hot")
    assert out.shape == (2, 2, 3)
    assert out.dtype == np.uint8
    np.testing.assert_array_equal(out, np.stack([image] * 3, axis=-1))
    np.testing.assert_array_equal(apply_palette(image)[0, 0], (0, 0, 0))  # ironbow default


def test_apply_palette_custom_table() -> None:
    lut = np.zeros((256, 3), np.uint8)
    lut[:, 1] = np.arange(256)[::-1]
    out = apply_palette(np.array([[0, 255]], np.uint8), lut)
    np.testing.assert_array_equal(out, [[[0, 255, 0], [0, 0, 0]]])


@pytest.mark.parametrize(
    ("image", "palette", "match"),
    [
        (np.zeros((2, 2), np.uint16), "ironbow", "image_u8 must be uint8, got uint16"),
        (np.zeros((2, 2), np.float32), "ironbow", "agc"),
        (np.zeros((2, 2, 3), np.uint8), "ironbow", r"shape \(H, W\)"),
        (np.zeros((0, 2), np.uint8), "ironbow", r"got \(0, 2\)"),
        (np.zeros((2, 2), np.uint8), np.zeros((255, 3), np.uint8), r"\(256, 3\) uint8"),
        (np.zeros((2, 2), np.uint8), np.zeros((256, 3), np.float32), r"\(256, 3\) uint8"),
    ],
)
def test_apply_palette_bad_input(image: np.ndarray, palette: object, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        apply_palette(image, palette)  # type: ignore[arg-type]


@pytest.mark.parametrize("palette", [*PALETTES, "inferno", "custom"])
def test_apply_palette_equals_the_table_lookup(rng: np.random.Generator, palette: str) -> None:
    """The fast path (cv2.applyColorMap) gives exactly ``lut[image]``, the reference lookup."""
    lut = rng.integers(0, 256, (256, 3), dtype=np.uint8) if palette == "custom" else None
    table = palette_lut(palette) if lut is None else lut
    chosen = palette if lut is None else lut
    every_level = np.arange(256, dtype=np.uint8).reshape(16, 16)
    image = rng.integers(0, 256, (61, 83), dtype=np.uint8)
    for case in (every_level, image, image[::3, ::-2], image[:1, :1], image.T):
        out = apply_palette(case, chosen)
        assert out.shape == (*case.shape, 3) and out.dtype == np.uint8
        np.testing.assert_array_equal(out, table[case])
    # one channel as (H, W, 1) gives (H, W, 3), not the lookup's (H, W, 1, 3)
    np.testing.assert_array_equal(apply_palette(image[:, :, None], chosen), table[image])
    np.testing.assert_array_equal(
        colorize(image, chosen, method="minmax"), table[agc(image, "minmax")]
    )


def test_palette_lut_is_a_fresh_writable_copy() -> None:
    lut = palette_lut("ironbow")
    lut[:] = 0  # the caller's copy: the cached table behind apply_palette is untouched
    assert palette_lut("ironbow").any() and apply_palette(np.full((1, 1), 255, np.uint8)).all()


def test_colorize_is_agc_then_palette(rng: np.random.Generator) -> None:
    image = rng.normal(2900, 200, (30, 40)).astype(np.uint16)
    for method in ("minmax", "percentile", "histeq", "clahe"):
        expected = apply_palette(agc(image, method), "ironbow")
        np.testing.assert_array_equal(colorize(image, "ironbow", method=method), expected)


def test_colorize_fixed_range_known_values() -> None:
    image = np.array([[20.0, 30.0, 40.0, np.nan]], np.float32)
    # (v - 20) / 20 * 255: 0, 127.5 -> 128, 255; NaN -> 0
    out = colorize(image, "white-hot", range_=(20, 40))
    np.testing.assert_array_equal(out[0, :, 0], [0, 128, 255, 0])
    assert out.shape == (1, 4, 3)


def test_colorize_bad_input() -> None:
    with pytest.raises(InvalidInputError, match="unknown palette"):
        colorize(np.zeros((2, 2), np.float32), "nope")
    with pytest.raises(InvalidInputError, match="unknown AGC method"):
        colorize(np.zeros((2, 2), np.float32), method="nope")
    with pytest.raises(InvalidInputError, match="lo < hi"):
        colorize(np.zeros((2, 2), np.float32), range_=(1, 1))


# --- colorbar -----------------------------------------------------------------------------


def strip_profile(bar: np.ndarray) -> np.ndarray:
    """(rows, 3) colours down the column of the bar that is coloured over most rows."""
    coloured = (bar.max(axis=2) > 0).sum(axis=0)
    column = int(np.argmax(coloured))
    rows = np.flatnonzero(bar[:, column].max(axis=1) > 0)
    return bar[rows.min() : rows.max() + 1, column]


def test_colorbar_shape_and_gradient() -> None:
    bar = colorbar("ironbow", (20.0, 40.0), height_px=288)
    assert bar.dtype == np.uint8
    assert bar.ndim == 3 and bar.shape[0] == 288 and bar.shape[2] == 3
    assert 40 < bar.shape[1] < 150
    profile = strip_profile(bar)
    assert len(profile) > 250
    assert tuple(profile[0]) == (255, 255, 255)  # hot at the top
    lum = luminance(profile)
    assert np.all(np.diff(lum) <= 0)  # cooling downwards
    assert lum[0] - lum[-1] > 240


def test_colorbar_labels_are_drawn_and_depend_on_the_range() -> None:
    a = colorbar("ironbow", (20.0, 40.0), height_px=200, width_px=120)
    b = colorbar("ironbow", (100.0, 300.0), height_px=200, width_px=120)
    assert a.shape == b.shape == (200, 120, 3)
    profile_cols = np.flatnonzero((a.max(axis=2) > 0).sum(axis=0) > 150)  # the colour strip
    labels_a, labels_b = a[:, profile_cols.max() + 6 :], b[:, profile_cols.max() + 6 :]
    assert (labels_a.min(axis=2) > 200).sum() > 50  # white text right of strip and ticks
    assert not np.array_equal(labels_a, labels_b)


def count_ticks(bar: np.ndarray) -> int:
    """Tick marks: white rows in the column just right of the colour strip."""
    coloured_rows = (bar.max(axis=2) > 0).sum(axis=0)
    strip_columns = np.flatnonzero(coloured_rows == coloured_rows.max())
    column = bar[:, strip_columns.max() + 1]
    return int((column.min(axis=1) == 255).sum())


def test_colorbar_tick_count() -> None:
    assert count_ticks(colorbar("ironbow", (20.0, 40.0), height_px=288)) == 5
    assert count_ticks(colorbar("ironbow", (20.0, 40.0), height_px=288, n_ticks=3)) == 3
    # A short bar draws fewer, still legible, labels (at least the two ends).
    short = count_ticks(colorbar("ironbow", (20.0, 40.0), height_px=40, n_ticks=30))
    assert 2 <= short < 5


def test_colorbar_black_hot_is_dark_at_the_top() -> None:
    profile = strip_profile(colorbar("black-hot", (0.0, 1.0), height_px=100, unit=""))
    assert luminance(profile[-1]) > 250  # white (cold) at the bottom
    assert np.all(np.diff(luminance(profile)) >= 0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"range_": (40.0, 20.0)}, "lo < hi"),
        ({"height_px": 20}, "height_px must be an int >= 32"),
        ({"n_ticks": 1}, "n_ticks must be an int >= 2"),
        ({"width_px": 20}, "too narrow for the labels"),
        ({"palette": "bogus"}, "unknown palette"),
    ],
)
def test_colorbar_bad_input(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"palette": "ironbow", "range_": (20.0, 40.0), "height_px": 100}
    args.update(kwargs)
    with pytest.raises(InvalidInputError, match=match):
        colorbar(**args)  # type: ignore[arg-type]


def test_with_colorbar(rng: np.random.Generator) -> None:
    image = rng.normal(30, 4, (64, 48)).astype(np.float32)
    rgb = colorize(image)
    bar = colorbar("ironbow", auto_range(image), height_px=64)
    out = with_colorbar(rgb, bar)
    assert out.shape == (64, 48 + bar.shape[1], 3)
    np.testing.assert_array_equal(out[:, :48], rgb)
    np.testing.assert_array_equal(out[:, 48:], bar)


def test_with_colorbar_bad_input() -> None:
    rgb = np.zeros((64, 48, 3), np.uint8)
    with pytest.raises(InvalidInputError, match=r"colorbar\(\.\.\., height_px=64\)"):
        with_colorbar(rgb, np.zeros((60, 30, 3), np.uint8))
    with pytest.raises(InvalidInputError, match=r"\(H, W, 3\)"):
        with_colorbar(np.zeros((64, 48), np.uint8), np.zeros((64, 30, 3), np.uint8))
    with pytest.raises(InvalidInputError, match="must be uint8"):
        with_colorbar(rgb.astype(np.float32), np.zeros((64, 30, 3), np.uint8))
