"""Rigid transforms as (4, 4) float64 matrices named ``dst_from_src``.

Names chain under composition: ``world_from_cam = world_from_rig @ rig_from_cam``.
Quaternions are scalar-last ``(x, y, z, w)`` as in scipy and ROS.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from thermokit._check import check_array, check_points
from thermokit._errors import InvalidInputError

_ORTHO_TOL = 1e-6


def check_transform(value: object, name: str = "transform") -> np.ndarray:
    """Validate a rigid transform: (4, 4) float64, orthonormal rotation, det +1, last row 0 0 0 1.

    Raises
    ------
    InvalidInputError
        Naming what is wrong (shape, non-finite, not a rotation, bad last row).
    """
    arr = check_array(value, name, (4, 4))
    rot = arr[:3, :3]
    if not np.allclose(arr[3], (0.0, 0.0, 0.0, 1.0), atol=1e-12):
        raise InvalidInputError(f"{name} last row must be [0, 0, 0, 1], got {arr[3].tolist()}")
    err = np.abs(rot.T @ rot - np.eye(3)).max()
    if err > _ORTHO_TOL or np.linalg.det(rot) < 0:
        raise InvalidInputError(
            f"{name} rotation block is not a proper rotation (|RᵀR − I| = {err:.2e}, "
            f"det = {np.linalg.det(rot):.3f}): re-orthonormalise it (e.g. via a quaternion)"
        )
    return arr


def transform_from(rotation: object, translation: object) -> np.ndarray:
    """Build ``dst_from_src`` from a rotation and a translation.

    Parameters
    ----------
    rotation : (3, 3) float64 rotation matrix, or a ``scipy.spatial.transform.Rotation``
    translation : (3,) float64, metres, position of the src origin in dst
    """
    rot = rotation.as_matrix() if isinstance(rotation, Rotation) else rotation
    out = np.eye(4)
    out[:3, :3] = check_array(rot, "rotation", (3, 3))
    out[:3, 3] = check_array(translation, "translation", (3,))
    return check_transform(out, "transform built from rotation")


def invert_transform(dst_from_src: object) -> np.ndarray:
    """Return ``src_from_dst`` (exact rigid inverse, not a general matrix inverse)."""
    arr = check_transform(dst_from_src, "dst_from_src")
    out = np.eye(4)
    rot_t = arr[:3, :3].T
    out[:3, :3] = rot_t
    out[:3, 3] = -rot_t @ arr[:3, 3]
    return out


def apply_transform(dst_from_src: object, points_src: object) -> np.ndarray:
    """Map points: ``points_dst = R @ p + t``.

    Parameters
    ----------
    dst_from_src : (4, 4) float64 rigid transform
    points_src : (N, 3) float64, metres, src frame

    Returns
    -------
    points_dst : (N, 3) float64, metres, dst frame
    """
    arr = check_transform(dst_from_src, "dst_from_src")
    pts = check_points(points_src, "points_src", 3)
    return pts @ arr[:3, :3].T + arr[:3, 3]


def rotate_vectors(dst_from_src: object, vectors_src: object) -> np.ndarray:
    """Rotate direction vectors (no translation): (N, 3) src frame → (N, 3) dst frame."""
    arr = check_transform(dst_from_src, "dst_from_src")
    vec = check_points(vectors_src, "vectors_src", 3)
    return vec @ arr[:3, :3].T


def transform_from_rvec_tvec(rvec: object, tvec: object) -> np.ndarray:
    """OpenCV ``(rvec, tvec)`` (e.g. from ``cv2.solvePnP``, which gives ``cam_from_object``)."""
    r = check_array(np.ravel(np.asarray(rvec, dtype=np.float64)), "rvec", (3,))
    t = check_array(np.ravel(np.asarray(tvec, dtype=np.float64)), "tvec", (3,))
    return transform_from(Rotation.from_rotvec(r), t)


def rvec_tvec_from_transform(dst_from_src: object) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`transform_from_rvec_tvec`: two (3,) float64 arrays (radians, metres)."""
    arr = check_transform(dst_from_src, "dst_from_src")
    return Rotation.from_matrix(arr[:3, :3]).as_rotvec(), arr[:3, 3].copy()


def transform_from_quaternion(quaternion_xyzw: object, translation: object) -> np.ndarray:
    """From a unit quaternion ``(x, y, z, w)`` (normalised here) and a (3,) translation."""
    q = check_array(quaternion_xyzw, "quaternion_xyzw", (4,))
    norm = float(np.linalg.norm(q))
    if norm < 1e-12:
        raise InvalidInputError("quaternion_xyzw has zero norm: it does not describe a rotation")
    return transform_from(Rotation.from_quat(q / norm), translation)


def quaternion_from_transform(dst_from_src: object) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(quaternion_xyzw (4,), translation (3,))``, with w ≥ 0."""
    arr = check_transform(dst_from_src, "dst_from_src")
    q = Rotation.from_matrix(arr[:3, :3]).as_quat()
    if q[3] < 0:
        q = -q
    return q, arr[:3, 3].copy()


def rotation_angle_rad(dst_from_src: object) -> float:
    """Angle of the rotation part, radians in [0, π] (e.g. for loop-closure errors)."""
    arr = check_transform(dst_from_src, "dst_from_src")
    return float(np.linalg.norm(Rotation.from_matrix(arr[:3, :3]).as_rotvec()))
