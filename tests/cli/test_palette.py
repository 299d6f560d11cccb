"""``thermokit palette``: files and globs, ranges and radiometry, skipped files, real frames."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner, Result

from thermokit.cli import app
from thermokit.io import read_image

runner = CliRunner()


def invoke(*args: object) -> Result:
    return runner.invoke(app, ["palette", *(str(a) for a in args)])


def flat(result: Result) -> str:
    """The output as one line: rich's wrapping and box borders removed."""
    return " ".join(re.sub("[│╭╮╰╯─]", " ", result.output).split())


def ramp_u16(path: Path, lo: int = 1000, hi: int = 2000, shape: tuple[int, int] = (48, 64)) -> Path:
    """A left-to-right ramp of raw counts lo … hi, written by OpenCV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    image = np.tile(np.linspace(lo, hi, shape[1]).round().astype(np.uint16), (shape[0], 1))
    assert cv2.imwrite(str(path), image)
    return path


def luma(rgb: np.ndarray) -> np.ndarray:
    return rgb.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])


def test_one_image_to_a_file_with_known_grey_levels(tmp_path: Path) -> None:
    src = tmp_path / "raw.png"
    image = np.array([[1000, 1250], [1500, 2000]] * 16, np.uint16)  # (32, 2)
    assert cv2.imwrite(str(src), image)
    out = tmp_path / "result" / "coloured.png"
    result = invoke(src, "--palette", "white-hot", "--range", "1000,2000", "-o", out)
    assert result.exit_code == 0, result.output
    rgb = read_image(out)
    assert rgb.shape == (32, 2, 3)
    # (v - 1000) / 1000 * 255: 1000 -> 0, 1250 -> 63.75 -> 64, 1500 -> 127.5 -> 128, 2000 -> 255
    np.testing.assert_array_equal(rgb[:2, :, 0], [[0, 64], [128, 255]])
    assert "wrote 1 image(s)" in flat(result)


def test_several_images_and_globs_into_a_folder(tmp_path: Path) -> None:
    for i in range(3):
        ramp_u16(tmp_path / f"f{i}.png", 1000 + 100 * i, 2000)
    extra = ramp_u16(tmp_path / "other" / "g.png")
    out = tmp_path / "out"
    result = invoke(tmp_path / "f*.png", extra, "--palette", "rainbow", "-o", out)
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in out.iterdir())
    assert names == ["f0_rainbow.png", "f1_rainbow.png", "f2_rainbow.png", "g_rainbow.png"]
    rgb = read_image(out / "f0_rainbow.png")
    assert rgb.shape == (48, 64, 3)
    assert tuple(rgb[0, 0]) == (0, 0, 255)  # coldest column is rainbow blue
    assert tuple(rgb[0, -1]) == (255, 0, 0)  # hottest is red


def test_colorbar_is_appended(tmp_path: Path) -> None:
    src = ramp_u16(tmp_path / "raw.png", shape=(120, 80))
    result = invoke(src, "--colorbar", "-o", tmp_path / "out")
    assert result.exit_code == 0, result.output
    rgb = read_image(tmp_path / "out" / "raw_ironbow.png")
    assert rgb.shape[0] == 120 and rgb.shape[1] > 80 + 40
    bar = rgb[:, 80:]
    assert (bar.min(axis=2) > 200).sum() > 50  # white tick labels


def test_radiometry_lepton_range_in_celsius(tmp_path: Path) -> None:
    src = tmp_path / "lepton.png"
    # 29815 cK = 25 °C, 30315 = 30 °C, 30815 = 35 °C
    assert cv2.imwrite(str(src), np.array([[29815, 30315, 30815]] * 40, np.uint16))
    out = tmp_path / "x.png"
    args = ["--radiometry", "lepton", "--range", "25,35", "-p", "white-hot", "--colorbar"]
    result = invoke(src, *args, "-o", out)
    assert result.exit_code == 0, result.output
    np.testing.assert_array_equal(read_image(out)[0, :3, 0], [0, 128, 255])


def test_radiometry_linear(tmp_path: Path) -> None:
    src = tmp_path / "raw.png"
    # °C = 0.5 · counts - 10: 40 -> 10 °C, 60 -> 20 °C
    assert cv2.imwrite(str(src), np.array([[40, 60]], np.uint16))
    out = tmp_path / "x.png"
    args = ["--radiometry", "linear:0.5,-10", "--range", "10,20", "-p", "white-hot"]
    result = invoke(src, *args, "-o", out)
    assert result.exit_code == 0, result.output
    np.testing.assert_array_equal(read_image(out)[0, :, 0], [0, 255])


def test_radiometry_on_an_8bit_image_is_skipped(tmp_path: Path) -> None:
    good = ramp_u16(tmp_path / "good.png")
    grey = tmp_path / "grey.png"
    assert cv2.imwrite(str(grey), np.zeros((8, 8), np.uint8))
    result = invoke(good, grey, "--radiometry", "lepton", "-o", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert "skipped 1 of 2" in flat(result)
    assert "converts uint16 raw counts, this is uint8" in flat(result)


def test_unreadable_images_are_skipped_and_reported(tmp_path: Path) -> None:
    ramp_u16(tmp_path / "good.png")
    (tmp_path / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    result = invoke(
        tmp_path / "*.png", tmp_path / "missing.png", tmp_path / "none*.tif", "-o", tmp_path / "o"
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "o" / "good_ironbow.png").is_file()
    assert not (tmp_path / "o" / "broken_ironbow.png").exists()
    text = flat(result)
    assert "wrote 1 image(s)" in text
    assert "skipped 3 of 4" in text
    assert "could not be decoded" in text
    assert "does not exist" in text
    assert "no file matches" in text


def test_all_failed_gives_exit_code_1(tmp_path: Path) -> None:
    result = invoke(tmp_path / "missing.png", "-o", tmp_path / "o")
    assert result.exit_code == 1
    assert "wrote 0 image(s)" in flat(result)


def test_false_colour_input_is_inverted_then_recoloured(tmp_path: Path) -> None:
    from thermokit.thermal import palette_lut

    grey = np.tile(np.arange(256, dtype=np.uint8), (8, 1))
    src = tmp_path / "ironbow.png"
    assert cv2.imwrite(str(src), palette_lut("ironbow")[grey][:, :, ::-1])
    result = invoke(src, "--palette", "white-hot", "--method", "minmax", "-o", tmp_path / "o")
    assert result.exit_code == 0, result.output
    assert "inverted the ironbow palette (median error 0.0/255) on 1 image" in flat(result)
    np.testing.assert_array_equal(
        read_image(tmp_path / "o" / "ironbow_white-hot.png")[..., 0], grey
    )


def test_constant_image_with_colorbar_asks_for_a_range(tmp_path: Path) -> None:
    src = tmp_path / "flat.png"
    assert cv2.imwrite(str(src), np.full((40, 40), 3000, np.uint16))
    result = invoke(src, "--colorbar", "-o", tmp_path / "o")
    assert result.exit_code == 1
    assert "pass --range" in flat(result)
    ok = invoke(src, "--colorbar", "--range", "2000,4000", "-o", tmp_path / "o")
    assert ok.exit_code == 0, ok.output


def test_same_stem_is_not_overwritten(tmp_path: Path) -> None:
    a = ramp_u16(tmp_path / "a" / "x.png")
    b = ramp_u16(tmp_path / "b" / "x.png")
    result = invoke(a, b, "-o", tmp_path / "o")
    assert result.exit_code == 0
    assert "not overwritten" in flat(result)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--palette", "nope"], "unknown palette 'nope'"),
        (["--range", "40,20"], "LO must be smaller than HI"),
        (["--range", "warm"], "expected LO,HI"),
        (["--method", "gamma"], "expected one of minmax, percentile, histeq, clahe"),
        (["--method", "histeq", "--colorbar"], "non-linearly"),
        (["--radiometry", "sony"], "expected lepton"),
        (["--radiometry", "linear:1"], "expected linear:GAIN,OFFSET"),
        (["--radiometry", "lepton:0.5"], "resolution_k must be one of"),
    ],
)
def test_bad_options(tmp_path: Path, args: list[str], match: str) -> None:
    src = ramp_u16(tmp_path / "raw.png")
    result = invoke(src, *args, "-o", tmp_path / "o")
    assert result.exit_code == 2
    assert match in flat(result)
    assert not (tmp_path / "o").exists()


def test_out_must_not_be_a_file_for_several_images(tmp_path: Path) -> None:
    a, b = ramp_u16(tmp_path / "a.png"), ramp_u16(tmp_path / "b.png")
    (tmp_path / "taken").write_text("x")
    result = invoke(a, b, "-o", tmp_path / "taken")
    assert result.exit_code == 2
    assert "is a file" in flat(result)


def test_help_documents_the_units() -> None:
    result = runner.invoke(app, ["palette", "--help"])
    assert result.exit_code == 0
    text = flat(result)
    assert "raw counts for 16-bit images" in text
    assert "--radiometry" in text


# --- real data ----------------------------------------------------------------------------


def test_real_optris_frames_with_colorbar(shared_data: Path, tmp_path: Path) -> None:
    folder = shared_data / "thermal_video" / "optris"
    frames = sorted(folder.glob("*.png"))
    assert len(frames) >= 10
    out = tmp_path / "out"
    result = invoke(folder / "*.png", "--colorbar", "-o", out)
    assert result.exit_code == 0, result.output

    written = sorted(out.glob("*_ironbow.png"))
    assert [p.name for p in written] == [f"{p.stem}_ironbow.png" for p in frames]
    for src, dst in list(zip(frames, written, strict=True))[::25]:
        raw = read_image(src)
        assert raw.dtype == np.uint16 and raw.shape == (288, 382)
        rgb = read_image(dst)
        assert rgb.dtype == np.uint8
        assert rgb.shape[0] == 288 and rgb.shape[2] == 3 and 382 + 40 < rgb.shape[1] < 382 + 200

        # The picture: brighter colour for more counts (ironbow luminance rises with heat).
        image_luma = luma(rgb[:, :382]).ravel()
        order = np.argsort(raw, axis=None, kind="stable")
        assert np.all(np.diff(image_luma[order]) >= -1e-9)
        assert image_luma.max() - image_luma.min() > 200

        # The bar: the most-coloured column, top (hot) to bottom (cold), darkens monotonically.
        bar = rgb[:, 382:]
        column = int(np.argmax((bar.max(axis=2) > 0).sum(axis=0)))
        rows = np.flatnonzero(bar[:, column].max(axis=1) > 0)
        profile = luma(bar[rows.min() : rows.max() + 1, column])
        assert len(profile) > 250
        assert np.all(np.diff(profile) <= 0)
        assert profile[0] - profile[-1] > 240


def test_rjpeg_colorbar_is_labelled_in_celsius(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An R-JPEG is read as °C, so its colour bar says °C (raw PNGs: counts)."""
    from tests.io._rjpeg import write_rjpeg
    from thermokit.cli import _palette

    units: list[str] = []
    real = _palette.colorbar

    def spy(*args: object, **kwargs: object) -> np.ndarray:
        units.append(str(kwargs.get("unit")))
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(_palette, "colorbar", spy)
    scene = np.linspace(20.0, 40.0, 80, dtype=np.float32)[None].repeat(60, 0)
    write_rjpeg(tmp_path / "ir.jpg", scene)
    src = ramp_u16(tmp_path / "raw.png", shape=(60, 80))
    for path in (tmp_path / "ir.jpg", src):
        result = invoke(path, "--colorbar", "-o", tmp_path / "out")
        assert result.exit_code == 0, result.output
    assert units == ["°C", "counts"]
