"""The vehicle's own body in the panorama: which pixels see the car instead of the scene.

A roof rig sees its own car: the bonnet, the roof and the sides fill the bottom of the
panorama. Those pixels must not be searched for people (a warm bonnet looks like one) and a
person whose box ends on them has hidden feet (the :class:`~thermokit.localize.Localizer`
then uses its fallback height). The car is described as a few axis-aligned boxes in the
vehicle frame (:class:`VehicleShape`); :func:`vehicle_mask` casts the stitcher's viewing rays
(:meth:`thermokit.pano.Stitcher.rays`) against their faces with
:func:`thermokit.geometry.intersect_rays_plane`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError
from thermokit.geometry import check_transform, intersect_rays_plane
from thermokit.localize import RayModel
from thermokit.sim import CAR_LENGTH_M, CAR_WIDTH_M

#: Roof height of the simulated car (``thermokit.sim.car``), metres.
DEFAULT_VEHICLE_HEIGHT_M = 1.45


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
        Top of the lower body (bonnet, boot, window line); default ``0.69 · height_m``.
    cabin_x_m : (float, float), optional
        Rear and front end of the cabin along x; default ``(−0.38, +0.07) · length_m``.
    cabin_inset_m : float
        How much narrower the cabin is than the body on each side, metres.
    """

    length_m: float = CAR_LENGTH_M
    width_m: float = CAR_WIDTH_M
    height_m: float = DEFAULT_VEHICLE_HEIGHT_M
    belt_height_m: float | None = None
    cabin_x_m: tuple[float, float] | None = None
    cabin_inset_m: float = 0.08

    def __post_init__(self) -> None:
        for name in ("length_m", "width_m", "height_m"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        belt = 0.69 * self.height_m if self.belt_height_m is None else self.belt_height_m
        if not 0 < belt <= self.height_m:
            raise InvalidInputError(
                f"belt_height_m must be in (0, height_m = {self.height_m}], got {belt}"
            )
        object.__setattr__(self, "belt_height_m", float(belt))
        cabin = (
            (-0.38 * self.length_m, 0.07 * self.length_m)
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


def vehicle_mask(
    ray_model: RayModel,
    vehicle_from_rig: np.ndarray,
    shape: VehicleShape | None = None,
    *,
    margin_px: int = 3,
) -> np.ndarray:
    """Panorama pixels whose viewing ray hits the vehicle body.

    Parameters
    ----------
    ray_model : RayModel
        The stitcher that forms the panorama (``camera`` and ``rays(uv)``).
    vehicle_from_rig : (4, 4) float64
        Registration of the rig on the vehicle.
    shape : VehicleShape, optional
        Default :class:`VehicleShape` ().
    margin_px : int
        Grow the mask by this many pixels (cyclically across the seam): the optics blur a
        warm bonnet's edge into its neighbours, and the car is only approximately two boxes.

    Returns
    -------
    (H, W) bool
        True where the panorama shows the car itself.
    """
    vehicle_from_rig = check_transform(vehicle_from_rig, "vehicle_from_rig")
    shape = VehicleShape() if shape is None else shape
    camera = ray_model.camera
    origins, dirs, _ = ray_model.rays(camera.pixel_grid())
    rot, t = vehicle_from_rig[:3, :3], vehicle_from_rig[:3, 3]
    origins, dirs = origins @ rot.T + t, dirs @ rot.T
    hit = np.zeros(len(dirs), bool)
    for lo, hi in shape.boxes():
        for axis in range(3):
            normal = np.zeros(3)
            normal[axis] = 1.0
            others = [a for a in range(3) if a != axis]
            for offset in (lo[axis], hi[axis]):
                pts, _, ok = intersect_rays_plane(origins, dirs, normal, offset)
                for a in others:
                    ok &= (pts[:, a] >= lo[a] - 1e-9) & (pts[:, a] <= hi[a] + 1e-9)
                hit |= ok
    mask = hit.reshape(camera.height, camera.width)
    margin = int(margin_px)
    if margin < 0:
        raise InvalidInputError(f"margin_px must be >= 0, got {margin_px}")
    if margin and mask.any():
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin + 1, 2 * margin + 1))
        padded = np.concatenate([mask[:, -margin:], mask, mask[:, :margin]], axis=1)
        grown = cv2.dilate(padded.view(np.uint8), kernel).astype(bool)
        mask = np.ascontiguousarray(grown[:, margin:-margin])
    return mask
