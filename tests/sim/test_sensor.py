"""Sensor model: noise, fixed pattern, AGC, timing, NUC, dropped frames."""

from __future__ import annotations

import numpy as np
import pytest

from tests.tolerances import RADIOMETRY_ROUND_TRIP_C, SIM_FRAME_RATE_REL, SIM_NETD_REL
from thermokit import InvalidInputError
from thermokit.sim import SensorParams, ThermalSensor

_FLAT = SensorParams(column_fpn_c=0.0, row_fpn_c=0.0, vignetting=0.0, nuc_interval_s=None)


def _sensor(seed: int, params: SensorParams = _FLAT, wh: tuple[int, int] = (320, 240)):
    return ThermalSensor("cam0", wh, np.random.default_rng(seed), params)


@pytest.mark.parametrize("netd_c", [0.05, 0.1])
def test_noise_std_is_netd_on_a_flat_scene(netd_c: float) -> None:
    params = SensorParams(netd_c=netd_c, column_fpn_c=0.0, row_fpn_c=0.0, vignetting=0.0)
    sensor = _sensor(1, params)
    counts = sensor.counts_from_temperature(np.full((240, 320), 30.0, np.float32))
    assert counts.dtype == np.uint16
    celsius = sensor.radiometry.celsius_from_counts(counts)
    assert float(celsius.mean()) == pytest.approx(30.0, abs=0.01)
    assert float(celsius.std()) == pytest.approx(netd_c, rel=SIM_NETD_REL)


def test_fixed_pattern_is_fixed_and_temporal_noise_is_netd() -> None:
    params = SensorParams(netd_c=0.07, column_fpn_c=0.1, row_fpn_c=0.05, vignetting=0.0)
    sensor = _sensor(2, params)
    flat = np.full((240, 320), 25.0, np.float32)
    a, b = (sensor.radiometry.celsius_from_counts(sensor.counts_from_temperature(flat))
            for _ in range(2))  # fmt: skip
    assert float(np.std(a - b) / np.sqrt(2)) == pytest.approx(0.07, rel=SIM_NETD_REL)
    column_offsets = (a + b).mean(axis=0) / 2 - 25.0
    assert float(column_offsets.std()) == pytest.approx(np.hypot(0.1, 0.0), rel=0.15)
    assert float(np.corrcoef((a - 25).mean(0), (b - 25).mean(0))[0, 1]) > 0.9  # same pattern


def test_vignetting_darkens_the_corners_towards_the_housing() -> None:
    params = SensorParams(netd_c=0.0, column_fpn_c=0.0, row_fpn_c=0.0, vignetting=0.05,
                          housing_c=25.0)  # fmt: skip
    sensor = _sensor(3, params)
    c = sensor.radiometry.celsius_from_counts(
        sensor.counts_from_temperature(np.full((240, 320), 45.0, np.float32))
    )
    assert c[120, 160] == pytest.approx(45.0, abs=0.02)
    assert c[0, 0] == pytest.approx(25.0 + 20.0 * 0.95, abs=0.02)


def test_counts_are_14_bit_and_radiometry_round_trips() -> None:
    params = SensorParams(netd_c=0.0, column_fpn_c=0, row_fpn_c=0, vignetting=0)
    sensor = _sensor(4, params, (3, 1))
    temps = np.array([[-100.0, 20.0, 500.0]], np.float32)
    counts = sensor.counts_from_temperature(temps)
    assert counts[0, 0] == 0 and counts[0, 2] == 2**14 - 1
    back = sensor.radiometry.celsius_from_counts(counts)
    assert back[0, 1] == pytest.approx(20.0, abs=0.005 + RADIOMETRY_ROUND_TRIP_C)


def test_agc_ranges_differ_between_cameras() -> None:
    scene = np.tile(np.linspace(10, 40, 320, dtype=np.float32), (240, 1))
    ranges = []
    for seed in range(4):
        sensor = _sensor(seed, SensorParams(nuc_interval_s=None))
        timing = sensor.schedule(0.0, 0.1)[0]
        out = sensor.capture(scene, timing)
        assert out.agc_u8.dtype == np.uint8 and out.agc_u8.shape == (240, 320)
        ranges.append(out.agc_range_counts)
    assert len({(round(lo), round(hi)) for lo, hi in ranges}) == 4


def test_timestamps_near_27_hz_with_per_camera_offsets() -> None:
    params = SensorParams(nuc_interval_s=None, jitter_s=0.0005, timestamp_offset_s=0.003)
    schedules = [_sensor(s, params).schedule(0.0, 10.0) for s in range(3)]
    for sched in schedules:
        stamps = np.array([t.timestamp_s for t in sched])
        capture = np.array([t.capture_s for t in sched])
        assert np.median(np.diff(stamps)) == pytest.approx(1 / 27, rel=SIM_FRAME_RATE_REL)
        assert len(sched) == pytest.approx(270, abs=1)
        lag = stamps - capture
        assert float(np.std(lag)) == pytest.approx(0.0005, rel=0.15)
        assert [t.frame_index for t in sched] == list(range(len(sched)))
    starts = [s[0].capture_s for s in schedules]
    assert len(set(np.round(starts, 6))) == 3 and max(starts) < 1 / 27


def test_nuc_frames_are_frozen_and_flagged() -> None:
    params = SensorParams(nuc_interval_s=(1.5, 1.5), nuc_duration_s=0.5)
    sensor = _sensor(5, params, (40, 30))
    schedule = sensor.schedule(0.0, 5.0)
    nuc = np.array([t.nuc for t in schedule])
    assert 10 <= nuc.sum() <= 45  # ≈ 0.5 s per event at 27 Hz, 1–3 events in 5 s
    rng = np.random.default_rng(0)
    outputs = []
    for timing in schedule:
        image = None
        if sensor.needs_render(timing):
            image = rng.uniform(20, 30, (30, 40)).astype(np.float32)  # a changing scene
        outputs.append(sensor.capture(image, timing))
    for k, timing in enumerate(schedule):
        assert outputs[k].frame.nuc == timing.nuc
        if timing.nuc and k > 0:
            start = k
            while start > 0 and schedule[start - 1].nuc:
                start -= 1
            frozen = outputs[start - 1].frame.image if start > 0 else outputs[start].frame.image
            np.testing.assert_array_equal(outputs[k].frame.image, frozen)
        elif k > 0:
            assert not np.array_equal(outputs[k].frame.image, outputs[k - 1].frame.image)
    first_nuc = int(np.argmax(nuc))
    run = np.flatnonzero(~nuc[first_nuc:])[0]
    assert run == pytest.approx(0.5 * 27, abs=1.5)  # frozen for ≈ 0.5 s


def test_dropped_frames() -> None:
    sensor = _sensor(6, SensorParams(drop_probability=0.2, nuc_interval_s=None))
    dropped = np.array([t.dropped for t in sensor.schedule(0.0, 20.0)])
    assert dropped.mean() == pytest.approx(0.2, abs=0.04)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"netd_c": -0.1}, "netd_c must be finite and >= 0"),
        ({"frame_rate_hz": 0.0}, "frame_rate_hz"),
        ({"drop_probability": 1.0}, "drop_probability"),
        ({"bits": 20}, "bits"),
        ({"nuc_interval_s": (5.0, 2.0)}, "nuc_interval_s"),
    ],
)
def test_sensor_parameter_errors(kwargs: dict, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        SensorParams(**kwargs)


def test_capture_needs_an_image() -> None:
    sensor = _sensor(7)
    with pytest.raises(InvalidInputError, match="needs a rendered image"):
        sensor.capture(None, sensor.schedule(0.0, 0.1)[0])
    with pytest.raises(InvalidInputError, match="renders"):
        sensor.counts_from_temperature(np.zeros((10, 10), np.float32))
