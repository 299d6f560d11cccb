"""A synthetic box room with a cupboard, ray-cast exactly.

Depth images from the depth camera and anti-aliased thermal images (each face its own
temperature) from the thermal camera of a rig with a known ``thermal_from_depth``. Used by
tests/calib/test_lines_extrinsics*.py and benchmarks/bench_extrinsics_lines.py until
``thermokit sim room`` provides the same truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from thermokit.camera import PinholeCamera
from thermokit.geometry import transform_from

ROOM = (np.array([-2.0, -1.3, -1.0]), np.array([2.0, 1.2, 4.0]))  # camera-like axes, y down
CUPBOARD = (np.array([0.6, 0.2, 2.4]), np.array([1.5, 1.2, 3.2]))
ROOM_TEMPS = np.array([19.0, 21.5, 17.0, 23.0, 20.0, 25.0])  # −x, +x, −y, +y, −z, +z faces
CUPBOARD_TEMPS = np.array([26.0, 18.0, 22.0, 24.5, 16.0, 27.5])


def look_at(eye: np.ndarray, target: np.ndarray, roll_deg: float = 0.0) -> np.ndarray:
    """world_from_cam for a camera at ``eye`` looking at ``target`` (y roughly down)."""
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(np.array([0.0, 1.0, 0.0]), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rot = np.column_stack([x, y, z]) @ Rotation.from_euler("z", roll_deg, degrees=True).as_matrix()
    return transform_from(rot, eye)


def _cast(origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, face id 0–11) of the first surface hit by rays origin + t·dirs (inside the room)."""
    lo, hi = ROOM
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(dirs > 0, hi, lo)
        t_axes = (bound - origin) / dirs
        t_axes = np.where(np.isfinite(t_axes) & (t_axes > 0), t_axes, np.inf)
        axis = np.argmin(t_axes, axis=1)
        t = t_axes[np.arange(len(dirs)), axis]
        face = 2 * axis + (dirs[np.arange(len(dirs)), axis] > 0)
        blo, bhi = CUPBOARD
        t1 = (blo - origin) / dirs
        t2 = (bhi - origin) / dirs
        tmin = np.minimum(t1, t2)
        tmax = np.maximum(t1, t2)
        t_near = np.max(tmin, axis=1)
        t_far = np.min(tmax, axis=1)
        ax_near = np.argmax(tmin, axis=1)
    hit = (t_near < t_far) & (t_near > 0) & (t_near < t)
    # entering through the −side face of axis a when the ray goes + along it
    side = dirs[np.arange(len(dirs)), ax_near] > 0  # entering a min face
    box_face = 6 + 2 * ax_near + (~side)
    return np.where(hit, t_near, t), np.where(hit, box_face, face)


@dataclass
class View:
    depth_m: np.ndarray
    thermal_c: np.ndarray
    world_from_depth: np.ndarray


@dataclass
class BoxRoom:
    depth_camera: PinholeCamera
    thermal_camera: PinholeCamera
    thermal_from_depth: np.ndarray
    views: list[View]


def render_view(
    world_from_depth: np.ndarray,
    depth_camera: PinholeCamera,
    thermal_camera: PinholeCamera,
    thermal_from_depth: np.ndarray,
    rng: np.random.Generator,
    *,
    depth_noise_m: float = 0.002,
    thermal_noise_c: float = 0.03,
    supersample: int = 4,
) -> View:
    # depth: z of the first hit in the depth camera frame
    uv = depth_camera.pixel_grid().reshape(-1, 2)
    rays = depth_camera.unproject(uv)
    rays /= rays[:, 2:3]
    rot, origin = world_from_depth[:3, :3], world_from_depth[:3, 3]
    t, _ = _cast(origin, rays @ rot.T)
    depth = (t * 1.0).reshape(depth_camera.height, depth_camera.width)  # rays have z = 1
    depth = depth + rng.normal(0, depth_noise_m, depth.shape)
    # thermal: supersampled face temperatures
    world_from_thermal = world_from_depth @ np.linalg.inv(thermal_from_depth)
    w, h = thermal_camera.width, thermal_camera.height
    s = supersample
    off = (np.arange(s) + 0.5) / s - 0.5
    uu, vv = np.meshgrid(np.arange(w), np.arange(h))
    su = (uu[:, :, None, None] + off[None, None, None, :]).repeat(s, axis=2)
    sv = (vv[:, :, None, None] + off[None, None, :, None]).repeat(s, axis=3)
    uv_t = np.column_stack([su.ravel(), sv.ravel()])
    rays_t = thermal_camera.unproject(uv_t)
    rot_t, origin_t = world_from_thermal[:3, :3], world_from_thermal[:3, 3]
    _, face = _cast(origin_t, rays_t @ rot_t.T)
    temps = np.concatenate([ROOM_TEMPS, CUPBOARD_TEMPS])[face]
    thermal = temps.reshape(h, w, s * s).mean(axis=2)
    thermal = thermal + rng.normal(0, thermal_noise_c, thermal.shape)
    return View(depth.astype(np.float32), thermal.astype(np.float32), world_from_depth)


VIEWPOINTS = [  # (eye, target, roll°)
    ((-0.5, 0.0, 0.5), (1.9, -0.5, 3.9), 0.0),
    ((0.5, -0.2, 0.0), (-1.9, 1.1, 3.9), 4.0),
    ((-0.8, 0.1, 0.8), (1.2, 0.8, 2.6), -3.0),
    ((0.0, 0.3, 0.2), (1.9, 1.15, 1.5), 2.0),
    ((0.3, -0.4, 1.0), (-1.9, -1.25, 3.5), -5.0),
    ((-1.0, 0.2, 0.0), (1.9, -1.0, 2.5), 6.0),
]


def make_room(seed: int, n_views: int = 3) -> BoxRoom:
    """A rig (depth 320×240, 62° HFOV; thermal 320×240, 58°) at ``n_views`` poses."""
    rng = np.random.default_rng(seed)
    depth_camera = PinholeCamera.from_hfov((320, 240), 62.0)
    thermal_camera = PinholeCamera.from_hfov((320, 240), 58.0)
    rot = Rotation.from_rotvec(rng.normal(0, np.radians(1.5), 3)).as_matrix()
    thermal_from_depth = transform_from(
        rot, np.array([0.045, -0.012, 0.008]) + rng.normal(0, 0.005, 3)
    )
    views = []
    order = rng.permutation(len(VIEWPOINTS))[:n_views]
    for k in order:
        eye, target, roll = VIEWPOINTS[k]
        jitter = rng.normal(0, 0.05, 3)
        pose = look_at(np.array(eye) + jitter, np.array(target), roll)
        views.append(render_view(pose, depth_camera, thermal_camera, thermal_from_depth, rng))
    return BoxRoom(depth_camera, thermal_camera, thermal_from_depth, views)
