"""Registration of a rig on its vehicle: ``vehicle_from_rig`` from bearing rays.

Inputs are rays (origin and direction in the rig frame) to points whose vehicle-frame
position is known: the four outer corners of the hood marker, or ≥ 4 measured ground points
(hot-water buckets). The absolute pose is solved on the rays themselves — a DLT on bearing
vectors (planar: ``d ∝ H·[a, b, 1]``, general: ``d ∝ P·[X, 1]``) for the start, then
``scipy.optimize.least_squares`` on the angular residuals with the rays' true origins — so any
central or non-central ray model works (a distorted pinhole, the stitched panorama), also off
the camera's axis.

The hood marker is the simulator's (and the real rig's): an ArUco marker (``DICT_4X4_50``)
whose white cells and one-cell quiet zone are painted (warm) and whose black cells are bare
steel reflecting the cold sky. It is found with ``cv2.aruco`` (which also gives the corner
order, so the square's 4-fold symmetry is resolved); each corner ray is then refined as the
intersection of the two planes (through the camera centre) fitted to sub-pixel edge points
of the adjacent outer border sides — exact under lens distortion, where the sides are curves.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict, Unpack

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from thermokit._check import check_array, check_image, check_points, check_positive
from thermokit._errors import CalibrationError, InvalidInputError, PatternNotFoundError
from thermokit.camera import PinholeCamera, Rig, save_transform
from thermokit.geometry import check_transform, invert_transform, transform_from

#: Rays → (origins (N, 3), unit directions (N, 3)) in the rig frame, for (N, 2) pixels.
PixelRays = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

_EDGE_SAMPLES = 5  # profiles per unit cell edge
_EDGE_T0 = 0.2  # part of a cell edge skipped at each end (where other edges meet)
_EDGE_HALF_WINDOW = 0.45  # profile half-length, cells
_PROFILE_STEPS = 97
_MIN_EDGE_CONTRAST = 0.35  # of the marker's contrast, for an edge profile to count


# ----------------------------------------------------------------------------- marker
class _MarkerOptions(TypedDict, total=False):
    """The optional fields of :class:`HoodMarker` (keywords of its constructors)."""

    yaw_rad: float
    dictionary: str
    marker_id: int | None


@dataclass(frozen=True)
class HoodMarker:
    """A flat square ArUco marker lying horizontally on the vehicle.

    Parameters
    ----------
    size_m : side of the marker's black border, metres.
    centre_vehicle_m : (3,) centre of the marker in the vehicle frame, metres (z = its height
        above the ground).
    yaw_rad : rotation of the printed pattern about the vehicle's z axis. 0: the pattern's
        top edge faces forward (+x) and its rows run towards −y, i.e. it reads upright from
        a roof rig behind it.
    dictionary : ``cv2.aruco`` dictionary name.
    marker_id : the marker's id in the dictionary (None: accept any id).
    """

    size_m: float
    centre_vehicle_m: tuple[float, float, float]
    yaw_rad: float = 0.0
    dictionary: str = "DICT_4X4_50"
    marker_id: int | None = 7

    def __post_init__(self) -> None:
        object.__setattr__(self, "size_m", check_positive(self.size_m, "marker size_m"))
        c = check_array(self.centre_vehicle_m, "centre_vehicle_m", (3,))
        object.__setattr__(self, "centre_vehicle_m", tuple(float(v) for v in c))
        if not np.isfinite(self.yaw_rad):
            raise InvalidInputError("marker yaw_rad must be finite")
        if not hasattr(cv2.aruco, self.dictionary):
            raise InvalidInputError(
                f"unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_4X4_50, DICT_5X5_100)"
            )

    @classmethod
    def from_front_offset(
        cls,
        size_m: float,
        height_m: float,
        offset_m: float,
        vehicle_front_x_m: float,
        **kwargs: Unpack[_MarkerOptions],
    ) -> HoodMarker:
        """A marker centred on the vehicle's axis, ``offset_m`` behind its front.

        Parameters
        ----------
        size_m : marker side (black border), metres.
        height_m : height of the marker above the ground, metres.
        offset_m : distance from the vehicle's front (x = ``vehicle_front_x_m``) back to the
            marker's centre, metres.
        vehicle_front_x_m : x of the vehicle's front in the vehicle frame (half the length
            when the origin is the centre of the footprint), metres.
        """
        centre = (float(vehicle_front_x_m) - float(offset_m), 0.0, float(height_m))
        return cls(size_m, centre, **kwargs)

    def pattern_to_vehicle(self, cells_xy: np.ndarray) -> np.ndarray:
        """Pattern coordinates (N, 2) in cells → (N, 3) float64 vehicle-frame points, metres.

        Cells: x along the rows, y down the pattern, the black border spans [0, 6]².
        """
        cells = np.asarray(cells_xy, np.float64).reshape(-1, 2)
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        ex = np.array([s, -c, 0.0])  # pattern x in the vehicle frame (yaw 0: −y)
        ey = np.array([-c, -s, 0.0])  # pattern y (yaw 0: −x, towards the rig)
        cell = self.size_m / 6
        top_left = np.asarray(self.centre_vehicle_m) - 3 * cell * (ex + ey)
        return top_left + cell * (cells[:, :1] * ex + cells[:, 1:] * ey)

    def corners_vehicle(self) -> np.ndarray:
        """(4, 3) float64, metres, vehicle frame: outer corners of the black border.

        In ArUco order (TL, TR, BR, BL of the printed pattern).
        """
        return self.pattern_to_vehicle(np.array([[0, 0], [6, 0], [6, 6], [0, 6]]))


@dataclass(frozen=True)
class MarkerObservation:
    """The hood marker measured in one image.

    Attributes
    ----------
    marker_id : the decoded id
    corners_uv : (4, 2) float64 pixels, ArUco order, from ``cv2.aruco`` (coarse)
    edge_uv : (M, 2) float64 pixels, sub-pixel points on the pattern's cell edges
    edge_segments : (M, 2, 2) float64, the edge each point lies on, pattern coordinates
        (cells: x along the rows, y down; the black border spans [0, 6]²)
    side_ratio : shortest / longest side of the marker in the image (1 = seen square on)
    """

    marker_id: int
    corners_uv: np.ndarray
    edge_uv: np.ndarray
    edge_segments: np.ndarray
    side_ratio: float


def _to_u8(image: np.ndarray, valid_mask: np.ndarray | None) -> np.ndarray:
    if image.dtype == np.uint8:
        return image
    img = image.astype(np.float32)
    vals = img[valid_mask] if valid_mask is not None else img.ravel()
    lo, hi = np.percentile(vals, (0.5, 99.5)) if vals.size else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1.0
    out = np.clip((img - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)
    if valid_mask is not None:
        out[~valid_mask] = 0
    return out


def _aruco_find(
    image_u8: np.ndarray, dictionary: str, marker_id: int | None
) -> tuple[np.ndarray, int] | None:
    """(4, 2) corners (ArUco order) and id of the wanted marker, or None."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.minMarkerPerimeterRate = 0.01
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)), params
    )
    for scale in (1, 2, 3):
        img = image_u8 if scale == 1 else cv2.resize(
            image_u8, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC
        )  # fmt: skip
        corners, ids, _ = detector.detectMarkers(img)
        if ids is None:
            continue
        for c, i in zip(corners, ids.ravel(), strict=True):
            if marker_id is None or int(i) == marker_id:
                # upscaled pixel centres: x_small = (x_big + 0.5) / scale − 0.5
                pts = (np.asarray(c, np.float64).reshape(4, 2) + 0.5) / scale - 0.5
                return pts, int(i)
    return None


def _pattern_edges(dictionary: str, marker_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit cell edges between dark and bright cells, pattern coordinates (cells).

    Segments (S, 2, 2) and the unit normal (S, 2) pointing to the bright side.
    """
    aruco = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    bits = cv2.aruco.generateImageMarker(aruco, marker_id, 6) > 127
    grid = np.ones((8, 8), bool)  # one-cell bright quiet zone around the 6 × 6 pattern
    grid[1:7, 1:7] = bits
    segs, normals = [], []
    for r in range(1, 8):  # horizontal edges at y = r − 1, between grid rows r − 1 and r
        for c in range(1, 7):
            if grid[r - 1, c] != grid[r, c]:
                segs.append(((c - 1, r - 1), (c, r - 1)))
                normals.append((0.0, 1.0) if grid[r, c] else (0.0, -1.0))
    for c in range(1, 8):  # vertical edges at x = c − 1
        for r in range(1, 7):
            if grid[r, c - 1] != grid[r, c]:
                segs.append(((c - 1, r - 1), (c - 1, r)))
                normals.append((1.0, 0.0) if grid[r, c] else (-1.0, 0.0))
    return np.asarray(segs, np.float64), np.asarray(normals, np.float64)


def _measure_edges(
    image: np.ndarray,
    segments: np.ndarray,
    normals: np.ndarray,
    to_image: Callable[[np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel edge points: (M, 2) pixels and the index (M,) of their segment.

    Along each edge, profiles cross it from the dark to the bright side over
    ±``_EDGE_HALF_WINDOW`` cells (mapped into the image by ``to_image``); the edge is where
    the *area* under the normalised profile puts it (for a step from lo to hi at s0 on
    [0, L] the area is L − s0), which is insensitive to blur and to the sampling phase.
    """
    img = image.astype(np.float32)
    t = np.linspace(_EDGE_T0, 1 - _EDGE_T0, _EDGE_SAMPLES)
    p = segments[:, :1, :] + t[None, :, None] * (segments[:, 1:, :] - segments[:, :1, :])
    p = p.reshape(-1, 2)  # (S·k, 2) pattern points on the edges
    nrm = np.repeat(normals, len(t), axis=0)
    seg_idx = np.repeat(np.arange(len(segments)), len(t))
    ends = to_image(np.vstack([p - _EDGE_HALF_WINDOW * nrm, p + _EDGE_HALF_WINDOW * nrm]))
    a, b = ends[: len(p)], ends[len(p) :]
    length = np.linalg.norm(b - a, axis=1)
    steps = np.linspace(0.0, 1.0, _PROFILE_STEPS)
    xy = a[:, None, :] + steps[None, :, None] * (b - a)[:, None, :]
    prof = cv2.remap(
        img, xy[..., 0].astype(np.float32), xy[..., 1].astype(np.float32), cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).astype(np.float64)  # fmt: skip
    lo = prof[:, :3].mean(axis=1)
    hi = prof[:, -3:].mean(axis=1)
    contrast = np.median(hi - lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        norm = (prof - lo[:, None]) / (hi - lo)[:, None]
    frac = 1.0 - np.trapezoid(np.clip(norm, -0.5, 1.5), steps, axis=1)
    ok = (
        np.isfinite(frac) & (frac > 0.15) & (frac < 0.85) & (length > 0.5)
        & ((hi - lo) * np.sign(contrast) > _MIN_EDGE_CONTRAST * abs(contrast))
    )  # fmt: skip
    uv = a + frac[:, None] * (b - a)
    return uv[ok], seg_idx[ok]


def detect_marker(
    image: np.ndarray,
    *,
    dictionary: str = "DICT_4X4_50",
    marker_id: int | None = None,
    valid_mask: np.ndarray | None = None,
    to_image: Callable[[np.ndarray], np.ndarray] | None = None,
) -> MarkerObservation:
    """Find the hood marker (``cv2.aruco``) and measure its cell edges to sub-pixel accuracy.

    Parameters
    ----------
    image : (H, W) uint8 / uint16 / float32 (°C) thermal image (a camera frame or a
        panorama).
    dictionary, marker_id : the ArUco dictionary and the wanted id (None: any).
    valid_mask : (H, W) bool, pixels to use (e.g. the panorama's validity).
    to_image : pattern coordinates (N, 2) → image pixels (N, 2), to place the edge profiles
        (e.g. from a first pose through the exact lens model); default: the homography of
        the detected corners.

    Raises
    ------
    PatternNotFoundError
        No marker of that dictionary / id in the image, or too few sharp edges.
    """
    img = check_image(image, "image")
    found = _aruco_find(_to_u8(img, valid_mask), dictionary, marker_id)
    if found is None:
        what = f"id {marker_id}" if marker_id is not None else "any id"
        raise PatternNotFoundError(
            f"hood marker ({dictionary}, {what}) not found: check that the camera facing the "
            "hood is used, the dictionary / id (--marker-id), and that the marker is warm "
            "(at least ~20 px wide in the image)"
        )
    corners, found_id = found
    side = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    side_ratio = float(side.min() / max(side.max(), 1e-9))
    if to_image is None:
        cells = np.array([[0, 0], [6, 0], [6, 6], [0, 6]], np.float64)
        homography = cv2.getPerspectiveTransform(cells.astype(np.float32),
                                                 corners.astype(np.float32))  # fmt: skip

        def to_image(m: np.ndarray) -> np.ndarray:
            return cv2.perspectiveTransform(m.reshape(-1, 1, 2), homography)[:, 0]

    segments, normals = _pattern_edges(dictionary, found_id)
    uv, idx = _measure_edges(img, segments, normals, to_image)
    if len(uv) < 0.3 * len(segments) * _EDGE_SAMPLES:
        raise PatternNotFoundError(
            f"hood marker found but only {len(uv)} sharp edge points measured: the marker is "
            "too small, blurred or seen too obliquely"
        )
    return MarkerObservation(found_id, corners, uv, segments[idx], side_ratio)


def camera_pixel_rays(rig: Rig, camera_id: str) -> PixelRays:
    """Pixel → ray function of one rig camera: origin = camera centre, rig frame."""
    camera = rig[camera_id]
    rig_from_cam = rig.rig_from_cam[camera_id]

    def rays(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d, ok = camera.unproject(np.asarray(uv, np.float64), return_valid=True)
        if not np.all(ok):
            raise PatternNotFoundError(
                f"marker pixels lie outside camera {camera_id!r}'s lens model: check the "
                "calibration"
            )
        return np.broadcast_to(rig_from_cam[:3, 3], d.shape).copy(), d @ rig_from_cam[:3, :3].T

    return rays


# ----------------------------------------------------------------------------- solver
def _plane_basis(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centroid, (3, 3) basis (e1, e2, normal as rows) and RMS off-plane distance."""
    c = points.mean(axis=0)
    _, sing, vt = np.linalg.svd(points - c)
    vt[2] = np.cross(vt[0], vt[1])  # right-handed
    rms = float(sing[-1] / np.sqrt(len(points))) if len(points) > 3 else 0.0
    return c, vt, rms


def _rotation_from_matrix(m: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    if np.linalg.det(r) < 0:
        r = u @ np.diag([1.0, 1.0, -1.0]) @ vt
    return r


def _dlt_init(points: np.ndarray, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """``rig_from_world`` from a DLT on bearing vectors (central approximation)."""
    centre_o = origins.mean(axis=0)
    c, basis, off_plane = _plane_basis(points)
    extent = float(np.sqrt(np.mean(np.sum((points - c) ** 2, axis=1))))
    if extent <= 0:
        raise CalibrationError("all registration points coincide: use ≥ 4 distinct points")
    planar = off_plane < 1e-3 * extent
    if planar:
        ab = (points - c) @ basis[:2].T / extent  # normalised plane coordinates
        q = np.c_[ab, np.ones(len(ab))]
        rows = []
        for qi, d in zip(q, dirs, strict=True):
            # d × (H q) = 0 → 3 equations (2 independent) in the 9 entries of H (row-major)
            skew = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
            rows.append(np.kron(skew, qi))
        _, _, vt = np.linalg.svd(np.vstack(rows))
        h = vt[-1].reshape(3, 3)
        if np.mean(np.sum((q @ h.T) * dirs, axis=1)) < 0:
            h = -h
        lam = (np.linalg.norm(h[:, 0]) + np.linalg.norm(h[:, 1])) / 2
        h = h / lam
        r1, r2 = h[:, 0], h[:, 1]  # ≈ R e1, R e2
        m = np.c_[r1, r2, np.cross(r1, r2)] @ basis  # R maps basis rows → r columns
        rot = _rotation_from_matrix(m)
        # H q = R (c + extent·(a e1 + b e2)) + t − o, with H scaled by 1/extent
        t = h[:, 2] * extent - rot @ c + centre_o
        return transform_from(rot, t)
    if len(points) < 6:
        raise CalibrationError(
            "non-planar registration points need at least 6 rays for a start (or pass an "
            "initial vehicle_from_rig)"
        )
    xn = (points - c) / extent
    xh = np.c_[xn, np.ones(len(xn))]
    rows = []
    for xi, d in zip(xh, dirs, strict=True):
        skew = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
        rows.append(np.kron(skew, xi))
    _, _, vt = np.linalg.svd(np.vstack(rows))
    p = vt[-1].reshape(3, 4)
    if np.mean(np.sum((xh @ p.T) * dirs, axis=1)) < 0:
        p = -p
    lam = np.cbrt(abs(np.linalg.det(p[:, :3])))
    p = p / lam
    rot = _rotation_from_matrix(p[:, :3])
    t = p[:, 3] * extent - rot @ c + centre_o
    return transform_from(rot, t)


def _tangent_residuals(
    x: np.ndarray, points: np.ndarray, origins: np.ndarray, basis_u: np.ndarray,
    basis_v: np.ndarray,
) -> np.ndarray:  # fmt: skip
    rot = Rotation.from_rotvec(x[:3]).as_matrix()
    p = points @ rot.T + x[3:] - origins
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return np.concatenate([np.sum(p * basis_u, axis=1), np.sum(p * basis_v, axis=1)])


@dataclass(frozen=True)
class RaySolution:
    """``world_from_rig`` solved from rays.

    Attributes
    ----------
    world_from_rig : (4, 4) float64
    residuals_rad : (N,) float64 angle between each ray and its point, radians
    rms_rad : RMS of ``residuals_rad``
    """

    world_from_rig: np.ndarray
    residuals_rad: np.ndarray
    rms_rad: float


def solve_pose_from_rays(
    points_world: object,
    ray_origins_rig: object,
    ray_directions_rig: object,
    *,
    initial_world_from_rig: np.ndarray | None = None,
    loss: str = "linear",
) -> RaySolution:
    """Absolute pose of the rig from rays to known points (P3P/PnP on bearing vectors).

    Parameters
    ----------
    points_world : (N, 3) float64, metres, world (e.g. vehicle) frame, N ≥ 4 (≥ 6 when not
        coplanar and without ``initial_world_from_rig``).
    ray_origins_rig : (N, 3) float64, metres, rig frame (camera centres).
    ray_directions_rig : (N, 3) float64, rig frame (normalised here).
    initial_world_from_rig : optional (4, 4) start; default: DLT on the bearing vectors.
    loss : ``scipy.optimize.least_squares`` loss (``linear``, ``soft_l1``, ``huber``...).

    Returns
    -------
    RaySolution

    Raises
    ------
    CalibrationError
        Too few or degenerate points, rays pointing away from their points at the solution.
    """
    pts = check_points(points_world, "points_world", 3)
    origins = check_points(ray_origins_rig, "ray_origins_rig", 3)
    dirs = check_points(ray_directions_rig, "ray_directions_rig", 3)
    if not (len(pts) == len(origins) == len(dirs)):
        raise InvalidInputError(
            f"points_world ({len(pts)}), ray_origins_rig ({len(origins)}) and "
            f"ray_directions_rig ({len(dirs)}) must have the same length"
        )
    if len(pts) < 4:
        raise CalibrationError(
            f"the rig's pose needs at least 4 known points, got {len(pts)}: add ground points "
            "(hot buckets) or use the hood marker's 4 corners"
        )
    norms = np.linalg.norm(dirs, axis=1, keepdims=True)
    if np.any(norms < 1e-12):
        raise InvalidInputError("ray_directions_rig contains zero vectors")
    dirs = dirs / norms
    if initial_world_from_rig is None:
        rig_from_world = _dlt_init(pts, origins, dirs)
    else:
        rig_from_world = invert_transform(
            check_transform(initial_world_from_rig, "initial_world_from_rig")
        )
    helper = np.where(np.abs(dirs[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    basis_u = np.cross(dirs, helper)
    basis_u /= np.linalg.norm(basis_u, axis=1, keepdims=True)
    basis_v = np.cross(dirs, basis_u)
    x0 = np.r_[Rotation.from_matrix(rig_from_world[:3, :3]).as_rotvec(), rig_from_world[:3, 3]]
    sol = least_squares(
        _tangent_residuals, x0, args=(pts, origins, basis_u, basis_v), loss=loss,
        x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200,
    )  # fmt: skip
    rig_from_world = transform_from(Rotation.from_rotvec(sol.x[:3]), sol.x[3:])
    p = pts @ rig_from_world[:3, :3].T + rig_from_world[:3, 3] - origins
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    cosang = np.sum(p * dirs, axis=1)
    residuals = np.arctan2(np.linalg.norm(np.cross(p, dirs), axis=1), cosang)
    if np.any(cosang <= 0):
        raise CalibrationError(
            "the pose solution puts registration points behind their rays: check the "
            "point ↔ ray correspondences (order of the points)"
        )
    return RaySolution(
        invert_transform(rig_from_world), residuals, float(np.sqrt(np.mean(residuals**2)))
    )


# ----------------------------------------------------------------------------- workflow
@dataclass(frozen=True)
class Registration:
    """Result of a registration.

    Attributes
    ----------
    vehicle_from_rig : (4, 4) float64
    rms_residual_rad : RMS angle between rays and their points at the solution, radians
    n_rays : rays used
    n_views : images (frame sets) in which the target was measured
    method : ``hood_marker`` or ``ground_points``
    camera_id : camera that saw the marker ("" for ground points / panoramas)
    obliquity_rad : angle between the marker's normal and the line of sight (NaN for ground
        points)
    """

    vehicle_from_rig: np.ndarray
    rms_residual_rad: float
    n_rays: int
    n_views: int
    method: str
    camera_id: str = ""
    obliquity_rad: float = float("nan")

    def save(self, path: str | Path) -> Path:
        """Write ``vehicle_from_rig`` as a registration YAML (``load_transform`` reads it)."""
        meta: dict[str, object] = {
            "method": self.method,
            "rms_residual_deg": float(np.rad2deg(self.rms_residual_rad)),
            "n_rays": self.n_rays,
            "n_views": self.n_views,
        }
        if self.camera_id:
            meta["camera_id"] = self.camera_id
        if np.isfinite(self.obliquity_rad):
            meta["obliquity_deg"] = float(np.rad2deg(self.obliquity_rad))
        return save_transform(path, "vehicle_from_rig", self.vehicle_from_rig, metadata=meta)


def facing_camera(rig: Rig, direction_rig: object) -> str:
    """The rig camera whose optical axis is closest to a rig-frame direction (3,)."""
    d = check_array(direction_rig, "direction_rig", (3,))
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    best = max(rig.names, key=lambda n: float(rig.rig_from_cam[n][:3, 2] @ d))
    return best


def _line_residuals(
    x: np.ndarray, origins: np.ndarray, dirs: np.ndarray, q1: np.ndarray, q2: np.ndarray
) -> np.ndarray:
    """Sine of the angle between each ray and the plane (its origin, 3D line q1–q2)."""
    rot = Rotation.from_rotvec(x[:3]).as_matrix()
    p1 = q1 @ rot.T + x[3:] - origins
    p2 = q2 @ rot.T + x[3:] - origins
    n = np.cross(p1, p2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.sum(n * dirs, axis=1)


def _refine_on_lines(
    rig_from_world: np.ndarray, origins: np.ndarray, dirs: np.ndarray, q1: np.ndarray,
    q2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Robust least squares of the pose on point-on-line rays: (rig_from_world, residuals)."""
    x0 = np.r_[Rotation.from_matrix(rig_from_world[:3, :3]).as_rotvec(), rig_from_world[:3, 3]]
    r0 = _line_residuals(x0, origins, dirs, q1, q2)
    scale = max(1.4826 * float(np.median(np.abs(r0 - np.median(r0)))), 1e-6)
    sol = least_squares(
        _line_residuals, x0, args=(origins, dirs, q1, q2), loss="soft_l1", f_scale=scale,
        x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=100,
    )  # fmt: skip
    pose = transform_from(Rotation.from_rotvec(sol.x[:3]), sol.x[3:])
    return pose, _line_residuals(sol.x, origins, dirs, q1, q2)


def _register_views(
    images: Sequence[np.ndarray],
    pixel_rays: PixelRays,
    project_rig: Callable[[np.ndarray], np.ndarray],
    marker: HoodMarker,
    min_side_ratio: float,
) -> tuple[np.ndarray, float, int, int]:
    """(vehicle_from_rig, RMS residual rad, rays, views) from the marker in several images."""
    found = []
    for image in images:
        try:
            found.append(
                (image, detect_marker(image, dictionary=marker.dictionary,
                                      marker_id=marker.marker_id))
            )  # fmt: skip
        except PatternNotFoundError:
            continue
    if not found:
        return np.eye(4), float("nan"), 0, 0
    ratio = float(np.median([obs.side_ratio for _, obs in found]))
    if ratio < min_side_ratio:
        raise CalibrationError(
            f"hood marker seen too obliquely (shortest/longest side {ratio:.2f} < "
            f"{min_side_ratio}): its edges are unreliable; use a larger marker or mount it "
            "facing the rig"
        )
    corners_v = marker.corners_vehicle()
    o, d = pixel_rays(np.vstack([obs.corners_uv for _, obs in found]))
    start = solve_pose_from_rays(np.tile(corners_v, (len(found), 1)), o, d)
    rig_from_vehicle = invert_transform(start.world_from_rig)
    observations = [obs for _, obs in found]
    residuals = start.residuals_rad
    for refinement in range(2):
        if refinement:  # re-measure the edges where the exact lens model now puts them

            def to_image(cells: np.ndarray, pose: np.ndarray = rig_from_vehicle) -> np.ndarray:
                pts = marker.pattern_to_vehicle(cells)
                return project_rig(pts @ pose[:3, :3].T + pose[:3, 3])

            observations = []
            for image, _ in found:
                try:
                    observations.append(
                        detect_marker(image, dictionary=marker.dictionary,
                                      marker_id=marker.marker_id, to_image=to_image)
                    )  # fmt: skip
                except PatternNotFoundError:
                    continue
        uv = np.vstack([obs.edge_uv for obs in observations])
        seg = np.vstack([obs.edge_segments for obs in observations])
        o, d = pixel_rays(uv)
        q1 = marker.pattern_to_vehicle(seg[:, 0])
        q2 = marker.pattern_to_vehicle(seg[:, 1])
        rig_from_vehicle, residuals = _refine_on_lines(rig_from_vehicle, o, d, q1, q2)
    rms = float(np.sqrt(np.mean(np.arcsin(np.clip(residuals, -1, 1)) ** 2)))
    return invert_transform(rig_from_vehicle), rms, len(residuals), len(found)


def register_marker(
    rig: Rig,
    frame_sets: Sequence[Mapping[str, np.ndarray | None]],
    marker: HoodMarker,
    *,
    camera_id: str | None = None,
    prior_vehicle_from_rig: np.ndarray | None = None,
    max_obliquity_rad: float = np.deg2rad(80.0),
    min_side_ratio: float = 0.15,
) -> Registration:
    """``vehicle_from_rig`` from the hood marker seen by the camera facing it.

    The pose starts from the marker's four corners (DLT on bearing vectors), is refined on
    every sub-pixel point of the pattern's cell edges (each ray must lie in the plane of the
    camera centre and its 3D edge; robust least squares), then the edges are re-measured
    where that pose and the exact lens model put them, and the pose refined once more.

    Parameters
    ----------
    rig : the calibrated rig.
    frame_sets : frames (camera id → (H, W) image or None) in which the marker is visible;
        the vehicle must not move relative to the rig between them (all views are solved
        together, averaging image noise).
    marker : the marker's size and place on the vehicle.
    camera_id : the camera to search (default: the one facing the marker under the prior).
    prior_vehicle_from_rig : rough registration used only to pick the camera (default:
        rig axes aligned with the vehicle's).
    max_obliquity_rad : reject when the line of sight is farther than this from the
        marker's normal.
    min_side_ratio : reject when the marker's shortest image side is shorter than this
        fraction of its longest (seen too obliquely).

    Raises
    ------
    PatternNotFoundError
        The marker is in none of the frame sets.
    CalibrationError
        The marker is seen too obliquely, or the pose cannot be solved.
    """
    if not isinstance(rig, Rig):
        raise InvalidInputError(f"rig must be a Rig, got {type(rig).__name__}")
    if camera_id is None:
        prior = (
            np.eye(4)
            if prior_vehicle_from_rig is None
            else check_transform(prior_vehicle_from_rig, "prior_vehicle_from_rig")
        )
        rig_from_vehicle = invert_transform(prior)
        centre_rig = (
            rig_from_vehicle[:3, :3] @ np.asarray(marker.centre_vehicle_m)
            + (rig_from_vehicle[:3, 3])
        )
        camera_id = facing_camera(rig, centre_rig)
    camera = rig[camera_id]
    if not isinstance(camera, PinholeCamera):
        raise InvalidInputError(f"camera {camera_id!r} must be a pinhole camera")
    cam_from_rig = rig.cam_from_rig(camera_id)

    def project_rig(points_rig: np.ndarray) -> np.ndarray:
        uv, _ = camera.project(points_rig @ cam_from_rig[:3, :3].T + cam_from_rig[:3, 3],
                               return_valid=True)  # fmt: skip
        return np.nan_to_num(uv, nan=-1e6)

    images = [im for im in (f.get(camera_id) for f in frame_sets) if im is not None]
    vehicle_from_rig, rms, n_rays, n_views = _register_views(
        images, camera_pixel_rays(rig, camera_id), project_rig, marker, min_side_ratio
    )
    if not n_views:
        what = f"id {marker.marker_id}" if marker.marker_id is not None else "any id"
        raise PatternNotFoundError(
            f"hood marker ({marker.dictionary}, {what}) not found in camera {camera_id!r} in "
            f"any of {len(frame_sets)} frame set(s): check --marker-id / the dictionary, pass "
            "the camera facing the hood (--camera), and that the engine/marker is warm"
        )
    cam_centre_v = (
        vehicle_from_rig[:3, :3] @ rig.rig_from_cam[camera_id][:3, 3] + (vehicle_from_rig[:3, 3])
    )
    sight = np.asarray(marker.centre_vehicle_m) - cam_centre_v
    obliquity = float(np.arccos(abs(sight[2]) / max(np.linalg.norm(sight), 1e-12)))
    if obliquity > max_obliquity_rad:
        raise CalibrationError(
            f"hood marker seen {np.rad2deg(obliquity):.0f}° off its normal (limit "
            f"{np.rad2deg(max_obliquity_rad):.0f}°): the pose is unreliable; move the marker "
            "closer to the rig or tilt it towards the camera"
        )
    return Registration(vehicle_from_rig, rms, n_rays, n_views, "hood_marker", camera_id, obliquity)


def register_ground_points(
    points_vehicle: object,
    ray_origins_rig: object,
    ray_directions_rig: object,
    *,
    initial_vehicle_from_rig: np.ndarray | None = None,
) -> Registration:
    """``vehicle_from_rig`` from ≥ 4 measured points (hot buckets) and the rays to them.

    Parameters
    ----------
    points_vehicle : (N, 3) float64, metres, vehicle frame (e.g. the buckets' water-surface
        centres, measured with a tape).
    ray_origins_rig, ray_directions_rig : (N, 3) float64, rig frame — e.g. from
        :func:`camera_pixel_rays` of the camera that sees each bucket, or ``Stitcher.rays``
        of panorama pixels.
    initial_vehicle_from_rig : optional start (default: DLT on the bearing vectors).

    Raises
    ------
    CalibrationError
        Fewer than 4 points, degenerate geometry.
    """
    sol = solve_pose_from_rays(
        points_vehicle,
        ray_origins_rig,
        ray_directions_rig,
        initial_world_from_rig=initial_vehicle_from_rig,
        loss="soft_l1",
    )
    return Registration(sol.world_from_rig, sol.rms_rad, len(sol.residuals_rad), 1, "ground_points")
