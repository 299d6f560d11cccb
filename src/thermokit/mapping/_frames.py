"""The currency of the mapping readers: one registered RGB-D frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera

#: Why a reader skipped a frame (the keys of ``RGBDSequence.skipped_counts``).
RGBD_SKIP_REASONS = {
    "unreadable": "image file missing, truncated or not decodable",
    "no_depth": "depth all zero / NaN (no valid pixel)",
    "size_mismatch": "colour and depth images of different sizes",
    "duplicate_timestamp": "same timestamp as the previous frame",
    "out_of_order": "timestamp earlier than the previous frame's",
    "no_colour_match": "no colour frame close enough in time to the depth frame",
}


@dataclass(frozen=True, eq=False)
class RGBDFrame:
    """A depth image with its registered colour image, time and camera.

    Parameters
    ----------
    depth_m : (H, W) float32, metres along the optical axis (z); 0 = no data
        NaN / inf / negative values are turned into 0 on construction.
    rgb : (H, W, 3) uint8 RGB or None
        Colour registered pixel-to-pixel to the depth image; None when the source has no
        colour registered to depth (tracking then uses geometry only).
    timestamp_s : float
        Depth capture time, seconds on the depth camera's clock.
    frame_index : int
        The source's frame number (≥ 0).
    camera : PinholeCamera
        Intrinsics of the depth camera (and of the registered colour image); its resolution
        equals the images' size.
    """

    depth_m: np.ndarray
    rgb: np.ndarray | None
    timestamp_s: float
    frame_index: int
    camera: PinholeCamera

    def __post_init__(self) -> None:
        depth = np.asarray(self.depth_m)
        if depth.ndim != 2 or depth.size == 0:
            raise InvalidInputError(f"depth_m must be (H, W), got shape {depth.shape}")
        if not np.issubdtype(depth.dtype, np.floating):
            raise InvalidInputError(
                f"depth_m must be float metres, got {depth.dtype}: divide raw PNG values by "
                "the depth scale (e.g. 1000 for millimetres) first"
            )
        depth = depth.astype(np.float32, copy=True)
        depth[~np.isfinite(depth) | (depth < 0)] = 0.0
        object.__setattr__(self, "depth_m", depth)
        if self.rgb is not None:
            rgb = np.asarray(self.rgb)
            if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
                raise InvalidInputError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
            if rgb.shape[:2] != depth.shape:
                raise InvalidInputError(
                    f"rgb is {rgb.shape[1]}×{rgb.shape[0]} but depth is "
                    f"{depth.shape[1]}×{depth.shape[0]}: register the colour image to the "
                    "depth camera (same size) or pass rgb=None"
                )
        if not math.isfinite(self.timestamp_s):
            raise InvalidInputError(f"timestamp_s must be finite, got {self.timestamp_s}")
        if self.camera.resolution_wh != (depth.shape[1], depth.shape[0]):
            raise InvalidInputError(
                f"camera resolution {self.camera.resolution_wh} differs from the depth image "
                f"{depth.shape[1]}×{depth.shape[0]}: pass the intrinsics of this depth camera"
            )

    @property
    def valid_fraction(self) -> float:
        """Fraction of pixels with a depth value."""
        return float(np.count_nonzero(self.depth_m > 0)) / self.depth_m.size
