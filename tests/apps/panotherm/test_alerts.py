"""PanoTherm's default blind-spot zones (built from thermokit.rules)."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.apps.panotherm import default_zones
from thermokit.rules import Zone
from thermokit.sim import CAR_LENGTH_M, CAR_WIDTH_M


def test_default_zones_known_points() -> None:
    zones = {z.name: z for z in default_zones(CAR_LENGTH_M, CAR_WIDTH_M)}
    assert set(zones) == {"left_blind_spot", "right_blind_spot", "front", "rear"}
    assert all(isinstance(z, Zone) and z.frame == "vehicle" for z in zones.values())
    hx, hy = CAR_LENGTH_M / 2, CAR_WIDTH_M / 2
    probes = {
        "left_blind_spot": (-1.0, hy + 1.0),  # beside the rear door, left (y > 0)
        "right_blind_spot": (-1.0, -hy - 1.0),
        "front": (hx + 1.0, 0.0),
        "rear": (-hx - 1.0, 0.0),
    }
    for name, xy in probes.items():
        hits = [other for other, z in zones.items() if z.contains([xy])[0]]
        assert hits == [name]
    # the car itself and far away are in no zone
    for xy in [(0.0, 0.0), (hx - 0.1, hy - 0.1), (30.0, 0.0), (0.0, hy + 10.0)]:
        assert not any(z.contains([xy])[0] for z in zones.values())


def test_default_zones_sizes() -> None:
    # a 4 m × 2 m car: side zones from the mirror (1.5 m behind the front, x = 0.5) to 3 m
    # behind the rear (x = -5), 3 m wide; front 2 m deep and 2 + 2 × 0.5 m wide; rear 3 × 2 m
    zones = {z.name: z for z in default_zones(4.0, 2.0)}
    assert zones["left_blind_spot"].area_m2 == pytest.approx(5.5 * 3.0)
    assert zones["right_blind_spot"].area_m2 == pytest.approx(5.5 * 3.0)
    assert zones["front"].area_m2 == pytest.approx(2.0 * 3.0)
    assert zones["rear"].area_m2 == pytest.approx(3.0 * 2.0)


def test_default_zones_do_not_overlap() -> None:
    zones = default_zones(CAR_LENGTH_M, CAR_WIDTH_M)
    g = np.linspace(-12.0, 12.0, 241) + 0.013  # off the zone edges
    pts = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    count = sum(z.contains(pts).astype(int) for z in zones)
    assert count.max() == 1


def test_default_zones_errors() -> None:
    with pytest.raises(InvalidInputError, match="car_length_m"):
        default_zones(0.0, 1.8)
    with pytest.raises(InvalidInputError, match="mirror_from_front_m"):
        default_zones(4.5, 1.8, mirror_from_front_m=5.0)
