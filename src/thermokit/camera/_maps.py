"""Remap tables between camera models (undistortion, reprojection into another camera)."""

from __future__ import annotations

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera._cylindrical import CylindricalCamera
from thermokit.camera._pinhole import PinholeCamera
from thermokit.geometry import check_transform

Camera = PinholeCamera | CylindricalCamera


def remap_tables(
    dst_camera: Camera,
    src_camera: Camera,
    src_from_dst: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Backward-mapping tables for ``cv2.remap``: for each dst pixel, where to read in src.

    Only the rotation of ``src_from_dst`` is used (points at infinity): correct for
    undistortion and for panoramas of distant scenes.

    Returns
    -------
    map_x, map_y : (H_dst, W_dst) float32 source pixel coordinates (−1 where invalid)
    valid : (H_dst, W_dst) bool, the ray is in the source model's domain and inside its image
    """
    rot = (
        np.eye(3) if src_from_dst is None else check_transform(src_from_dst, "src_from_dst")[:3, :3]
    )
    w, h = dst_camera.resolution_wh
    rays, ok = dst_camera.unproject(dst_camera.pixel_grid(), return_valid=True)
    rays = np.where(ok[:, None], rays, 0.0) @ rot.T
    uv, valid = src_camera.project(rays, return_valid=True)
    valid &= ok
    if isinstance(src_camera, PinholeCamera):
        valid &= src_camera.in_image(np.nan_to_num(uv, nan=-1e9))
    uv[~valid] = -1.0
    return (
        uv[:, 0].reshape(h, w).astype(np.float32),
        uv[:, 1].reshape(h, w).astype(np.float32),
        valid.reshape(h, w),
    )


def undistortion_maps(
    camera: PinholeCamera,
    new_K: np.ndarray | None = None,
    resolution_wh: tuple[int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` tables from a distorted camera to an ideal pinhole.

    Parameters
    ----------
    camera : the distorted camera.
    new_K : (3, 3) intrinsics of the undistorted image (default: ``camera.K``).
    resolution_wh : size of the undistorted image (default: the camera's).

    Returns
    -------
    map_x, map_y : (H, W) float32 pixel coordinates in the distorted image (−1 where no source).
    """
    if not isinstance(camera, PinholeCamera):
        raise InvalidInputError("undistortion_maps needs a PinholeCamera")
    ideal = PinholeCamera(
        camera.K if new_K is None else new_K,
        camera.resolution_wh if resolution_wh is None else resolution_wh,
    )
    map_x, map_y, _ = remap_tables(ideal, camera)
    return map_x, map_y
