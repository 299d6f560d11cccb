"""PanoTherm's blind-spot alert zones around the car, built from :mod:`thermokit.rules`.

The layout (which zones, where, how large) is specific to a vehicle-mounted rig, so it stays
in the app; the zones themselves, the :class:`~thermokit.rules.ZoneMonitor` stage and its
:class:`~thermokit.rules.Event` s live in :mod:`thermokit.rules`.
"""

from __future__ import annotations

import numpy as np

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError
from thermokit.rules import Zone


def default_zones(
    car_length_m: float,
    car_width_m: float,
    *,
    side_width_m: float = 3.0,
    rear_extent_m: float = 3.0,
    front_extent_m: float = 2.0,
    mirror_from_front_m: float = 1.5,
) -> list[Zone]:
    """The four alert zones of a car (vehicle frame, origin at the centre of the footprint).

    ``left_blind_spot`` / ``right_blind_spot``: beside the car from the door mirrors
    (``mirror_from_front_m`` behind the front bumper) to ``rear_extent_m`` behind the rear
    bumper, ``side_width_m`` wide (about one lane). ``front``: ``front_extent_m`` ahead of the
    bumper, the car's width plus 0.5 m each side. ``rear``: ``rear_extent_m`` behind the
    bumper, the car's width. The zones do not overlap.

    Parameters
    ----------
    car_length_m, car_width_m : float
        Footprint of the car, metres (e.g. ``DEFAULT_VEHICLE.length_m`` / ``.width_m`` of
        :mod:`thermokit.vehicle`).
    side_width_m, rear_extent_m, front_extent_m, mirror_from_front_m : float
        Zone sizes, metres (> 0; the mirror must lie on the car).

    Returns
    -------
    list[Zone]
        ``left_blind_spot``, ``right_blind_spot``, ``front``, ``rear``, in frame ``"vehicle"``.
    """
    length = check_positive(car_length_m, "car_length_m")
    width = check_positive(car_width_m, "car_width_m")
    side = check_positive(side_width_m, "side_width_m")
    rear = check_positive(rear_extent_m, "rear_extent_m")
    front = check_positive(front_extent_m, "front_extent_m")
    mirror = check_positive(mirror_from_front_m, "mirror_from_front_m")
    if mirror >= length:
        raise InvalidInputError(
            f"mirror_from_front_m ({mirror} m) must be shorter than the car ({length} m)"
        )
    hx, hy = length / 2, width / 2
    x_mirror, x_back = hx - mirror, -hx - rear
    front_half = hy + 0.5

    def box(name: str, x_lo: float, x_hi: float, y_lo: float, y_hi: float) -> Zone:
        corners = [(x_lo, y_lo), (x_hi, y_lo), (x_hi, y_hi), (x_lo, y_hi)]
        return Zone(name, np.array(corners, dtype=np.float64), "vehicle")

    return [
        box("left_blind_spot", x_back, x_mirror, hy, hy + side),
        box("right_blind_spot", x_back, x_mirror, -hy - side, -hy),
        box("front", hx, hx + front, -front_half, front_half),
        box("rear", x_back, -hx, -hy, hy),
    ]
