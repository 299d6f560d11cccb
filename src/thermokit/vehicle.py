"""The vehicle: its body as a few boxes, and where the registration marker sits on its hood.

One description read by everything that needs the car: the simulator draws it
(:func:`thermokit.sim.car`, the ``blindspot`` ego car and its hood marker), PanoTherm masks it
out of the panorama (``thermokit.apps.panotherm.vehicle_mask``), the radar view draws its
footprint and ``thermokit register`` falls back on it when a recording does not say.

Vehicle frame (docs/conventions.md): x forward, y left, z up, origin on the ground at the
centre of the car's footprint; metres.

- :class:`VehicleShape` — footprint, roof height, belt line (top of the bonnet, boot and
  window line) and cabin; :meth:`VehicleShape.boxes` gives the body as two boxes.
- :class:`HoodMarkerPlacement` — the ArUco registration marker lying on the bonnet: side,
  centre, height, dictionary and id; :meth:`HoodMarkerPlacement.vehicle_from_marker`.
- :data:`DEFAULT_VEHICLE`, :data:`DEFAULT_HOOD_MARKER` — the simulated car (4.5 × 1.8 ×
  1.45 m) and its marker.

Core layer: numpy only, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError

#: Top of the lower body (bonnet, boot, window line) as a fraction of the roof height.
BELT_HEIGHT_FRACTION = 0.69
#: How much narrower the cabin is than the body on each side, metres.
CABIN_INSET_M = 0.08
#: Default cabin along x as fractions of the length: rear end, front end (windscreen foot).
CABIN_X_FRACTIONS = (-0.38, 0.07)
#: How far the marker plate's printed face sits above the bonnet, metres.
MARKER_ABOVE_HOOD_M = 0.003


@dataclass(frozen=True)
class VehicleShape:
    """A passenger car as two boxes: the lower body and the cabin (vehicle frame, metres).

    Vehicle frame: x forward, y left, z up, origin on the ground at the centre of the
    footprint. The defaults describe the car of :mod:`thermokit.sim` (4.5 × 1.8 × 1.45 m).

    Parameters
    ----------
    length_m, width_m, height_m : float
        Footprint and roof height, metres.
    belt_height_m : float, optional
        Top of the lower body (bonnet, boot, window line); default
        ``BELT_HEIGHT_FRACTION · height_m`` (0.69).
    cabin_x_m : (float, float), optional
        Rear and front end of the cabin along x; default ``(−0.38, +0.07) · length_m``.
    cabin_inset_m : float
        How much narrower the cabin is than the body on each side, metres.

    Raises
    ------
    InvalidInputError
        A dimension not > 0, a belt above the roof, a cabin outside the body or an inset
        that leaves no cabin.
    """

    length_m: float = 4.5
    width_m: float = 1.8
    height_m: float = 1.45
    belt_height_m: float | None = None
    cabin_x_m: tuple[float, float] | None = None
    cabin_inset_m: float = CABIN_INSET_M

    def __post_init__(self) -> None:
        for name in ("length_m", "width_m", "height_m"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        belt = (
            BELT_HEIGHT_FRACTION * self.height_m
            if self.belt_height_m is None
            else self.belt_height_m
        )
        if not 0 < belt <= self.height_m:
            raise InvalidInputError(
                f"belt_height_m must be in (0, height_m = {self.height_m}], got {belt}"
            )
        object.__setattr__(self, "belt_height_m", float(belt))
        rear, front = CABIN_X_FRACTIONS
        cabin = (
            (rear * self.length_m, front * self.length_m)
            if self.cabin_x_m is None
            else (self.cabin_x_m)
        )
        x0, x1 = (float(v) for v in cabin)
        if not -self.length_m / 2 <= x0 < x1 <= self.length_m / 2:
            raise InvalidInputError(
                f"cabin_x_m must satisfy -length/2 <= rear < front <= length/2, got {cabin}"
            )
        object.__setattr__(self, "cabin_x_m", (x0, x1))
        if not 0 <= self.cabin_inset_m < self.width_m / 2:
            raise InvalidInputError(
                f"cabin_inset_m must be in [0, width/2), got {self.cabin_inset_m}"
            )

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The body boxes as (lo, hi) corner pairs, (3,) float64 metres, vehicle frame."""
        hl, hw = self.length_m / 2, self.width_m / 2
        assert self.cabin_x_m is not None and self.belt_height_m is not None  # __post_init__
        x0, x1 = self.cabin_x_m
        inner = hw - self.cabin_inset_m
        return [
            (np.array([-hl, -hw, 0.0]), np.array([hl, hw, self.belt_height_m])),
            (np.array([x0, -inner, 0.0]), np.array([x1, inner, self.height_m])),
        ]

    @property
    def hood_height_m(self) -> float:
        """Height of the bonnet's top face (the belt line), metres."""
        assert self.belt_height_m is not None  # __post_init__
        return self.belt_height_m

    def hood_xyxy_m(self) -> tuple[float, float, float, float]:
        """The bonnet's top face, ahead of the cabin: ``(x_rear, y_right, x_front, y_left)``.

        Metres, vehicle frame, at height :attr:`belt_height_m`.
        """
        assert self.cabin_x_m is not None  # __post_init__
        return (self.cabin_x_m[1], -self.width_m / 2, self.length_m / 2, self.width_m / 2)


@dataclass(frozen=True)
class HoodMarkerPlacement:
    """Where the ArUco registration marker lies on the bonnet (flat, pattern facing up).

    Parameters
    ----------
    size_m : float
        Side of the marker's black border, metres.
    centre_xy_m : (float, float)
        Centre of the marker on the bonnet, vehicle frame, metres.
    height_m : float
        Height of the printed face above the ground, metres.
    dictionary : str
        ``cv2.aruco`` dictionary name (default ``DICT_4X4_50``).
    marker_id : int
        The marker's id in the dictionary (default 7).

    Raises
    ------
    InvalidInputError
        A size or height not > 0, a centre that is not two finite numbers, or an id < 0.
    """

    size_m: float
    centre_xy_m: tuple[float, float]
    height_m: float
    dictionary: str = "DICT_4X4_50"
    marker_id: int = 7

    def __post_init__(self) -> None:
        object.__setattr__(self, "size_m", check_positive(self.size_m, "size_m"))
        object.__setattr__(self, "height_m", check_positive(self.height_m, "height_m"))
        centre = np.asarray(self.centre_xy_m, dtype=float)
        if centre.shape != (2,) or not np.all(np.isfinite(centre)):
            raise InvalidInputError(
                f"centre_xy_m must be 2 finite numbers (x, y) in metres, got {self.centre_xy_m!r}"
            )
        object.__setattr__(self, "centre_xy_m", (float(centre[0]), float(centre[1])))
        if isinstance(self.marker_id, bool) or not isinstance(self.marker_id, int | np.integer):
            raise InvalidInputError(f"marker_id must be an int >= 0, got {self.marker_id!r}")
        if self.marker_id < 0:
            raise InvalidInputError(f"marker_id must be an int >= 0, got {self.marker_id!r}")

    def vehicle_from_marker(self) -> np.ndarray:
        """(4, 4) float64 pose of the marker frame in the vehicle frame.

        Marker frame (as the simulator's marker target): origin at the pattern corner at
        (+x, +y) of the vehicle, x along −y, y along −x, z into the bonnet (down).
        """
        cx, cy = self.centre_xy_m
        s = self.size_m
        return np.array(
            [[0.0, -1, 0, cx + s / 2], [-1, 0, 0, cy + s / 2], [0, 0, -1, self.height_m],
             [0, 0, 0, 1]]
        )  # fmt: skip

    def corners_vehicle_m(self) -> np.ndarray:
        """(4, 3) float64 the black border's corners, metres, vehicle frame (z = height)."""
        cx, cy = self.centre_xy_m
        h = self.size_m / 2
        return np.array(
            [[cx + dx, cy + dy, self.height_m] for dx, dy in ((h, h), (h, -h), (-h, -h), (-h, h))]
        )

    def check_on_hood(self, vehicle: VehicleShape) -> None:
        """Raise :class:`InvalidInputError` unless the marker lies within ``vehicle``'s bonnet.

        The bonnet as :meth:`VehicleShape.hood_xyxy_m` gives it; the marker must also not lie
        below its belt line.
        """
        x0, y0, x1, y1 = vehicle.hood_xyxy_m()
        xy = self.corners_vehicle_m()[:, :2]
        inside = np.all((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1))
        if not inside or self.height_m < vehicle.hood_height_m:
            raise InvalidInputError(
                f"the hood marker ({self.size_m} m at {self.centre_xy_m}, {self.height_m} m up) "
                f"is not on the bonnet x ∈ [{x0:.3f}, {x1:.3f}], y ∈ [{y0:.3f}, {y1:.3f}] m "
                f"at ≥ {vehicle.hood_height_m:.3f} m: move it ahead of the windscreen"
            )


#: The simulated car (:mod:`thermokit.sim`): 4.5 × 1.8 m footprint, roof at 1.45 m.
DEFAULT_VEHICLE = VehicleShape()
#: The simulated car's registration marker: 0.4 m, ``DICT_4X4_50`` id 7, centred 1.75 m ahead
#: of the footprint centre, 3 mm above the bonnet.
DEFAULT_HOOD_MARKER = HoodMarkerPlacement(
    0.4, (1.75, 0.0), DEFAULT_VEHICLE.hood_height_m + MARKER_ABOVE_HOOD_M
)
