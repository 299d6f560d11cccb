"""Rigid transforms (``dst_from_src``), ray–plane intersection and homographies."""

from thermokit.geometry._homography import apply_homography, fit_homography
from thermokit.geometry._rays import intersect_rays_plane
from thermokit.geometry._transform import (
    apply_transform,
    check_transform,
    invert_transform,
    quaternion_from_transform,
    rotate_vectors,
    rotation_angle_rad,
    rvec_tvec_from_transform,
    transform_from,
    transform_from_quaternion,
    transform_from_rvec_tvec,
)

__all__ = [
    "apply_homography",
    "apply_transform",
    "check_transform",
    "fit_homography",
    "intersect_rays_plane",
    "invert_transform",
    "quaternion_from_transform",
    "rotate_vectors",
    "rotation_angle_rad",
    "rvec_tvec_from_transform",
    "transform_from",
    "transform_from_quaternion",
    "transform_from_rvec_tvec",
]
