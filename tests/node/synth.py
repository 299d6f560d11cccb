"""A small synthetic mast camera over a flat lot: truth for the chain's tests.

Objects are vertical boxes standing on z = 0 (site metres); a frame draws each box's
silhouette (the convex hull of its 8 corners projected through the *distorted* camera)
at the object's temperature over a textured, noisy ground. The feet position of each object
is the truth the chain must recover.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from thermokit.camera import PinholeCamera, RadTanDistortion
from thermokit.geometry import transform_from
from thermokit.sim._rigs import look_rotation


@dataclass(frozen=True)
class Box:
    x: float
    y: float
    size: tuple[float, float, float]  # along x, along y, height (m)
    temp_c: float = 32.0


def mast(resolution_wh: tuple[int, int] = (320, 240)) -> tuple[PinholeCamera, np.ndarray]:
    """A camera 8 m up at the origin, looking along +x, 30° down; radial distortion."""
    cam = PinholeCamera.from_hfov(resolution_wh, 60.0, RadTanDistortion([-0.08, 0.01, 0, 0, 0]))
    world_from_cam = transform_from(look_rotation(0.0, np.deg2rad(30.0)), (0.0, 0.0, 8.0))
    return cam, world_from_cam


def render(
    cam: PinholeCamera,
    world_from_cam: np.ndarray,
    boxes: list[Box],
    rng: np.random.Generator,
    ground_c: float = 10.0,
    texture: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) float32 °C."""
    w, h = cam.resolution_wh
    img = np.full((h, w), ground_c, np.float32) if texture is None else texture.copy()
    cam_from_world = np.linalg.inv(world_from_cam)
    for b in boxes:
        sx, sy, sz = b.size
        corners = np.array(
            [
                [b.x + dx, b.y + dy, z]
                for dx in (-sx / 2, sx / 2)
                for dy in (-sy / 2, sy / 2)
                for z in (0.0, sz)
            ]
        )
        pc = corners @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        uv = cam.project(pc)
        hull = cv2.convexHull(np.round(uv * 8).astype(np.int32))
        cv2.fillConvexPoly(img, hull, float(b.temp_c), lineType=cv2.LINE_AA, shift=3)
    return (img + rng.normal(0, 0.08, img.shape)).astype(np.float32)


def texture(cam: PinholeCamera, rng: np.random.Generator, ground_c: float = 10.0) -> np.ndarray:
    w, h = cam.resolution_wh
    t = cv2.GaussianBlur(rng.normal(0, 1.0, (h, w)).astype(np.float32), (0, 0), 2.0)
    return (ground_c + 0.6 * t / t.std()).astype(np.float32)
