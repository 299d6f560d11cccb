"""The simulated sensors: the PanoTherm 360° roof rig and the mast surveillance camera."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from thermokit.camera import PinholeCamera, RadTanDistortion, Rig
from thermokit.geometry import transform_from
from thermokit.vehicle import DEFAULT_VEHICLE

#: PanoTherm lens: 320×240, 105° HFOV, strong barrel distortion (radtan5, OpenCV order).
PANOTHERM_RESOLUTION_WH = (320, 240)
PANOTHERM_HFOV_DEG = 105.0
PANOTHERM_DISTORTION = (-0.4, 0.12, 0.001, -0.0005, -0.01)
#: Rig geometry on the car roof (vehicle frame: x forward, y left, z up, origin on the ground
#: at the centre of the car's footprint).
PANOTHERM_YAWS_DEG = (0.0, 90.0, 180.0, 270.0)
PANOTHERM_PITCH_DOWN_DEG = 10.0
PANOTHERM_ARM_M = 0.08  # camera centre distance from the rig axis
PANOTHERM_RIG_HEIGHT_M = 1.85  # rig origin above the ground
#: The car's footprint: aliases of :data:`thermokit.vehicle.DEFAULT_VEHICLE` (kept for
#: compatibility; the vehicle is described in :mod:`thermokit.vehicle`).
CAR_LENGTH_M, CAR_WIDTH_M = DEFAULT_VEHICLE.length_m, DEFAULT_VEHICLE.width_m

# camera axes (x right, y down, z forward) expressed in a forward-looking z-up body frame
_BODY_FROM_OPENCV = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def look_rotation(yaw_rad: float, pitch_down_rad: float, roll_rad: float = 0.0) -> np.ndarray:
    """Rotation ``body_from_cam`` (3, 3) of a camera looking along azimuth ``yaw``.

    In a z-up body frame, tilted down by ``pitch_down`` and rolled about its optical axis by
    ``roll``.
    """
    r = Rotation.from_euler("z", yaw_rad) * Rotation.from_euler("y", pitch_down_rad)
    return r.as_matrix() @ _BODY_FROM_OPENCV @ Rotation.from_euler("z", roll_rad).as_matrix()


def panotherm_camera() -> PinholeCamera:
    """One PanoTherm camera: 320×240, 105° HFOV, radtan5 with k1 = −0.4."""
    return PinholeCamera.from_hfov(
        PANOTHERM_RESOLUTION_WH, PANOTHERM_HFOV_DEG, RadTanDistortion(PANOTHERM_DISTORTION)
    )


def panotherm_rig(
    rng: np.random.Generator | None = None,
    *,
    rotation_error_deg: float = 0.5,
    translation_error_m: float = 0.003,
) -> Rig:
    """The 4-camera PanoTherm rig (``cam0`` front, ``cam1`` left, ``cam2`` rear, ``cam3`` right).

    With ``rng``, each camera gets a random mounting error (rotation about a random axis, up
    to ``rotation_error_deg`` per axis 1σ; translation ``translation_error_m`` 1σ): this is the
    ground truth a calibration must recover. Without ``rng`` the rig is ideal.
    """
    cameras, poses = {}, {}
    for i, yaw_deg in enumerate(PANOTHERM_YAWS_DEG):
        yaw = np.deg2rad(yaw_deg)
        rot = look_rotation(yaw, np.deg2rad(PANOTHERM_PITCH_DOWN_DEG))
        pos = PANOTHERM_ARM_M * np.array([np.cos(yaw), np.sin(yaw), 0.0])
        if rng is not None:
            err = Rotation.from_rotvec(np.deg2rad(rotation_error_deg) * rng.standard_normal(3))
            rot = err.as_matrix() @ rot
            pos = pos + translation_error_m * rng.standard_normal(3)
        name = f"cam{i}"
        cameras[name] = panotherm_camera()
        poses[name] = transform_from(rot, pos)
    return Rig(cameras, poses)


def panotherm_vehicle_from_rig() -> np.ndarray:
    """Nominal rig placement on the roof: (4, 4) ``vehicle_from_rig``."""
    return transform_from(np.eye(3), (0.0, 0.0, PANOTHERM_RIG_HEIGHT_M))


#: Mast surveillance camera: 320×240 thermal, 50° HFOV, mild distortion, 10 m up, 60° down.
MAST_HEIGHT_M = 10.0
MAST_PITCH_DOWN_DEG = 60.0
MAST_HFOV_DEG = 50.0
MAST_DISTORTION = (-0.12, 0.03, 0.0, 0.0, 0.0)


def mast_camera() -> tuple[PinholeCamera, np.ndarray]:
    """The elevated surveillance camera and its nominal ``world_from_cam`` (looking along +x)."""
    cam = PinholeCamera.from_hfov((320, 240), MAST_HFOV_DEG, RadTanDistortion(MAST_DISTORTION))
    world_from_cam = transform_from(
        look_rotation(0.0, np.deg2rad(MAST_PITCH_DOWN_DEG)), (0.0, 0.0, MAST_HEIGHT_M)
    )
    return cam, world_from_cam
