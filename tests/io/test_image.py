"""read_image / write_image: bit depths, RGB order, corrupt and unsupported files."""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from thermokit import InvalidInputError, ThermokitIOError
from thermokit.io import read_image, write_image


@pytest.mark.parametrize("suffix", [".png", ".tif", ".tiff"])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_grey_round_trip(
    tmp_path: Path, rng: np.random.Generator, suffix: str, dtype: type
) -> None:
    image = rng.integers(0, np.iinfo(dtype).max, (17, 23), endpoint=True).astype(dtype)
    path = write_image(tmp_path / f"a{suffix}", image)
    assert path == tmp_path / f"a{suffix}"
    back = read_image(path)
    assert back.dtype == dtype
    assert back.shape == (17, 23)
    np.testing.assert_array_equal(back, image)


def test_rgb_is_rgb_in_memory_and_bgr_on_disk(tmp_path: Path) -> None:
    image = np.zeros((4, 5, 3), np.uint8)
    image[..., 0] = 255  # pure red
    image[0, 0] = (10, 20, 30)
    path = write_image(tmp_path / "red.png", image)
    np.testing.assert_array_equal(cv2.imread(str(path))[0, 1], (0, 0, 255))  # OpenCV's BGR
    back = read_image(path)
    assert back.shape == (4, 5, 3)
    np.testing.assert_array_equal(back, image)


def test_reads_uint16_values_exactly_as_stored(tmp_path: Path) -> None:
    image = np.array([[0, 1, 2467], [3729, 40000, 65535]], np.uint16)
    assert cv2.imwrite(str(tmp_path / "raw.png"), image)  # written by OpenCV, not by us
    np.testing.assert_array_equal(read_image(tmp_path / "raw.png"), image)
    assert read_image(str(tmp_path / "raw.png")).dtype == np.uint16


@settings(max_examples=25, deadline=None)
@given(
    image=hnp.arrays(np.uint16, hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=20)),
    suffix=st.sampled_from([".png", ".tif"]),
)
def test_uint16_round_trip_property(image: np.ndarray, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = write_image(Path(folder) / f"x{suffix}", image)
        np.testing.assert_array_equal(read_image(path), image)


def test_write_creates_parent_folders(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "er" / "x.png"
    write_image(path, np.zeros((2, 2), np.uint8))
    assert path.is_file()


# --- reading bad files --------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match=r"nope\.png does not exist: check the path"):
        read_image(tmp_path / "nope.png")


def test_directory_is_not_an_image(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match="is a directory"):
        read_image(tmp_path)


def test_garbage_bytes(tmp_path: Path) -> None:
    path = tmp_path / "garbage.png"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + b"definitely not an IHDR chunk" * 4)
    with pytest.raises(ThermokitIOError, match=r"garbage\.png could not be decoded"):
        read_image(path)


def test_truncated_png(tmp_path: Path, rng: np.random.Generator) -> None:
    ok, encoded = cv2.imencode(".png", rng.integers(0, 65535, (64, 64)).astype(np.uint16))
    assert ok
    data = encoded.tobytes()
    path = tmp_path / "truncated.png"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ThermokitIOError, match="corrupt, truncated"):
        read_image(path)


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.png"
    path.write_bytes(b"")
    with pytest.raises(ThermokitIOError, match="could not be decoded"):
        read_image(path)


def test_float_tiff_is_unsupported(tmp_path: Path) -> None:
    path = tmp_path / "celsius.tif"
    assert cv2.imwrite(str(path), np.full((3, 3), 21.5, np.float32))
    with pytest.raises(ThermokitIOError, match=r"celsius\.tif stores float32 values"):
        read_image(path)


def test_rgba_is_unsupported(tmp_path: Path) -> None:
    path = tmp_path / "rgba.png"
    assert cv2.imwrite(str(path), np.zeros((3, 3, 4), np.uint8))
    with pytest.raises(ThermokitIOError, match="has 4 channels of uint8, not supported"):
        read_image(path)


def test_16bit_colour_is_unsupported(tmp_path: Path) -> None:
    path = tmp_path / "rgb16.png"
    assert cv2.imwrite(str(path), np.zeros((3, 3, 3), np.uint16))
    with pytest.raises(ThermokitIOError, match="3 channels of uint16"):
        read_image(path)


# --- writing bad input --------------------------------------------------------------------


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((3, 3), np.float32),
        np.zeros((3, 3), np.int32),
        np.zeros((3, 3, 3), np.uint16),
        np.zeros((3, 3, 4), np.uint8),
        np.zeros((0, 3), np.uint8),
        np.zeros((3,), np.uint8),
    ],
    ids=["float32", "int32", "rgb16", "rgba", "empty", "1d"],
)
def test_write_bad_image(tmp_path: Path, image: np.ndarray) -> None:
    with pytest.raises(InvalidInputError, match=r"\(H, W\) uint8/uint16 or \(H, W, 3\) uint8"):
        write_image(tmp_path / "x.png", image)
    assert not (tmp_path / "x.png").exists()


def test_write_16bit_needs_png_or_tiff(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match=r"\.jpg cannot store 16-bit values"):
        write_image(tmp_path / "x.jpg", np.zeros((3, 3), np.uint16))


def test_write_unknown_format(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match="OpenCV cannot write"):
        write_image(tmp_path / "x.notaformat", np.zeros((3, 3), np.uint8))


def test_write_below_a_file(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("I am a file")
    with pytest.raises(ThermokitIOError, match="cannot create folder"):
        write_image(tmp_path / "file" / "x.png", np.zeros((3, 3), np.uint8))


def test_write_failure_is_reported(tmp_path: Path) -> None:
    (tmp_path / "taken.png").mkdir()  # a folder where the file should go
    with pytest.raises(ThermokitIOError, match=r"OpenCV failed to write .*taken\.png"):
        write_image(tmp_path / "taken.png", np.zeros((3, 3), np.uint8))
