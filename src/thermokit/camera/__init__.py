"""Camera models (projection ∘ distortion), rigs, remap tables and calibration files.

Every model has a ``project(points (N, 3)) -> uv (N, 2)`` / ``unproject(uv) -> rays (N, 3)``
pair; pass ``return_valid=True`` to get a validity mask instead of an error for points or
pixels the model cannot map.
"""

from thermokit.camera._cylindrical import CylindricalCamera
from thermokit.camera._fisheye import FisheyeDistortion
from thermokit.camera._io import (
    SCHEMA_VERSION,
    load,
    load_matrix,
    load_rig,
    load_transform,
    save,
    save_ros_camera_info,
    save_transform,
    to_ros_camera_info,
)
from thermokit.camera._maps import remap_tables, undistortion_maps
from thermokit.camera._pinhole import Distortion, PinholeCamera, make_distortion
from thermokit.camera._radtan import NoDistortion, RadTanDistortion
from thermokit.camera._rig import Camera, Rig

__all__ = [
    "SCHEMA_VERSION",
    "Camera",
    "CylindricalCamera",
    "Distortion",
    "FisheyeDistortion",
    "NoDistortion",
    "PinholeCamera",
    "RadTanDistortion",
    "Rig",
    "load",
    "load_matrix",
    "load_rig",
    "load_transform",
    "make_distortion",
    "remap_tables",
    "save",
    "save_ros_camera_info",
    "save_transform",
    "to_ros_camera_info",
    "undistortion_maps",
]
