"""read_thermal_image: grey as stored, palette images inverted, other colour images by luma.

Palette images are made here from a grey ramp with each known palette's table (and a JPEG
round trip at quality 90); the loader must name the palette and give the grey back within a
few levels. The calibration case is the issue's figure in miniature: a drawn chessboard whose
squares fall in the part of ironbow where the channel mean is flat (levels 110–160: magenta
to orange, all ≈ 115 as a mean).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.calib.test_detect import _views
from thermokit import ThermokitIOError
from thermokit.calib import BoardDetection, find_board
from thermokit.io import (
    KNOWN_PALETTES,
    describe_conversions,
    read_thermal_image,
    write_image,
)
from thermokit.thermal import palette_lut

#: Largest median / 99th-percentile grey error (levels) after a palette → JPEG → loader trip.
RAMP_MEDIAN_LEVELS = 1
RAMP_P99_LEVELS = 4


def _ramp() -> np.ndarray:
    x = np.arange(256, dtype=np.uint8)
    return np.repeat(np.repeat(x[None, :], 2, axis=1), 64, axis=0)  # (64, 512)


def _write_jpeg(path: Path, rgb: np.ndarray, quality: int = 90) -> Path:
    assert cv2.imwrite(str(path), rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    return path


@pytest.mark.parametrize("name", KNOWN_PALETTES)
@pytest.mark.parametrize("suffix", [".png", ".jpg"])
def test_palette_ramp_is_inverted(tmp_path: Path, name: str, suffix: str) -> None:
    grey = _ramp()
    rgb = palette_lut(name)[grey]
    path = tmp_path / f"ramp{suffix}"
    _write_jpeg(path, rgb) if suffix == ".jpg" else write_image(path, rgb)
    back, info = read_thermal_image(path)
    assert back.shape == grey.shape and back.dtype == np.uint8
    if name in ("white-hot", "black-hot"):  # grey saved as colour
        assert info.kind == "grey-as-rgb"
        if name == "black-hot":
            back = 255 - back
    else:
        assert info.kind == f"palette:{name}", info
        assert info.palette == name
        assert info.palette_error is not None and info.palette_error <= 3.0
    err = np.abs(back.astype(int) - grey)
    assert np.median(err) <= RAMP_MEDIAN_LEVELS
    assert np.percentile(err, 99) <= RAMP_P99_LEVELS


def test_random_colour_image_is_luma(tmp_path: Path, rng: np.random.Generator) -> None:
    rgb = rng.integers(0, 256, (40, 50, 3)).astype(np.uint8)
    back, info = read_thermal_image(write_image(tmp_path / "photo.png", rgb))
    assert info.kind == "false-colour:luma"
    assert info.palette is None and info.palette_error is not None
    luma = rgb.astype(float) @ [0.299, 0.587, 0.114]
    assert back.dtype == np.uint8
    assert np.abs(back - luma).max() <= 0.5 + 1e-9
    line = describe_conversions([info])
    assert line is not None and "luma" in line and "no known palette" in line


def test_colour_photo_with_flat_background_is_not_a_palette(tmp_path: Path) -> None:
    rgb = np.full((60, 80, 3), 255, np.uint8)  # white: on most palettes' hot end
    rgb[10:50, 10:40] = (30, 160, 60)
    rgb[15:45, 45:75] = (200, 40, 200)
    _, info = read_thermal_image(write_image(tmp_path / "logo.png", rgb))
    assert info.kind == "false-colour:luma"


def test_grey_as_rgb_and_grey_files(tmp_path: Path, rng: np.random.Generator) -> None:
    grey = rng.integers(0, 256, (20, 30)).astype(np.uint8)
    back, info = read_thermal_image(write_image(tmp_path / "g3.png", np.dstack([grey] * 3)))
    assert info.kind == "grey-as-rgb"
    np.testing.assert_array_equal(back, grey)
    back, info = read_thermal_image(write_image(tmp_path / "g8.png", grey))
    assert info.kind == "grey8" and info.palette_error is None
    np.testing.assert_array_equal(back, grey)
    raw = rng.integers(0, 65536, (20, 30)).astype(np.uint16)
    back, info = read_thermal_image(write_image(tmp_path / "g16.png", raw))
    assert info.kind == "grey16" and back.dtype == np.uint16
    np.testing.assert_array_equal(back, raw)
    assert describe_conversions([info]) is None


def test_four_channels(tmp_path: Path) -> None:
    grey = _ramp()
    bgra = np.dstack([palette_lut("ironbow")[grey][:, :, ::-1], np.full(grey.shape, 255, np.uint8)])
    assert cv2.imwrite(str(tmp_path / "opaque.png"), bgra)
    back, info = read_thermal_image(tmp_path / "opaque.png")
    assert info.kind == "palette:ironbow" and info.dropped_alpha
    np.testing.assert_array_equal(back, grey)
    line = describe_conversions([info, info])
    assert line is not None and "alpha channel on 2 images" in line
    bgra[0, 0, 3] = 128
    assert cv2.imwrite(str(tmp_path / "translucent.png"), bgra)
    with pytest.raises(ThermokitIOError, match="translucent alpha channel"):
        read_thermal_image(tmp_path / "translucent.png")


@pytest.mark.parametrize("suffix", [".png", ".jpg"])
def test_truncated_file(tmp_path: Path, suffix: str) -> None:
    rgb = palette_lut("ironbow")[_ramp()]
    ok, encoded = cv2.imencode(suffix, rgb[:, :, ::-1])
    assert ok
    data = encoded.tobytes()
    path = tmp_path / f"cut{suffix}"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ThermokitIOError, match=r"could not be decoded: it is corrupt, truncated"):
        read_thermal_image(path)


def test_describe_palette_line() -> None:
    from thermokit.io import ImageInfo

    infos = [ImageInfo("palette:ironbow", 2.1, "ironbow")] * 69
    assert describe_conversions(infos) == (
        "false-colour input: inverted the ironbow palette (median error 2.1/255) on 69 images"
    )


def test_ironbow_chessboard_is_found_as_often_as_the_grey_original(tmp_path: Path) -> None:
    board, views = _views("chess:9x6:25mm", 4, seed=5)
    lut = palette_lut("ironbow")
    found = {"grey": 0, "channel mean": 0, "loader": 0}
    for i, (counts, _) in enumerate(views):
        # board 6600 → 110, warm squares 7800 → 150: ironbow magenta → orange, mean ≈ 115
        grey = np.clip(np.rint(110 + (counts - 6600.0) * 40 / 1200), 0, 255).astype(np.uint8)
        rgb = lut[grey]
        loaded, info = read_thermal_image(write_image(tmp_path / f"v{i}.png", rgb))
        assert info.kind == "palette:ironbow"
        for key, image in (
            ("grey", grey),
            ("channel mean", rgb.mean(axis=2).astype(np.uint8)),
            ("loader", loaded),
        ):
            found[key] += isinstance(find_board(image, board), BoardDetection)
    assert found["loader"] == found["grey"] == len(views), found
    assert found["loader"] >= found["channel mean"], found


def test_palette_hint_gives_the_same_grey_and_falls_back(rng: np.random.Generator) -> None:
    """A sequence's palette hint only skips work: same result, full analysis when it misfits."""
    from thermokit.io import grey_from_rgb
    from thermokit.thermal import apply_palette

    smooth = cv2.GaussianBlur(rng.normal(0, 1, (120, 160)), (0, 0), 8)
    grey = np.rint((smooth - smooth.min()) / np.ptp(smooth) * 255).astype(np.uint8)
    rgb = apply_palette(grey, "ironbow")
    full, info = grey_from_rgb(rgb)
    hinted, hinted_info = grey_from_rgb(rgb, palette_hint="ironbow")
    assert info.kind == hinted_info.kind == "palette:ironbow"
    assert np.array_equal(full, hinted)
    assert np.abs(full.astype(int) - grey).max() <= 1
    # a wrong hint (a palette this image does not fit): the full analysis still finds ironbow
    wrong, wrong_info = grey_from_rgb(rgb, palette_hint="jet")
    assert wrong_info.kind == "palette:ironbow" and np.array_equal(wrong, full)
    # grey saved as colour with a colour palette as hint stays grey-as-rgb
    grey_rgb = np.repeat(grey[:, :, None], 3, axis=2)
    back, grey_info = grey_from_rgb(grey_rgb, palette_hint="ironbow")
    assert grey_info.kind == "grey-as-rgb" and np.array_equal(back, grey)
