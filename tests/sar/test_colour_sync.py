"""ColourScale limits and inversion; ThermalSync latency compensation."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.sar import STOPS_RGB, ColourScale, ThermalSync


def test_colour_scale_limits_and_stops() -> None:
    scale = ColourScale(10.0, 40.0)
    temps = np.array([-5.0, 10.0, 17.5, 25.0, 32.5, 40.0, 300.0])
    rgb = scale(temps)
    assert rgb.dtype == np.uint8 and rgb.shape == (7, 3)
    # clipped below / above the user's limits, the five stops at quarter steps
    assert rgb[0].tolist() == rgb[1].tolist() == STOPS_RGB[0].tolist()
    assert rgb[-1].tolist() == rgb[-2].tolist() == STOPS_RGB[-1].tolist()
    for k in range(5):
        assert rgb[1 + k].tolist() == STOPS_RGB[k].tolist()
    # other limits move the same colours
    assert ColourScale(0.0, 100.0)(np.array([50.0]))[0].tolist() == STOPS_RGB[2].tolist()
    # warmer is never bluer (monotone from blue to red)
    ramp = scale(np.linspace(10, 40, 500)).astype(int)
    assert np.all(np.diff(ramp[:, 0] - ramp[:, 2]) >= 0)


def test_colour_scale_round_trip_and_black() -> None:
    scale = ColourScale(15.0, 45.0)
    t = np.linspace(15.0, 45.0, 97)
    back = scale.temperature_from_rgb(scale(t))
    assert np.abs(back - t).max() <= (45 - 15) / 256 / 2 + 1e-5
    assert np.isnan(scale.temperature_from_rgb(np.zeros((2, 2, 3), np.uint8))).all()
    assert scale(np.array([np.nan])).tolist() == [[0, 0, 0]]
    with pytest.raises(InvalidInputError, match="low_c < high_c"):
        ColourScale(40.0, 10.0)
    with pytest.raises(InvalidInputError, match="RGB"):
        scale.temperature_from_rgb(np.zeros((4, 2)))


def test_thermal_sync_nearest_minus_latency() -> None:
    sync = ThermalSync(latency_s=0.045, mode="nearest", max_gap_s=0.03)
    assert sync.at(1.0) is None  # nothing yet
    for k in range(10):  # 25 Hz, image value = its time
        sync.add(k * 0.04, np.full((2, 2), k * 0.04, np.float32), nuc=(k == 3))
    got = sync.at(0.245)  # wants 0.200 → the frame at 0.20
    assert (
        got is not None and got.used_s == pytest.approx(0.20) and got.target_s == pytest.approx(0.2)
    )
    assert float(got.image_c[0, 0]) == pytest.approx(0.20)
    # wants 0.12, whose frame was a NUC (skipped): the others are 40 ms away, beyond max_gap
    assert sync.at(0.165) is None
    assert sync.skipped_nuc == 1
    loose = ThermalSync(latency_s=0.045, max_gap_s=0.05)
    for k in range(10):
        loose.add(k * 0.04, np.full((2, 2), k * 0.04, np.float32), nuc=(k == 3))
    got = loose.at(0.165)
    assert got is not None and abs(abs(got.offset_s) - 0.04) < 1e-9
    assert sync.at(2.0) is None  # too far from every frame


def test_thermal_sync_interpolates() -> None:
    sync = ThermalSync(latency_s=-0.01, mode="interpolate", max_gap_s=0.05)
    for k in range(5):
        sync.add(k * 0.04, np.full((1, 1), 10.0 * k, np.float32))
    got = sync.at(0.04)  # wants 0.05: a quarter from 0.04 to 0.08
    assert got is not None and got.offset_s == 0.0
    assert float(got.image_c[0, 0]) == pytest.approx(12.5, abs=1e-4)
    with pytest.raises(InvalidInputError, match="time order"):
        sync.add(0.0, np.zeros((1, 1)))
    with pytest.raises(InvalidInputError, match="mode"):
        ThermalSync(mode="cubic")
    with pytest.raises(InvalidInputError, match="max_gap_s"):
        ThermalSync(max_gap_s=0)


def test_latency_compensation_on_the_simulated_clocks() -> None:
    # the workcell's depth camera stamps its frames DEPTH_LATENCY_S late; with the true
    # latency the chosen thermal frame was exposed within half a frame period of the depth
    # frame, without it ~45 ms off
    from thermokit.sim import Workcell
    from thermokit.sim._scenario_workcell import DEPTH_LATENCY_S

    cell = Workcell(seed=5, rgb_scale=0.1)
    sched = [t for t in cell.thermal_sensor.schedule(0.0, 3.0) if not t.dropped]
    period = 1.0 / cell.thermal_sensor.params.frame_rate_hz
    offsets = {}
    for name, latency in (("compensated", cell.latency_s), ("none", 0.0)):
        sync = ThermalSync(latency, "nearest", max_gap_s=0.1, history=len(sched))
        for k, t in enumerate(sched):
            sync.add(t.timestamp_s, np.full((1, 1), k, np.float32), t.nuc)
        got = []
        for t_d in cell.depth_times(2.5)[5:]:
            match = sync.at(t_d + DEPTH_LATENCY_S)
            # (during a NUC the nearest radiometric frame is farther: those are left out)
            if match is not None and abs(match.offset_s) <= period / 2 + 0.003:
                got.append(abs(sched[int(match.image_c[0, 0])].capture_s - t_d))
        offsets[name] = np.array(got)
    assert len(offsets["compensated"]) > 50
    assert offsets["compensated"].max() < period / 2 + 0.006  # + the cameras' clock offsets
    assert offsets["none"].mean() > 0.03
