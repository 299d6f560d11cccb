"""FLIR radiometric JPEGs: °C and metadata through flyr, on files written to the FLIR layout.

The files are built by ``tests/io/_rjpeg.py`` from chosen object temperatures with the FLIR
measurement model written out physically; the reader must give those temperatures back.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.io._rjpeg import FlirParams, raw_from_celsius, write_rjpeg
from thermokit import ThermokitError, ThermokitIOError
from thermokit.io import describe_conversions, has_flir_segment, read_flir_rjpeg, read_thermal_image

pytest.importorskip("flyr")


def _celsius_per_count(temperature_c: np.ndarray, params: FlirParams) -> np.ndarray:
    """Local slope dT / d(raw) of the measurement model (numerical, ±0.01 °C)."""
    d = 0.01
    up = raw_from_celsius(temperature_c + d, params)
    down = raw_from_celsius(temperature_c - d, params)
    return 2 * d / (up - down)


@pytest.mark.parametrize(
    "params",
    [
        FlirParams(),
        FlirParams(emissivity=0.7, object_distance_m=10.0, reflected_c=35.0, relative_humidity=0.8),
        FlirParams(ir_window_transmission=0.85, ir_window_c=5.0, atmospheric_c=-5.0),
    ],
    ids=["defaults", "low-emissivity-far", "window-cold-air"],
)
def test_rjpeg_temperatures_match_the_measurement_model(tmp_path: Path, params: FlirParams) -> None:
    rows, cols = np.mgrid[0:90, 0:120]
    temperature_c = -15.0 + 135.0 * cols / 119.0 + 5.0 * np.sin(rows / 9.0)
    path = tmp_path / "IR_0001.jpg"
    write_rjpeg(path, temperature_c, params)
    assert has_flir_segment(path)
    celsius, meta = read_flir_rjpeg(path)
    assert celsius.dtype == np.float32 and celsius.shape == (90, 120)
    # counts are integers: the reader can be off by half a count, plus float32 metadata
    allowed = 0.5 * _celsius_per_count(temperature_c, params) + 2e-3
    assert np.all(np.abs(celsius - temperature_c) <= allowed)
    assert meta.resolution_wh == (120, 90)
    assert meta.emissivity == pytest.approx(params.emissivity, rel=1e-6)
    assert meta.object_distance_m == pytest.approx(params.object_distance_m, rel=1e-6)
    assert meta.reflected_temperature_c == pytest.approx(params.reflected_c, abs=0.01)
    assert meta.atmospheric_temperature_c == pytest.approx(params.atmospheric_c, abs=0.01)
    assert meta.planck_b == pytest.approx(params.b) and meta.planck_o == params.o
    assert (meta.make, meta.model) == ("FLIR Systems AB", "thermokit test E4")


def test_the_common_loader_reads_rjpeg_as_celsius(tmp_path: Path) -> None:
    temperature_c = np.full((40, 50), 21.0)
    temperature_c[10:30, 20:28] = 34.0
    path = tmp_path / "flir.JPG"
    write_rjpeg(path, temperature_c)
    image, info = read_thermal_image(path)
    assert info.kind == "flir-rjpeg" and info.flir is not None
    assert image.dtype == np.float32
    assert image[20, 24] == pytest.approx(34.0, abs=0.05)
    assert image[0, 0] == pytest.approx(21.0, abs=0.05)
    note = describe_conversions([info, info])
    assert note is not None and "FLIR radiometric JPEG" in note and "2 images" in note
    assert "emissivity 0.95" in note


def test_emissivity_changes_the_temperature_read(tmp_path: Path) -> None:
    """Same scene, two emissivities: the file's own parameter is used, not a default."""
    temperature_c = np.full((20, 20), 60.0)
    low = replace(FlirParams(), emissivity=0.6)
    write_rjpeg(tmp_path / "a.jpg", temperature_c, FlirParams())
    write_rjpeg(tmp_path / "b.jpg", temperature_c, low)
    a, _ = read_flir_rjpeg(tmp_path / "a.jpg")
    b, _ = read_flir_rjpeg(tmp_path / "b.jpg")
    assert np.allclose(a, 60.0, atol=0.05) and np.allclose(b, 60.0, atol=0.05)
    raw_a = raw_from_celsius(temperature_c, FlirParams())
    raw_b = raw_from_celsius(temperature_c, low)
    assert abs(float(raw_a[0, 0] - raw_b[0, 0])) > 100  # the files really differ


def test_rjpeg_without_thermal_data_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "edited.jpg"
    write_rjpeg(path, None)
    assert has_flir_segment(path)
    with pytest.raises(ThermokitIOError, match="R-JPEG without readable thermal data"):
        read_thermal_image(path)


def test_plain_jpeg_is_not_flir(tmp_path: Path) -> None:
    path = tmp_path / "plain.jpg"
    assert cv2.imwrite(str(path), np.full((8, 8), 100, np.uint8))
    assert not has_flir_segment(path)
    with pytest.raises(ThermokitIOError, match="not a FLIR radiometric JPEG"):
        read_flir_rjpeg(path)
    image, info = read_thermal_image(path)
    assert info.kind == "grey8" and image.dtype == np.uint8
    png = tmp_path / "a.png"
    assert cv2.imwrite(str(png), np.zeros((4, 4), np.uint16))
    assert not has_flir_segment(png)
    assert not has_flir_segment(tmp_path / "missing.jpg")


def test_missing_flyr_names_the_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins

    path = tmp_path / "IR.jpg"
    write_rjpeg(path, np.full((10, 10), 30.0))
    real_import = builtins.__import__

    def fake_import(name: str, *args: object, **kwargs: object) -> object:
        if name == "flyr":
            raise ImportError("no flyr")
        return real_import(name, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ThermokitError, match=r"thermokit\[flir\]"):
        read_thermal_image(path)
