"""The ``Panorama`` currency and the choice of a rig's panorama camera.

A panorama is an (H, W) image on a :class:`~thermokit.camera.CylindricalCamera` (column ↦
azimuth, wrapping at W; row ↦ height on the cylinder), a validity mask and, per pixel, the
rig camera it was mostly taken from (for NUC masking and for exact viewing rays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from thermokit._check import check_positive
from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.camera import CylindricalCamera, PinholeCamera, Rig

_IMAGE_DTYPES = (np.uint8, np.uint16, np.float32)
#: Default radius of the projection cylinder, metres (docs/architecture.md: people 2–15 m away).
DEFAULT_PROJECTION_RADIUS_M = 5.0
_COVERAGE_ELEVATION_RAD = np.deg2rad(75.0)  # candidate panorama extent searched for coverage


@dataclass(frozen=True, eq=False)
class Panorama:
    """One 360° panorama.

    Parameters
    ----------
    image : (H, W) uint8 (AGC levels), uint16 (raw counts) or float32 (°C)
        Pixels outside ``valid_mask`` hold 0.
    valid_mask : (H, W) bool
        True where at least one present camera saw the pixel.
    camera : CylindricalCamera
        Defines the pixel ↔ ray geometry; ``camera.resolution_wh == (W, H)``.
    source_camera : (H, W) int8, optional
        Index into ``camera_ids`` of the camera with the largest blend weight, −1 where no
        camera contributed.
    camera_ids : tuple of str
        The rig's camera ids, in the order ``source_camera`` indexes them.
    index : int
        Index of the frame set it was composed from (≥ 0).
    timestamp_s : float
        Reference time of that frame set, seconds (float64).

    Raises
    ------
    InvalidInputError
        Shapes that disagree with ``camera``, an unsupported dtype, a non-bool mask.
    """

    image: np.ndarray
    valid_mask: np.ndarray
    camera: CylindricalCamera
    source_camera: np.ndarray | None = None
    camera_ids: tuple[str, ...] = ()
    index: int = 0
    timestamp_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.camera, CylindricalCamera):
            raise InvalidInputError(
                f"Panorama camera must be a CylindricalCamera, got {type(self.camera).__name__}"
            )
        w, h = self.camera.resolution_wh
        img = self.image
        if not isinstance(img, np.ndarray) or img.shape != (h, w):
            shape = getattr(img, "shape", None)
            raise InvalidInputError(
                f"Panorama image must have shape (H, W) = ({h}, {w}) of its camera, got {shape}"
            )
        if img.dtype not in _IMAGE_DTYPES:
            raise InvalidInputError(
                f"Panorama image must be uint8, uint16 or float32, got {img.dtype}"
            )
        mask = self.valid_mask
        if not isinstance(mask, np.ndarray) or mask.shape != (h, w) or mask.dtype != bool:
            raise InvalidInputError(
                f"Panorama valid_mask must be a ({h}, {w}) bool array, got "
                f"{getattr(mask, 'shape', None)} {getattr(mask, 'dtype', None)}"
            )
        if self.source_camera is not None:
            src = self.source_camera
            if not isinstance(src, np.ndarray) or src.shape != (h, w) or src.dtype != np.int8:
                raise InvalidInputError(
                    f"Panorama source_camera must be a ({h}, {w}) int8 array, got "
                    f"{getattr(src, 'shape', None)} {getattr(src, 'dtype', None)}"
                )
        object.__setattr__(self, "camera_ids", tuple(str(c) for c in self.camera_ids))
        if isinstance(self.index, bool) or int(self.index) < 0:
            raise InvalidInputError(f"Panorama index must be an int >= 0, got {self.index!r}")
        object.__setattr__(self, "index", int(self.index))
        if not math.isfinite(float(self.timestamp_s)):
            raise InvalidInputError(f"Panorama timestamp_s must be finite, got {self.timestamp_s}")
        object.__setattr__(self, "timestamp_s", float(self.timestamp_s))

    @property
    def resolution_wh(self) -> tuple[int, int]:
        """(W, H) in pixels."""
        return self.camera.resolution_wh

    @property
    def coverage(self) -> float:
        """Fraction of valid pixels, in [0, 1]."""
        return float(np.count_nonzero(self.valid_mask)) / self.valid_mask.size

    def __repr__(self) -> str:
        w, h = self.resolution_wh
        return (
            f"Panorama({w}×{h} {self.image.dtype}, coverage={self.coverage:.3f}, "
            f"index={self.index}, timestamp_s={self.timestamp_s:.3f})"
        )


# ----------------------------------------------------------------------------- geometry
def _cylinder_points(
    camera: CylindricalCamera, uv: np.ndarray, radius_m: float | None
) -> np.ndarray:
    """Panorama pixels (N, 2) → points on the cylinder of radius R (or directions), rig frame."""
    theta = camera.azimuth_from_u(uv[:, 0])
    height = (camera.cy - uv[:, 1]) / camera.focal_px
    pts = np.stack([np.cos(theta), np.sin(theta), height], axis=1)
    return pts if radius_m is None else pts * radius_m


def _source_pixels(
    rig: Rig, name: str, points_rig: np.ndarray, radius_m: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """Cylinder points (or directions) → pixels of camera ``name`` (N, 2) and in-image (N,)."""
    cam_from_rig = rig.cam_from_rig(name)
    pts = points_rig @ cam_from_rig[:3, :3].T
    if radius_m is not None:
        pts = pts + cam_from_rig[:3, 3]
    camera = _pinhole(rig, name)
    uv, ok = camera.project(pts, return_valid=True)
    ok &= camera.in_image(np.nan_to_num(uv, nan=-1e9))
    return uv, ok


def _pinhole(rig: Rig, name: str) -> PinholeCamera:
    """Rig camera ``name``, which must be a pinhole camera (what :func:`_check_rig` checks)."""
    camera = rig[name]
    if not isinstance(camera, PinholeCamera):
        raise InvalidInputError(
            f"camera {name!r} is a {camera.model} camera: the stitcher needs pinhole "
            "(radtan / fisheye) rig cameras"
        )
    return camera


def _check_rig(rig: Rig) -> None:
    if not isinstance(rig, Rig):
        raise InvalidInputError(f"rig must be a thermokit.camera.Rig, got {type(rig).__name__}")
    for name in rig.names:
        _pinhole(rig, name)
    if len(rig) > 127:
        raise InvalidInputError("the stitcher supports at most 127 cameras (int8 source map)")


def _radius(projection_radius_m: float | None) -> float | None:
    if projection_radius_m is None or np.isinf(projection_radius_m):
        return None
    return check_positive(projection_radius_m, "projection_radius_m")


def _gap_ranges_deg(camera: CylindricalCamera, covered: np.ndarray, cols: np.ndarray) -> str:
    """Human-readable azimuth ranges (degrees) of uncovered sampled columns."""
    bad = ~covered
    ranges, start = [], None
    for i, b in enumerate(bad):
        if b and start is None:
            start = i
        if start is not None and (not b or i == len(bad) - 1):
            stop = i if b else i - 1
            a0 = np.rad2deg(camera.azimuth_from_u(cols[start]))
            a1 = np.rad2deg(camera.azimuth_from_u(cols[stop]))
            ranges.append(f"{a1:.0f}°…{a0:.0f}°")
            start = None
    return ", ".join(ranges[:6])


def panorama_camera_for_rig(
    rig: Rig,
    *,
    width_px: int | None = None,
    projection_radius_m: float | None = DEFAULT_PROJECTION_RADIUS_M,
    top_elevation_rad: float | None = None,
    bottom_elevation_rad: float | None = None,
    require_full_circle: bool = True,
) -> CylindricalCamera:
    """The default panorama of a rig: full circle, rows from what the cameras see.

    Width: ``2π · f`` with ``f = (w/2) / tan(hfov/2)``, the focal length of an ideal pinhole
    with the cameras' horizontal field of view (mean over cameras) — ≈ 772 px for PanoTherm
    (105°, 320 px). The vertical focal length equals the horizontal one (``W / 2π``).

    Rows: from the highest height that every column sees (so the top row is fully valid) down
    to the lowest row any camera sees (the ground near the car; the bottom rows are partly
    invalid where the cameras' footprints are ragged). ``top_elevation_rad`` /
    ``bottom_elevation_rad`` (radians above the rig's horizontal plane) override either end.

    Parameters
    ----------
    rig : the 360° rig (pinhole cameras).
    width_px : panorama width (default: the cameras' angular resolution, see above).
    projection_radius_m : radius of the projection cylinder, metres (None: infinity).
    require_full_circle : raise when some azimuth at the horizon is seen by no camera.

    Returns
    -------
    CylindricalCamera with the horizon at row ``cy``, azimuth origin π (rear at the seam).

    Raises
    ------
    CalibrationError
        The cameras leave a gap in azimuth at the horizon (with ``require_full_circle``), or
        see neither above nor below the horizon.
    """
    _check_rig(rig)
    radius = _radius(projection_radius_m)
    if width_px is None:
        focal = []
        for name in rig.names:
            cam = _pinhole(rig, name)
            hfov_deg, _ = cam.fov_deg()
            if not np.isfinite(hfov_deg):
                raise CalibrationError(
                    f"camera {name!r}: cannot compute its field of view; pass width_px"
                )
            focal.append((cam.width / 2) / np.tan(np.deg2rad(hfov_deg) / 2))
        width = int(4 * round(2 * np.pi * float(np.mean(focal)) / 4))
    else:
        width = int(width_px)
        if width < 8:
            raise InvalidInputError(f"width_px must be >= 8, got {width_px}")
    focal_px = width / (2 * np.pi)
    half_rows = int(np.ceil(np.tan(_COVERAGE_ELEVATION_RAD) * focal_px))
    tall = CylindricalCamera((width, 2 * half_rows + 1), focal_px=focal_px, cy=half_rows)

    def coverage(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(len(rows), len(cols)) bool: some camera sees the pixel."""
        uu, vv = np.meshgrid(cols.astype(np.float64), rows.astype(np.float64))
        pts = _cylinder_points(tall, np.stack([uu.ravel(), vv.ravel()], axis=1), radius)
        seen = np.zeros(len(pts), dtype=bool)
        for name in rig.names:
            seen |= _source_pixels(rig, name, pts, radius)[1]
        return seen.reshape(len(rows), len(cols))

    cols_all = np.arange(width)
    horizon = coverage(np.array([half_rows]), cols_all)[0]
    if require_full_circle and not np.all(horizon):
        raise CalibrationError(
            f"the rig's cameras do not cover 360° at the horizon: no camera sees azimuth "
            f"{_gap_ranges_deg(tall, horizon, cols_all)} (rig frame, atan2(y, x)); check the "
            "rig file's rig_from_cam / fields of view, or pass require_full_circle=False"
        )
    if not np.any(horizon):
        raise CalibrationError("no camera of the rig sees the horizon: check rig_from_cam")
    seen_cols = cols_all[horizon]

    def boundaries(rows: np.ndarray, cols: np.ndarray) -> tuple[int, int]:
        cov = coverage(rows, cols)
        first = np.where(cov.any(axis=0), np.argmax(cov, axis=0), len(rows) - 1)
        top = rows[int(first.max())]  # highest row every column covers
        bottom = rows[int(np.nonzero(cov.any(axis=1))[0].max())]  # lowest row anyone sees
        return int(top), int(bottom)

    step = 4
    top_c, bottom_c = boundaries(np.arange(0, 2 * half_rows + 1, step), seen_cols[::8])
    fine_top = np.arange(max(0, top_c - 2 * step), min(half_rows, top_c + 2 * step) + 1)
    fine_bottom = np.arange(max(half_rows, bottom_c - 2 * step),
                            min(2 * half_rows, bottom_c + 2 * step) + 1)  # fmt: skip
    top_row = boundaries(fine_top, seen_cols[::2])[0]
    bottom_row = boundaries(fine_bottom, seen_cols[::2])[1]
    if top_elevation_rad is not None:
        top_row = int(np.floor(half_rows - np.tan(float(top_elevation_rad)) * focal_px))
    if bottom_elevation_rad is not None:
        bottom_row = int(np.ceil(half_rows - np.tan(float(bottom_elevation_rad)) * focal_px))
    if not (top_row <= half_rows <= bottom_row):
        raise CalibrationError(
            "the chosen rows do not contain the horizon: check top/bottom_elevation_rad"
        )
    height = bottom_row - top_row + 1
    return CylindricalCamera((width, height), focal_px=focal_px, cy=float(half_rows - top_row))
