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


def write_recording(
    folder, frames: int = 30, *, anchor: dict | None = None, bad_frame: int | None = 12
):  # type: ignore[no-untyped-def]
    """A thermal recording of the synthetic mast; returns (camera, world_from_cam).

    A person walks from x = 7.5 m along +x at 1.5 m/s from frame 4 on;
    ``calibration/thermal.yaml`` is written; one frame has the wrong size (``bad_frame``).
    """
    from pathlib import Path

    from thermokit.camera import save
    from thermokit.io import Recording
    from thermokit.thermal import LinearRadiometry, ThermalFrame

    cam, wfc = mast()
    folder = Path(folder)
    rad = LinearRadiometry(gain_c_per_count=0.01, offset_c=-40.0)
    rng = np.random.default_rng(5)
    tex = texture(cam, rng)
    meta = {"site_anchor": anchor or {"lat_deg": 48.137, "lon_deg": 11.576, "alt_m": 519.0}}
    with Recording.create(folder, {"thermal": cam}, radiometry=rad, metadata=meta) as rec:
        for k in range(frames):
            boxes = [] if k < 4 else [Box(7.5 + 0.15 * (k - 4), 1.0, (0.4, 0.4, 1.75))]
            c = render(cam, wfc, boxes, rng, texture=tex)
            counts = np.clip((c + 40.0) / 0.01, 0, 65535).astype(np.uint16)
            if k == bad_frame:
                counts = counts[:120]
            rec.append(ThermalFrame(counts, rad, "thermal", k, 0.1 * k))
    (folder / "calibration").mkdir()
    save(cam, folder / "calibration" / "thermal.yaml")
    return cam, wfc


def ground_calibration(cam: PinholeCamera, world_from_cam: np.ndarray):  # type: ignore[no-untyped-def]
    """A ``thermokit.calib.GroundCalibration`` of the flat lot z = 0 from the true pose."""
    from thermokit.calib import GroundCalibration
    from thermokit.calib._ground import CameraGround, PlaneCalibration

    cam_from_site = np.linalg.inv(world_from_cam)
    px_from_site = np.asarray(cam.K) @ cam_from_site[:3][:, [0, 1, 3]]
    w, h = cam.resolution_wh
    poly = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], float)
    e2, e3, e0 = np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0)
    plane = PlaneCalibration("lot", poly, np.linalg.inv(px_from_site), np.zeros(3),
                             np.zeros(0, str), e3, e2, e2, e0.astype(bool), e0, e0)  # fmt: skip
    return GroundCalibration(
        [CameraGround("thermal", np.asarray(cam.K), (w, h), {"lot": plane}, cam_from_site)]
    )
