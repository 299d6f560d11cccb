"""The synthetic thermal world with ground truth (uses the core layer only)."""

from thermokit.sim._rigs import (
    CAR_LENGTH_M,
    CAR_WIDTH_M,
    PANOTHERM_DISTORTION,
    PANOTHERM_HFOV_DEG,
    PANOTHERM_RESOLUTION_WH,
    look_rotation,
    mast_camera,
    panotherm_camera,
    panotherm_rig,
    panotherm_vehicle_from_rig,
)

__all__ = [
    "CAR_LENGTH_M",
    "CAR_WIDTH_M",
    "PANOTHERM_DISTORTION",
    "PANOTHERM_HFOV_DEG",
    "PANOTHERM_RESOLUTION_WH",
    "look_rotation",
    "mast_camera",
    "panotherm_camera",
    "panotherm_rig",
    "panotherm_vehicle_from_rig",
]
