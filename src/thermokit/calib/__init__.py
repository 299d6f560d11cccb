"""Calibration of thermal cameras and rigs (work in progress)."""

from thermokit.calib._detection import BoardDetection, Rejection, detect_board, find_board
from thermokit.calib._registration import (  # rig ↔ vehicle registration
    HoodMarker,
    MarkerObservation,
    RaySolution,
    Registration,
    camera_pixel_rays,
    detect_marker,
    facing_camera,
    register_ground_points,
    register_marker,
    solve_pose_from_rays,
)

__all__ = ["BoardDetection", "Rejection", "detect_board", "find_board"]
__all__ += [
    "HoodMarker",
    "MarkerObservation",
    "RaySolution",
    "Registration",
    "camera_pixel_rays",
    "detect_marker",
    "facing_camera",
    "register_ground_points",
    "register_marker",
    "solve_pose_from_rays",
]
