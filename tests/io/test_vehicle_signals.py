"""vehicle.csv: the vehicle's yaw rate and speed (CAN / IMU) next to a recording's frames."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thermokit import InvalidInputError, ThermokitIOError
from thermokit.io import VEHICLE_FILE, VehicleSignals, read_vehicle_signals, write_vehicle_signals


def test_round_trip_and_integration(tmp_path) -> None:
    t = np.linspace(0.0, 4.0, 41)
    rate = 0.3 * np.sin(t)  # integral: 0.3 (1 − cos t)
    s = VehicleSignals(t, rate, np.full(41, 2.5))
    path = write_vehicle_signals(tmp_path, s)
    assert path == tmp_path / VEHICLE_FILE
    back = read_vehicle_signals(tmp_path)
    np.testing.assert_array_equal(back.time_s, t)
    np.testing.assert_array_equal(back.yaw_rate_rad_s, rate)
    np.testing.assert_array_equal(back.speed_mps, np.full(41, 2.5))
    # trapezoids of a 0.1 s grid: within 1e-3 rad of the exact integral
    assert back.yaw_change_rad(0.0, 3.0) == pytest.approx(0.3 * (1 - np.cos(3.0)), abs=1e-3)
    assert back.yaw_change_rad(3.0, 1.0) == pytest.approx(-back.yaw_change_rad(1.0, 3.0))
    assert back.covers(0.5, 3.9) and not back.covers(-0.1, 1.0)


def test_between_samples_and_beyond() -> None:
    s = VehicleSignals([0.0, 1.0], [0.0, 2.0])  # rate = 2 t
    assert s.yaw_change_rad(0.0, 0.5) == pytest.approx(0.25)  # ∫ 2t = t²
    assert s.yaw_change_rad(0.25, 0.75) == pytest.approx(0.75**2 - 0.25**2)
    assert s.yaw_change_rad(1.0, 2.0) == pytest.approx(2.0)  # the last rate is held
    assert s.yaw_change_rad(-1.0, 0.0) == pytest.approx(0.0)


@settings(max_examples=40, deadline=None)
@given(st.floats(-2, 2), st.floats(0, 10), st.floats(0, 10))
def test_constant_rate_is_exact(rate: float, a: float, b: float) -> None:
    s = VehicleSignals(np.linspace(0, 10, 7), np.full(7, rate))
    assert s.yaw_change_rad(a, b) == pytest.approx(rate * (b - a), abs=1e-9)


def test_speed_may_be_missing(tmp_path) -> None:
    (tmp_path / VEHICLE_FILE).write_text("time_s,yaw_rate_rad_s\n0,0.1\n1,0.1\n")
    s = read_vehicle_signals(tmp_path / VEHICLE_FILE)
    assert np.isnan(s.speed_mps).all()
    assert s.yaw_change_rad(0, 1) == pytest.approx(0.1)


def test_errors(tmp_path) -> None:
    with pytest.raises(ThermokitIOError, match=r"no vehicle signals.*time_s,yaw_rate_rad_s"):
        read_vehicle_signals(tmp_path)
    f = tmp_path / VEHICLE_FILE
    f.write_text("time,yaw\n0,0\n")
    with pytest.raises(ThermokitIOError, match="lacks the column"):
        read_vehicle_signals(f)
    f.write_text("time_s,yaw_rate_rad_s\n0,0\n1,abc\n")
    with pytest.raises(ThermokitIOError, match="line 3: not a number"):
        read_vehicle_signals(f)
    f.write_text("time_s,yaw_rate_rad_s\n1,0\n0,0\n")
    with pytest.raises(InvalidInputError, match="strictly increasing"):
        read_vehicle_signals(f)
    with pytest.raises(InvalidInputError, match="at least 2 samples"):
        VehicleSignals([0.0], [0.0])
    with pytest.raises(InvalidInputError, match="same length"):
        VehicleSignals([0.0, 1.0], [0.0])
    with pytest.raises(InvalidInputError, match="drop the rows without a yaw rate"):
        VehicleSignals([0.0, 1.0], [0.0, np.nan])
    with pytest.raises(InvalidInputError, match="takes VehicleSignals"):
        write_vehicle_signals(tmp_path, {"time_s": [0, 1]})  # type: ignore[arg-type]
