"""The blindspot scenario's drive with turns and the vehicle signals the simulator writes."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.io import read_vehicle_signals
from thermokit.sim import blindspot_scenario, build_scenario, simulate
from thermokit.sim._scenario_outdoor import (
    TURNS_RADIUS_M,
    TURNS_SPEED_MPS,
    TURNS_START_S,
    ArcDrive,
)
from thermokit.sim._scenarios import _vehicle_signals


def test_arc_drive_geometry() -> None:
    r = 4.0
    quarter = 0.5 * np.pi * r
    d = ArcDrive(((2.0, 0.0), (quarter, 1 / r), (3.0, 0.0), (quarter, -1 / r)), 2.0, start_s=1.0)
    assert d.state(0.5) == (0.0, 0.0, 0.0, 0.0)  # parked before the start
    x, y, h, v = d.state(1.0 + 1.0)  # end of the straight
    assert (x, y, h, v) == pytest.approx((2.0, 0.0, 0.0, 2.0))
    x, y, h, _ = d.state(1.0 + (2.0 + quarter) / 2.0)  # end of the left turn
    assert (x, y, h) == pytest.approx((2.0 + r, r, np.pi / 2))
    x, y, h, _ = d.state(1.0 + (2.0 + quarter / 2) / 2.0)  # half way round
    c = (2.0, r)  # the turn's centre
    assert np.hypot(x - c[0], y - c[1]) == pytest.approx(r)
    assert h == pytest.approx(np.pi / 4)
    x, y, h, v = d.state(100.0)  # parked at the end
    assert (x, y, h, v) == pytest.approx((2.0 + 2 * r, 2 * r + 3.0, 0.0, 0.0))
    np.testing.assert_allclose(d.pose(100.0)[:3, 3], [2.0 + 2 * r, 2 * r + 3.0, 0.0])
    with pytest.raises(InvalidInputError, match="positive length"):
        ArcDrive(((0.0, 0.0),), 1.0)
    with pytest.raises(InvalidInputError, match="speed_mps must be > 0"):
        ArcDrive(((1.0, 0.0),), 0.0)


def test_turns_drive_yaw_rate_and_heading() -> None:
    sc = blindspot_scenario(0, 20.0, drive="turns")
    assert sc.metadata["drive"] == "turns"
    s = _vehicle_signals(sc)
    heading = lambda t: np.arctan2(*sc.world_from_vehicle(t)[[1, 0], 0])  # noqa: E731
    # integrating the written yaw rate gives the true heading change
    for t0, t1 in ((0.0, 10.0), (5.0, 12.0), (0.0, 20.0)):
        true = np.angle(np.exp(1j * (heading(t1) - heading(t0))))
        assert s.yaw_change_rad(t0, t1) == pytest.approx(true, abs=0.02)
    turning = s.yaw_rate_rad_s[(s.time_s > 7.2) & (s.time_s < 10.5)]
    assert turning == pytest.approx(TURNS_SPEED_MPS / TURNS_RADIUS_M, rel=1e-3)  # left turn
    assert s.yaw_rate_rad_s.min() == pytest.approx(-TURNS_SPEED_MPS / TURNS_RADIUS_M, rel=1e-3)
    parked = s.time_s < TURNS_START_S - 0.01
    assert np.all(s.speed_mps[parked] == 0) and np.all(s.yaw_rate_rad_s[parked] == 0)
    assert np.median(s.speed_mps[s.time_s > 4]) == pytest.approx(TURNS_SPEED_MPS, rel=1e-6)
    # two more people at the junction than on the straight drive
    people = lambda scn: sum(o.class_name == "person" for o in scn.scene.objects)  # noqa: E731
    assert people(sc) == people(blindspot_scenario(0, 20.0)) + 2
    with pytest.raises(InvalidInputError, match="unknown drive 'zigzag'"):
        blindspot_scenario(0, 20.0, drive="zigzag")


def test_simulate_writes_vehicle_csv(tmp_path) -> None:
    rec = simulate("blindspot", tmp_path / "rec", seed=1, duration_s=0.2)
    s = read_vehicle_signals(rec.folder)
    assert s.time_s[0] == 0.0 and s.time_s[-1] <= 0.2 + 1e-9
    np.testing.assert_array_equal(s.yaw_rate_rad_s, 0.0)  # straight on
    parked = s.time_s < 0.4 * 0.2 - 1e-3  # parked for 40 % of the duration, then 1.5 m/s
    np.testing.assert_array_equal(s.speed_mps[parked], 0.0)
    np.testing.assert_allclose(s.speed_mps[s.time_s > 0.4 * 0.2 + 1e-3], 1.5)


def test_build_scenario_passes_the_drive() -> None:
    assert build_scenario("blindspot", drive="turns").metadata["drive"] == "turns"
    assert build_scenario("blindspot").metadata["drive"] == "straight"
    for name in ("parking", "calibration"):
        with pytest.raises(InvalidInputError, match="--drive applies to the blindspot"):
            build_scenario(name, drive="turns")
