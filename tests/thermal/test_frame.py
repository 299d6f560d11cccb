"""ThermalFrame and FrameSet: validation, °C / counts conversion, skew."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tests.tolerances import RADIOMETRY_KNOWN_VALUE_C
from thermokit import CalibrationError, InvalidInputError
from thermokit.thermal import (
    FrameSet,
    LeptonRadiometry,
    LinearRadiometry,
    PlanckRadiometry,
    ThermalFrame,
)


def counts_frame(**kwargs: object) -> ThermalFrame:
    image = np.array([[29815, 30315], [27315, 31315]], dtype=np.uint16)
    return ThermalFrame(image, **kwargs)  # type: ignore[arg-type]


# --- ThermalFrame -------------------------------------------------------------------------


def test_celsius_frame_smoke() -> None:
    image = np.full((3, 5), 21.5, dtype=np.float32)
    frame = ThermalFrame(image, camera_id="front", frame_index=7, timestamp_s=12.25, nuc=True)
    assert frame.resolution_wh == (5, 3)
    assert frame.is_celsius
    assert frame.celsius() is image
    assert (frame.camera_id, frame.frame_index, frame.timestamp_s, frame.nuc) == (
        "front",
        7,
        12.25,
        True,
    )
    assert isinstance(frame.timestamp_s, float)


def test_counts_frame_to_celsius_with_lepton() -> None:
    frame = counts_frame(radiometry=LeptonRadiometry())
    assert not frame.is_celsius
    assert frame.counts() is frame.image
    temperature_c = frame.celsius()
    assert temperature_c.dtype == np.float32
    assert temperature_c.shape == (2, 2)
    # centi-Kelvin: 29815 -> 25 °C, 30315 -> 30 °C, 27315 -> 0 °C, 31315 -> 40 °C
    np.testing.assert_allclose(
        temperature_c, [[25.0, 30.0], [0.0, 40.0]], atol=RADIOMETRY_KNOWN_VALUE_C
    )


def test_celsius_frame_to_counts_with_linear() -> None:
    image = np.array([[20.0, 21.0], [22.5, 30.0]], dtype=np.float32)
    frame = ThermalFrame(image, radiometry=LinearRadiometry(0.5, 10.0))
    # counts = (°C - 10) / 0.5
    np.testing.assert_array_equal(frame.counts(), np.array([[20, 22], [25, 40]], dtype=np.uint16))
    assert frame.counts().dtype == np.uint16


def test_counts_frame_without_radiometry_is_valid_but_has_no_celsius() -> None:
    frame = counts_frame(camera_id="left")
    np.testing.assert_array_equal(frame.counts(), frame.image)
    with pytest.raises(CalibrationError, match=r"'left' holds raw counts and has no radiometry"):
        frame.celsius()


def test_celsius_frame_without_radiometry_has_no_counts() -> None:
    frame = ThermalFrame(np.zeros((2, 2), np.float32))
    with pytest.raises(CalibrationError, match="no radiometry to convert back"):
        frame.counts()


def test_counts_outside_uint16_are_refused() -> None:
    frame = ThermalFrame(np.full((2, 2), 500.0, np.float32), radiometry=LeptonRadiometry())
    with pytest.raises(InvalidInputError, match=r"outside uint16 \[0, 65535\]"):
        frame.counts()


def test_single_pixel_frame() -> None:
    frame = ThermalFrame(np.array([[30000]], dtype=np.uint16), radiometry=LeptonRadiometry())
    assert frame.celsius().shape == (1, 1)


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros((4, 4), np.float64), "float32 °C or uint16 raw counts, got float64"),
        (np.zeros((4, 4), np.uint8), "got uint8"),
        (np.zeros((4, 4), np.int32), "got int32"),
        (np.zeros((4, 4, 3), np.float32), r"shape \(H, W\).*got \(4, 4, 3\)"),
        (np.zeros((0, 4), np.uint16), r"H, W > 0, got \(0, 4\)"),
        (np.zeros((4,), np.float32), r"got \(4,\)"),
        (np.array([[1.0, np.nan]], np.float32), "1 non-finite pixel"),
        (np.array([[np.inf, np.nan]], np.float32), "2 non-finite pixel"),
        ([[1.0, 2.0]], "must be a numpy array"),
    ],
)
def test_bad_images(image: object, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        ThermalFrame(image)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"camera_id": ""}, "camera_id must be a non-empty string"),
        ({"camera_id": 3}, "camera_id must be a non-empty string"),
        ({"frame_index": -1}, "frame_index must be >= 0"),
        ({"frame_index": 1.5}, "frame_index must be an int"),
        ({"frame_index": True}, "frame_index must be an int"),
        ({"timestamp_s": float("nan")}, "timestamp_s must be finite"),
        ({"timestamp_s": "noon"}, "timestamp_s must be a number"),
        ({"nuc": 1}, "nuc must be a bool"),
        ({"radiometry": "lepton"}, "radiometry must be a"),
    ],
)
def test_bad_metadata(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        counts_frame(**kwargs)


def test_numpy_scalars_are_accepted_as_python_types() -> None:
    frame = counts_frame(frame_index=np.int64(3), timestamp_s=np.float64(1.5), nuc=np.bool_(True))
    assert type(frame.frame_index) is int
    assert type(frame.nuc) is bool


@settings(max_examples=40, deadline=None)
@given(
    counts=hnp.arrays(
        np.uint16,
        hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=8),
        elements=st.integers(7400, 65535),
    ),
    use_planck=st.booleans(),
)
def test_counts_celsius_counts_round_trip(counts: np.ndarray, use_planck: bool) -> None:
    radiometry = (
        PlanckRadiometry(21106.77, 0.012545, 1501.0, 1.0, -7340.0)
        if use_planck
        else LeptonRadiometry()
    )
    raw = ThermalFrame(counts, radiometry=radiometry)
    hot = ThermalFrame(raw.celsius(), radiometry=radiometry)
    np.testing.assert_array_equal(hot.counts(), counts)


# --- FrameSet -----------------------------------------------------------------------------


def frame(camera_id: str, timestamp_s: float) -> ThermalFrame:
    return ThermalFrame(np.zeros((2, 3), np.float32), camera_id=camera_id, timestamp_s=timestamp_s)


def test_frameset_skew_present_missing() -> None:
    frames = {
        "front": frame("front", 10.000),
        "left": None,
        "rear": frame("rear", 10.004),
        "right": frame("right", 10.001),
    }
    fs = FrameSet(frames, index=42, timestamp_s=10.0)
    assert fs.skew_s == pytest.approx(0.004, abs=1e-12)
    assert list(fs.present()) == ["front", "rear", "right"]
    assert fs.missing() == ["left"]
    assert len(fs) == 4
    assert fs.index == 42


def test_frameset_one_or_no_frame_has_zero_skew() -> None:
    assert FrameSet({"a": frame("a", 3.0), "b": None}, 0, 3.0).skew_s == 0.0
    empty = FrameSet({"a": None, "b": None}, 0, 3.0)
    assert empty.skew_s == 0.0
    assert empty.present() == {}
    assert empty.missing() == ["a", "b"]


@pytest.mark.parametrize(
    ("frames", "index", "timestamp_s", "match"),
    [
        ({}, 0, 0.0, "non-empty dict"),
        ([frame("a", 0.0)], 0, 0.0, "non-empty dict"),
        ({"a": frame("b", 0.0)}, 0, 0.0, "key 'a' holds a frame of camera 'b'"),
        ({"a": np.zeros((2, 2))}, 0, 0.0, r"frames\['a'\] must be a ThermalFrame or None"),
        ({"a": None}, -1, 0.0, "index must be >= 0"),
        ({"a": None}, 0.5, 0.0, "index must be an int"),
        ({"a": None}, 0, float("inf"), "timestamp_s must be finite"),
        ({"a": None}, 0, None, "timestamp_s must be a number"),
    ],
)
def test_frameset_errors(frames: object, index: object, timestamp_s: object, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        FrameSet(frames, index, timestamp_s)  # type: ignore[arg-type]


def test_frame_info_holds_index_time_and_blind_columns() -> None:
    from thermokit.thermal import FrameInfo

    cols = np.array([False, True, True, False])
    info = FrameInfo(np.int64(7), 2, cols)
    assert info.index == 7 and type(info.index) is int
    assert info.time_s == 2.0 and type(info.time_s) is float
    assert info.blind_columns is not None and info.blind_columns.tolist() == cols.tolist()
    assert FrameInfo(0, 0.0).blind_columns is None


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((-1, 0.0), "index must be >= 0"),
        ((1.5, 0.0), "index must be an int"),
        ((True, 0.0), "index must be an int"),
        ((0, float("nan")), "time_s must be finite"),
        ((0, 0.0, np.zeros(3)), "blind_columns must be a"),
        ((0, 0.0, np.zeros((2, 3), bool)), "blind_columns must be a"),
    ],
)
def test_frame_info_refuses_bad_fields(args, match) -> None:
    from thermokit.thermal import FrameInfo

    with pytest.raises(InvalidInputError, match=match):
        FrameInfo(*args)


def test_require_frame_info_passes_a_frame_info_and_names_what_is_needed() -> None:
    from thermokit.thermal import FrameInfo, require_frame_info

    info = FrameInfo(2, 0.5)
    assert require_frame_info(info, "Stage.update()", "the time", "index, time_s") is info
    with pytest.raises(
        InvalidInputError,
        match=r"Stage.update\(\) needs the time: pass "
        r"frame=thermokit.thermal.FrameInfo\(index, time_s\), got float",
    ):
        require_frame_info(0.5, "Stage.update()", "the time", "index, time_s")
