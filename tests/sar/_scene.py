"""Small analytic SAR set-ups whose truth is computed by ray casting (independent of the raster)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from thermokit.camera import PinholeCamera, RadTanDistortion
from thermokit.geometry import invert_transform, transform_from
from thermokit.sar import SarSetup


def small_setup(distorted: bool = True) -> SarSetup:
    """Depth 64×48, thermal 40×30 (radtan), projector 200×120, on separate 'tripods'."""
    lens = RadTanDistortion([-0.2, 0.05, 0.001, -0.001, 0.0]) if distorted else None
    depth = PinholeCamera.from_hfov((64, 48), 58.0)
    thermal = PinholeCamera.from_hfov((40, 30), 62.0, lens)
    proj = PinholeCamera.from_hfov(
        (200, 120), 40.0, RadTanDistortion([0.03, -0.01, 0, 0, 0]) if distorted else None
    )
    thermal_from_depth = transform_from(Rotation.from_euler("y", -6, degrees=True).as_matrix(),
                                        [0.12, 0.01, 0.0])  # fmt: skip
    projector_from_depth = transform_from(Rotation.from_euler("xy", [4, 3], degrees=True)
                                          .as_matrix(), [-0.05, 0.15, 0.02])  # fmt: skip
    return SarSetup(depth, thermal, proj, thermal_from_depth, projector_from_depth)


# the plane n · p = d in the depth frame, and a linear temperature field on it
PLANE_N = np.array([0.15, -0.1, 1.0]) / np.linalg.norm([0.15, -0.1, 1.0])
PLANE_D = 1.3


def field_c(p: np.ndarray) -> np.ndarray:
    """°C at depth-frame points (N, 3): linear in x and y."""
    return 25.0 + 20.0 * p[:, 0] - 12.0 * p[:, 1]


def cast_plane(camera: PinholeCamera, depth_from_cam: np.ndarray) -> np.ndarray:
    """(H·W, 3) depth-frame hit points of every pixel of ``camera`` on the plane."""
    rays = camera.unproject(camera.pixel_grid()) @ depth_from_cam[:3, :3].T
    origin = depth_from_cam[:3, 3]
    t = (PLANE_D - PLANE_N @ origin) / (rays @ PLANE_N)
    return origin + t[:, None] * rays


def plane_frames(setup: SarSetup) -> tuple[np.ndarray, np.ndarray]:
    """Depth image (z, metres) and thermal image (°C) of the plane scene."""
    dw, dh = setup.depth.resolution_wh
    depth = cast_plane(setup.depth, np.eye(4))[:, 2].reshape(dh, dw).astype(np.float32)
    tw, th = setup.thermal.resolution_wh
    hits = cast_plane(setup.thermal, invert_transform(setup.thermal_from_depth))
    return depth, field_c(hits).reshape(th, tw).astype(np.float32)


def plane_projector_truth(setup: SarSetup) -> tuple[np.ndarray, np.ndarray]:
    """Per projector pixel: the true temperature and projector-frame z of the plane."""
    depth_from_proj = invert_transform(setup.projector_from_depth)
    hits = cast_plane(setup.projector, depth_from_proj)
    z = (hits @ setup.projector_from_depth[:3, :3].T + setup.projector_from_depth[:3, 3])[:, 2]
    w, h = setup.projector.resolution_wh
    return field_c(hits).reshape(h, w), z.reshape(h, w)


# the two-layer scene: a wall at z = 2 m and a square plate at z = 1 m in front of it
WALL_Z, PLATE_Z, PLATE_HALF_M = 2.0, 1.0, 0.15
WALL_C, PLATE_C = 20.0, 50.0


def _plate_hit(origin: np.ndarray, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hit distance on the plate (inf = miss) and on the wall, depth frame."""
    t_plate = (PLATE_Z - origin[2]) / rays[:, 2]
    p = origin + t_plate[:, None] * rays
    on = (np.abs(p[:, 0]) <= PLATE_HALF_M) & (np.abs(p[:, 1]) <= PLATE_HALF_M) & (t_plate > 0)
    t_wall = (WALL_Z - origin[2]) / rays[:, 2]
    return np.where(on, t_plate, np.inf), t_wall


def layered_frames(setup: SarSetup) -> tuple[np.ndarray, np.ndarray]:
    """Depth image and thermal image of the plate-in-front-of-a-wall scene (ray cast)."""
    dw, dh = setup.depth.resolution_wh
    rays = setup.depth.unproject(setup.depth.pixel_grid())
    tp, tw_ = _plate_hit(np.zeros(3), rays)
    t = np.minimum(tp, tw_)
    depth = (t * rays[:, 2]).reshape(dh, dw).astype(np.float32)
    depth_from_t = invert_transform(setup.thermal_from_depth)
    tw, th = setup.thermal.resolution_wh
    rays_t = setup.thermal.unproject(setup.thermal.pixel_grid()) @ depth_from_t[:3, :3].T
    tp, _ = _plate_hit(depth_from_t[:3, 3], rays_t)
    thermal = np.where(np.isfinite(tp), PLATE_C, WALL_C).reshape(th, tw).astype(np.float32)
    return depth, thermal


def hidden_from_thermal(setup: SarSetup, points: np.ndarray) -> np.ndarray:
    """(N,) bool: the segment thermal centre → point crosses the plate (point hidden)."""
    c = invert_transform(setup.thermal_from_depth)[:3, 3]
    d = points - c
    t = (PLATE_Z - c[2]) / d[:, 2]
    q = c + t[:, None] * d
    inside = (np.abs(q[:, 0]) <= PLATE_HALF_M) & (np.abs(q[:, 1]) <= PLATE_HALF_M)
    return inside & (t > 0) & (t < 1 - 1e-6)


def projector_sees_plate(setup: SarSetup) -> np.ndarray:
    """(H, W) bool: projector pixels whose ray hits the plate first."""
    depth_from_p = invert_transform(setup.projector_from_depth)
    rays = setup.projector.unproject(setup.projector.pixel_grid()) @ depth_from_p[:3, :3].T
    tp, tw_ = _plate_hit(depth_from_p[:3, 3], rays)
    w, h = setup.projector.resolution_wh
    return (tp < tw_).reshape(h, w)
