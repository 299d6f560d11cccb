"""A small synthetic RGB-D + thermal world for the mapping tests, raycast with Open3D.

A closed box room (4 × 2.6 × 4.4 m, camera inside) with a box obstacle; every surface has a
procedural albedo (stripes and checks, for the intensity term of odometry) and a known
temperature field (smooth gradient plus a hot "radiator" patch on the back wall). The truth
comes from the functions here, not from the code under test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d
from scipy.spatial.transform import Rotation

from thermokit.camera import PinholeCamera, Rig
from thermokit.io import Recording
from thermokit.thermal import LinearRadiometry

ROOM_MIN = np.array([-2.0, -1.3, -1.2])
ROOM_MAX = np.array([2.0, 1.3, 3.2])
OBSTACLE_MIN = np.array([-0.4, 0.3, 1.6])
OBSTACLE_MAX = np.array([0.3, 1.3, 2.2])
RADIOMETRY = LinearRadiometry(gain_c_per_count=0.01, offset_c=-40.0)


def temperature_at(points: np.ndarray) -> np.ndarray:
    """True surface temperature (°C) at world points: gradient + hot patch on the back wall."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    t = 20.0 + 1.5 * np.sin(1.3 * x) + 1.0 * np.cos(0.9 * z) - 0.8 * y
    patch = (np.abs(z - ROOM_MAX[2]) < 0.02) & (np.abs(x - 0.8) < 0.5) & (np.abs(y - 0.2) < 0.3)
    return np.where(patch, 45.0 + 5.0 * (0.2 - y), t).astype(np.float32)


def albedo_at(points: np.ndarray) -> np.ndarray:
    """Visible-band albedo (0–1 RGB) with texture on every surface."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    a = 0.5 + 0.2 * np.sin(4.0 * x + 3.0 * y) * np.cos(3.0 * z - 2.0 * y)
    g = np.clip(a + 0.15 * np.sin(2.3 * x - 1.7 * z + 2.9 * y), 0.05, 0.95)
    return np.stack([g, 0.8 * g + 0.1, 0.6 * g + 0.2], axis=1)


def _box(lo: np.ndarray, hi: np.ndarray, inward: bool) -> o3d.geometry.TriangleMesh:
    m = o3d.geometry.TriangleMesh.create_box(*(hi - lo))
    m.translate(lo)
    if inward:
        m.triangles = o3d.utility.Vector3iVector(np.asarray(m.triangles)[:, ::-1])
    return m


def scene_mesh(subdivide: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N, 3), triangles (M, 3)) of room + obstacle; ``subdivide`` midpoint steps."""
    m = _box(ROOM_MIN, ROOM_MAX, True) + _box(OBSTACLE_MIN, OBSTACLE_MAX, False)
    if subdivide:
        m = m.subdivide_midpoint(subdivide)
    return np.asarray(m.vertices).copy(), np.asarray(m.triangles).copy()


def raycasting_scene() -> o3d.t.geometry.RaycastingScene:
    v, f = scene_mesh()
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32)))
    return scene


def render(
    scene: o3d.t.geometry.RaycastingScene, camera: PinholeCamera, world_from_cam: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """depth_m (z), rgb uint8, temperature °C, incidence cosine — per pixel."""
    w, h = camera.resolution_wh
    rows, cols = np.mgrid[0:h, 0:w]
    uv = np.stack([cols.ravel(), rows.ravel()], axis=1).astype(np.float64)
    rays_cam = camera.unproject(uv)
    dirs = rays_cam @ world_from_cam[:3, :3].T
    rays = np.concatenate([np.broadcast_to(world_from_cam[:3, 3], dirs.shape), dirs], axis=1)
    hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
    t = hit["t_hit"].numpy().astype(np.float64)
    ok = np.isfinite(t)
    pts = world_from_cam[:3, 3] + dirs * np.where(ok, t, 0)[:, None]
    depth = np.where(ok, t * rays_cam[:, 2], 0.0).astype(np.float32).reshape(h, w)
    n = hit["primitive_normals"].numpy()
    cos = np.abs(np.einsum("ij,ij->i", n, dirs)).reshape(h, w)
    shade = np.ones(len(cos.ravel()))  # Lambertian under uniform ambient light: view-independent
    rgb = np.clip(albedo_at(pts) * shade[:, None] * 255, 0, 255).astype(np.uint8).reshape(h, w, 3)
    temp = temperature_at(pts).reshape(h, w)
    return depth, rgb, temp, cos


def trajectory(n: int, dt_s: float, *, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(times (n,), world_from_cam (n, 4, 4)): a smooth walk with a slow pan.

    The first pose is the identity (world = first camera frame).
    """
    t = np.arange(n) * dt_s
    s = speed * t
    pos = np.stack([0.25 * np.sin(0.8 * s), 0.05 * np.sin(1.7 * s), 0.3 * s - 0.08 * s**2], axis=1)
    rv = np.stack([0.05 * np.sin(1.1 * s), 0.35 * np.sin(0.6 * s), 0.03 * np.sin(0.9 * s)], axis=1)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(rv).as_matrix()
    poses[:, :3, 3] = pos
    first_inv = np.linalg.inv(poses[0])
    return t, first_inv @ poses


def depth_camera(w: int = 160, h: int = 120) -> PinholeCamera:
    return PinholeCamera.from_hfov((w, h), 62.0)


def thermal_camera(w: int = 128, h: int = 96) -> PinholeCamera:
    return PinholeCamera.from_hfov((w, h), 60.0)


def write_redwood(folder: Path, n: int = 12, size_wh: tuple[int, int] = (160, 120)) -> np.ndarray:
    """A Redwood-layout folder (depth/, color/, camera.json, trajectory.log); returns poses."""
    import json

    import cv2

    cam = depth_camera(*size_wh)
    scene = raycasting_scene()
    _, poses = trajectory(n, 1 / 30)
    (folder / "depth").mkdir(parents=True)
    (folder / "color").mkdir()
    for i, pose in enumerate(poses):
        depth, rgb, _, _ = render(scene, cam, pose)
        cv2.imwrite(str(folder / "depth" / f"{i:05d}.png"), np.rint(depth * 1000).astype(np.uint16))
        cv2.imwrite(str(folder / "color" / f"{i:05d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    k = cam.K
    (folder / "camera.json").write_text(
        json.dumps(
            {
                "width": size_wh[0],
                "height": size_wh[1],
                "intrinsic_matrix": [k[0, 0], 0, 0, 0, k[1, 1], 0, k[0, 2], k[1, 2], 1],
            }
        )
    )
    lines = []
    for i, pose in enumerate(poses):
        lines.append(f"{i} {i} {i + 1}")
        lines += [" ".join(f"{v:.9f}" for v in row) for row in pose]
    (folder / "trajectory.log").write_text("\n".join(lines) + "\n")
    return poses


def thermal_from_depth_offset() -> np.ndarray:
    """rig_from_thermal: 4 cm to the right, 1° yaw (the rig frame is the depth camera's)."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("y", 1.0, degrees=True).as_matrix()
    out[:3, 3] = (0.04, 0.0, 0.0)
    return out


def write_recording(
    folder: Path,
    *,
    n_depth: int = 12,
    thermal_rate: float = 25.0,
    nuc_every: int = 0,
    size_wh: tuple[int, int] = (160, 120),
    thermal_wh: tuple[int, int] = (128, 96),
    thermal_offset_s: float = 0.0,
) -> dict[str, object]:
    """A thermokit recording (depth, rgb, thermal) of the synthetic room, with truth.

    Thermal frames are captured at true times ``k / thermal_rate`` on the depth clock and
    stamped ``capture - thermal_offset_s`` (so ``t_depth = t_thermal + offset``). With
    ``nuc_every`` > 0 every such frame is a NUC frame whose image is a frozen, 8 K-too-warm
    copy of the previous one (what a wrong use of NUC frames would smear onto the mesh).
    """
    from thermokit.thermal import ThermalFrame

    dcam, tcam = depth_camera(*size_wh), thermal_camera(*thermal_wh)
    scene = raycasting_scene()
    dt = 1 / 30
    times, poses = trajectory(n_depth, dt)
    rig_from_thermal = thermal_from_depth_offset()
    rec = Recording.create(
        folder,
        {"depth": dcam, "rgb": dcam, "thermal": tcam},
        kinds={"depth": "depth", "rgb": "color"},
        radiometry={"thermal": RADIOMETRY},
    )
    rec.write_calibration_truth(
        Rig(
            {"depth": dcam, "rgb": dcam, "thermal": tcam},
            {"depth": np.eye(4), "rgb": np.eye(4), "thermal": rig_from_thermal},
        )
    )
    for i, (t, pose) in enumerate(zip(times, poses, strict=True)):
        depth, rgb, _, _ = render(scene, dcam, pose)
        rec.append_image(
            "depth", i, float(t), np.where(depth > 0, depth, np.nan).astype(np.float32)
        )
        rec.append_image("rgb", i, float(t), rgb)
    # Thermal poses from the same smooth trajectory function, at the thermal capture times.
    s_max = times[-1]
    k_max = int(np.floor(s_max * thermal_rate))
    t_capture = np.arange(k_max + 1) / thermal_rate
    _, fine_poses = trajectory(round(s_max / 1e-3) + 2, 1e-3)
    last = None
    nuc_flags = []
    for k, tc in enumerate(t_capture):
        pose = fine_poses[round(tc / 1e-3)] @ rig_from_thermal
        nuc = nuc_every > 0 and k > 0 and k % nuc_every == 0
        if nuc and last is not None:
            temp = last + 8.0
        else:
            _, _, temp, _ = render(scene, tcam, pose)
            last = temp
        counts = np.clip(np.rint(RADIOMETRY.counts_from_celsius(temp)), 0, 65535).astype(np.uint16)
        rec.append(
            ThermalFrame(counts, RADIOMETRY, "thermal", k, float(tc - thermal_offset_s), bool(nuc))
        )
        nuc_flags.append(nuc)
    rec.close()
    gt = folder / "groundtruth"
    (gt / "time.yaml").write_text(f"thermal:\n  offset_s: {float(thermal_offset_s)!r}\n")
    quats = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    (gt / "trajectory.txt").write_text(
        "".join(
            " ".join(repr(float(v)) for v in (t, *p[:3, 3], *q)) + "\n"
            for t, p, q in zip(times, poses, quats, strict=True)
        )
    )
    return {"poses": poses, "times": times, "nuc": np.array(nuc_flags), "t_capture": t_capture}
