"""Temporal calibration from a moving blob (thermokit.calib.track_blob / estimate_time_offset)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.calib._timesim import make_pair
from tests.tolerances import BLOB_CENTROID_PX, TEMPORAL_OFFSET_S, TEMPORAL_Z_MAX
from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.calib import (
    dejitter_timestamps,
    estimate_time_offset,
    find_blob,
    integer_lag_offset,
    track_blob,
)


def _tracks(pair, *, reported: bool = True):
    a = pair.thermal
    b = pair.rgb
    ta = a.reported_s if reported else a.capture_s
    tb = b.reported_s if reported else b.capture_s
    return (
        track_blob(list(zip(ta, a.images, strict=True))),
        track_blob(lambda: zip(tb, b.images, strict=True)),  # a fresh iterator per pass
    )


@pytest.fixture(scope="module")
def latency_pair():
    return make_pair(11, duration_s=12.0, thermal_latency_s=0.0437, missing_fraction=0.03)


def test_offset_within_a_millisecond_and_beats_integer_lags(latency_pair) -> None:
    ta, tb = _tracks(latency_pair)
    assert ta.skipped > 0 and ta.reasons.get("no blob", 0) == ta.skipped  # occluded frames
    res = estimate_time_offset(ta, tb)
    err = res.offset_s - latency_pair.true_offset_s
    assert abs(err) < TEMPORAL_OFFSET_S
    assert res.sigma_s > 0 and abs(err) / res.sigma_s < TEMPORAL_Z_MAX
    assert res.peak_correlation > 0.9
    assert res.warnings == []
    base = integer_lag_offset(ta, tb)
    assert abs(base - latency_pair.true_offset_s) > abs(err)


def test_offset_after_dejitter_of_jittered_streams() -> None:
    pair = make_pair(5, duration_s=12.0, rgb_latency_s=0.021, jitter_s=0.004)
    corrected = []
    for s in (pair.thermal, pair.rgb):
        d = dejitter_timestamps(s.reported_s, s.frame_indices)
        corrected.append(d.timestamps_s)
    ta = track_blob(list(zip(corrected[0], pair.thermal.images, strict=True)))
    tb = track_blob(list(zip(corrected[1], pair.rgb.images, strict=True)))
    res = estimate_time_offset(ta, tb)
    assert abs(res.offset_s - pair.true_offset_s) < TEMPORAL_OFFSET_S


def test_periodic_motion_is_reported_as_ambiguous() -> None:
    pair = make_pair(3, duration_s=8.0, periodic=True, thermal_latency_s=0.01)
    ta, tb = _tracks(pair)
    res = estimate_time_offset(ta, tb, max_offset_s=1.5)
    assert res.second_peak_ratio > 0.9
    assert any("ambiguous" in w for w in res.warnings)


def test_errors(latency_pair) -> None:
    ta, tb = _tracks(latency_pair)
    with pytest.raises(CalibrationError, match="edge of the search range"):
        estimate_time_offset(ta, tb, max_offset_s=0.02)
    other = make_pair(99, duration_s=12.0)
    _, tb_other = _tracks(other)
    with pytest.raises(CalibrationError, match="do not match"):
        estimate_time_offset(ta, tb_other)
    short = track_blob(
        list(
            zip(latency_pair.thermal.reported_s[:10], latency_pair.thermal.images[:10], strict=True)
        )
    )
    with pytest.raises(InvalidInputError, match="only 10 of 10 frames"):
        estimate_time_offset(short, tb)
    with pytest.raises(InvalidInputError, match="grid_step_s"):
        estimate_time_offset(ta, tb, grid_step_s=0.0)
    with pytest.raises(InvalidInputError, match="segments"):
        estimate_time_offset(ta, tb, segments=1)
    with pytest.raises(InvalidInputError, match="background"):
        track_blob([], background="mean")


def test_find_blob_centroid_and_rejections() -> None:
    rng = np.random.default_rng(0)
    rows, cols = np.mgrid[0:60, 0:80]
    u0, v0 = 31.37, 22.81
    img = np.exp(-((cols - u0) ** 2 + (rows - v0) ** 2) / (2 * 2.0**2)) + rng.normal(
        0, 0.01, (60, 80)
    )
    found = find_blob(img)
    assert not isinstance(found, str)
    assert np.hypot(found[0][0] - u0, found[0][1] - v0) < BLOB_CENTROID_PX
    assert find_blob(rng.normal(0, 0.01, (60, 80))) == "no blob"  # noise only
    assert find_blob(np.zeros((60, 80))) == "no blob"
    edge = np.exp(-((cols - 0.5) ** 2 + (rows - 30) ** 2) / (2 * 2.0**2))
    assert find_blob(edge) == "touches border"
    big = ((cols - 40) ** 2 + (rows - 30) ** 2 < 15**2) + rng.normal(0, 0.01, (60, 80))  # 15 %
    assert find_blob(big) == "too large"
    with pytest.raises(InvalidInputError, match="images must be"):
        find_blob(np.zeros((4, 4, 2)))


def test_track_counts_unreadable_frames() -> None:
    rows, cols = np.mgrid[0:40, 0:40]
    frames = []
    for k in range(6):
        img = np.exp(-((cols - 10 - 3 * k) ** 2 + (rows - 20) ** 2) / 8.0)
        frames.append((k * 0.1, img if k != 2 else None))
    tr = track_blob(frames, background="none")
    assert len(tr) == 5 and tr.frames == 6 and tr.reasons == {"unreadable": 1}
    assert np.all(np.diff(tr.timestamps_s) > 0)
    np.testing.assert_allclose(tr.uv[:, 0], [10, 13, 19, 22, 25], atol=1e-6)
