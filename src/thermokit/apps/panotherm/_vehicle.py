"""The vehicle's own body in the panorama: which pixels see the car instead of the scene.

A roof rig sees its own car: the bonnet, the roof and the sides fill the bottom of the
panorama. Those pixels must not be searched for people (a warm bonnet looks like one) and a
person whose box ends on them has hidden feet (the :class:`~thermokit.localize.Localizer`
then uses its fallback height). The car is described as a few axis-aligned boxes in the
vehicle frame (:class:`thermokit.vehicle.VehicleShape`, the one vehicle description the
simulator and the radar view read too); :func:`vehicle_mask` casts the stitcher's viewing rays
(:meth:`thermokit.pano.Stitcher.rays`) against their faces with
:func:`thermokit.geometry.intersect_rays_plane`.
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.geometry import check_transform, intersect_rays_plane
from thermokit.localize import RayModel
from thermokit.vehicle import VehicleShape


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
