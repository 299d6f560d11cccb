"""Stitch tables: which source pixel feeds each panorama pixel, and with what weight.

Built once per :class:`~thermokit.pano.Stitcher` from the rig and the panorama camera:

- per camera, backward maps ``map_x``, ``map_y`` (H, W) float32 source pixels (−10000 where the
  camera does not see the panorama pixel) and the feather distance ``dist`` (distance of the
  source pixel to its image border, OpenCV's feather rule; 0 = unseen);
- the panorama's columns cut into *core runs* (one camera has weight there) and *overlap
  strips* (several cameras), each with fixed-point maps (``cv2.convertMaps(...,
  cv2.CV_16SC2)``) restricted to its columns;
- when every strip has two cameras and all frames are one size, the *stacked* tables (float
  maps): one remap of the vertically stacked frames for the whole panorama (cores and each
  strip's left camera) and one wide remap for the strips' right cameras (see
  :mod:`._compose`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from thermokit._errors import CalibrationError
from thermokit.camera import CylindricalCamera, Rig
from thermokit.pano._panorama import _cylinder_points, _source_pixels

_INVALID_COORD = -10_000.0  # far outside every source image: BORDER_CONSTANT yields 0
_WEIGHT_SCALE = 1000.0  # blendLinear adds 1e-5 to the weight sum; keep that relative bias tiny

FixedMap = tuple[np.ndarray, np.ndarray]  # cv2.CV_16SC2 map1 (H, W, 2) int16, map2 (H, W) uint16
FloatMap = tuple[np.ndarray, np.ndarray]  # cv2.CV_32FC1 x (H, W), y (H, W) float32


@dataclass
class _CoreRun:
    cam: int
    c0: int
    c1: int
    map1: np.ndarray
    map2: np.ndarray


@dataclass
class _StripRun:
    cams: tuple[int, ...]
    c0: int
    c1: int
    map1: list[np.ndarray]  # invalid pixels clamped into the image (fast; weight 0 there)
    map2: list[np.ndarray]
    far1: list[np.ndarray]  # invalid pixels far outside (→ 0), for a lone present camera
    far2: list[np.ndarray]
    weight: list[np.ndarray]  # (H, c1 − c0) float32, raw feather distance × _WEIGHT_SCALE


@dataclass
class _StackedTables:
    """Tables for composing from the stacked frames (every camera present, one size).

    The frames are copied into one preallocated stack (camera ``k`` at rows ``k·h … k·h+h``,
    two zero rows at the end that unseen pixels read).

    ``main`` — maps of the whole panorama into the stack: core columns from their camera,
    strip columns from the strip's left camera; ``right`` — maps of the strips' right
    cameras, all strips side by side (H, Σ strip widths); both as float (``CV_32FC1`` x,
    y) tables: OpenCV 5.1's float-map bilinear path measured ≈ 1.1× faster than the
    fixed-point (``CV_16SC2``) one on uint8 stacks and ≈ 1.8× on float32 ones, and it does not
    quantise positions to 1/32 px (uint8 results differ from the fixed-point ones by ≤ 1
    level). ``weights`` —
    per strip, the left and right feather weights (H, strip width) float32; ``offsets`` —
    start column of each strip in the right-side tables; ``buffers`` — preallocated stack
    and right-side scratch per dtype.
    """

    main: FloatMap
    right: FloatMap
    weights: list[tuple[np.ndarray, np.ndarray]]
    offsets: np.ndarray
    stack_rows: int
    buffers: dict[np.dtype, tuple[np.ndarray, np.ndarray]]


@dataclass
class StitchTables:
    """Every table of a stitch (see the module docstring); ``n`` cameras in rig order.

    Attributes
    ----------
    map_x, map_y : (n, H, W) float32 source pixels; −10000 where unseen
    dist : (n, H, W) float32 feather distance, source pixels; 0 where unseen
    cores, strips : column runs with one camera / several cameras
    gaps : (first column, end column) runs no camera sees
    stacked : the stacked-frame tables, or None when they do not apply
    yaw_rad : (n,) float64 azimuth of each camera's optical axis in the rig frame
    """

    map_x: np.ndarray
    map_y: np.ndarray
    dist: np.ndarray
    cores: list[_CoreRun]
    strips: list[_StripRun]
    gaps: list[tuple[int, int]]
    stacked: _StackedTables | None
    yaw_rad: np.ndarray


def _column_runs(active: np.ndarray) -> list[tuple[tuple[int, ...], int, int]]:
    """(n_cams, W) bool → runs (camera set, first column, end column) of equal camera sets."""
    w = active.shape[1]
    keys = [tuple(int(k) for k in np.nonzero(active[:, c])[0]) for c in range(w)]
    runs, start = [], 0
    for c in range(1, w + 1):
        if c == w or keys[c] != keys[start]:
            runs.append((keys[start], start, c))
            start = c
    return runs


def build_tables(
    rig: Rig,
    names: tuple[str, ...],
    camera: CylindricalCamera,
    projection_radius_m: float | None,
    cap: float | None,
    require_full_circle: bool,
) -> StitchTables:
    """The tables of ``names`` (rig order) onto ``camera``; ``cap`` caps the feather ramp.

    Raises
    ------
    CalibrationError
        A camera sees no pixel of the panorama, or (``require_full_circle``) a column is seen
        by no camera.
    """
    w, h = camera.resolution_wh
    pts = _cylinder_points(camera, camera.pixel_grid(), projection_radius_m)
    n = len(names)
    map_x = np.empty((n, h, w), np.float32)
    map_y = np.empty((n, h, w), np.float32)
    dist = np.zeros((n, h, w), np.float32)
    near = []
    for k, name in enumerate(names):
        cam = rig[name]
        uv, ok = _source_pixels(rig, name, pts, projection_radius_m)
        centre = np.array([(cam.width - 1) / 2, (cam.height - 1) / 2])
        uv = np.where(np.isfinite(uv), uv, centre)
        d = np.minimum.reduce(
            [
                uv[:, 0] + 0.5,
                cam.width - 0.5 - uv[:, 0],
                uv[:, 1] + 0.5,
                cam.height - 0.5 - uv[:, 1],
            ]
        )
        if cap is not None:
            d = np.minimum(d, cap)
        ok &= d > 0
        mx = np.clip(uv[:, 0], 0.0, cam.width - 1.0)
        my = np.clip(uv[:, 1], 0.0, cam.height - 1.0)
        map_x[k] = np.where(ok, mx, _INVALID_COORD).reshape(h, w)
        map_y[k] = np.where(ok, my, _INVALID_COORD).reshape(h, w)
        dist[k] = np.where(ok, d, 0.0).reshape(h, w)
        # out-of-image taps take cv2.remap's slow border path: where the weight is 0
        # anyway (overlap strips), read the nearest edge pixel instead
        near.append(
            cv2.convertMaps(
                mx.reshape(h, w).astype(np.float32),
                my.reshape(h, w).astype(np.float32),
                cv2.CV_16SC2,
            )
        )
        if not ok.any():
            raise CalibrationError(
                f"camera {name!r} sees no pixel of the panorama: check its rig_from_cam "
                "and the panorama's rows"
            )
    active = np.asarray((dist > 0).any(axis=1))  # (n, W)
    if require_full_circle and not active.any(axis=0).all():
        gap = np.nonzero(~active.any(axis=0))[0]
        az = np.rad2deg(camera.azimuth_from_u(gap[[0, -1]]))
        raise CalibrationError(
            f"{len(gap)} panorama column(s) (azimuth {az[1]:.0f}°…{az[0]:.0f}°) are seen by "
            "no camera: the rig does not cover 360°; check the rig file or pass "
            "require_full_circle=False"
        )
    cores: list[_CoreRun] = []
    strips: list[_StripRun] = []
    gaps: list[tuple[int, int]] = []
    fixed = [cv2.convertMaps(map_x[k], map_y[k], cv2.CV_16SC2) for k in range(n)]
    for cams, c0, c1 in _column_runs(active):
        if not cams:
            gaps.append((c0, c1))
        elif len(cams) == 1:
            m1, m2 = fixed[cams[0]]
            cores.append(
                _CoreRun(
                    cams[0],
                    c0,
                    c1,
                    np.ascontiguousarray(m1[:, c0:c1]),
                    np.ascontiguousarray(m2[:, c0:c1]),
                )
            )
        else:
            strips.append(
                _StripRun(
                    cams,
                    c0,
                    c1,
                    [np.ascontiguousarray(near[k][0][:, c0:c1]) for k in cams],
                    [np.ascontiguousarray(near[k][1][:, c0:c1]) for k in cams],
                    [np.ascontiguousarray(fixed[k][0][:, c0:c1]) for k in cams],
                    [np.ascontiguousarray(fixed[k][1][:, c0:c1]) for k in cams],
                    [np.ascontiguousarray(dist[k][:, c0:c1] * _WEIGHT_SCALE) for k in cams],
                )
            )
    sizes = {rig[name].resolution_wh for name in names}
    stacked = (
        _stacked_tables(map_x, map_y, dist, cores, strips, sizes.pop()[1], (w, h))
        if strips and len(sizes) == 1 and all(len(st.cams) == 2 for st in strips)
        else None
    )
    yaw = [np.arctan2(rig.rig_from_cam[name][1, 2], rig.rig_from_cam[name][0, 2]) for name in names]
    return StitchTables(map_x, map_y, dist, cores, strips, gaps, stacked, np.asarray(yaw))


def _stacked_tables(
    map_x: np.ndarray,
    map_y: np.ndarray,
    dist: np.ndarray,
    cores: list[_CoreRun],
    strips: list[_StripRun],
    cam_h: int,
    resolution_wh: tuple[int, int],
) -> _StackedTables:
    """The stacked-frame tables (see :class:`_StackedTables`).

    Narrow remaps cost more per pixel than wide ones: with every camera present the whole
    panorama is one remap of the stack, the strips' right cameras a second one, and each
    strip is blended in place.
    """
    w, h = resolution_wh
    zero_row = len(map_x) * cam_h  # two zero rows end the stack: unseen pixels
    main_x = np.zeros((h, w), np.float32)
    main_y = np.full((h, w), zero_row, np.float32)
    # core columns read their camera, or the zero rows where it sees nothing
    # (cv2.remap's border path is ~10x slower)
    for core in cores:
        k, sl = core.cam, np.s_[:, core.c0 : core.c1]
        inside = map_x[k][sl] > _INVALID_COORD / 2
        main_x[sl] = np.where(inside, map_x[k][sl], 0.0)
        main_y[sl] = np.where(inside, map_y[k][sl] + k * cam_h, zero_row)
    right_x: list[np.ndarray] = []
    right_y: list[np.ndarray] = []
    weights: list[tuple[np.ndarray, np.ndarray]] = []
    for st in strips:
        sl = np.s_[:, st.c0 : st.c1]
        xy = []
        for k in st.cams[:2]:
            inside = map_x[k][sl] > _INVALID_COORD / 2
            # invalid pixels (weight 0) read a pixel of their own camera: no border path,
            # no bleeding into the neighbouring frame of the stack
            xy.append(
                (
                    np.where(inside, map_x[k][sl], 0.0),
                    np.where(inside, map_y[k][sl], 0.0) + k * cam_h,
                )
            )
        (main_x[sl], main_y[sl]), (x_right, y_right) = xy  # left camera into the main maps
        right_x.append(x_right)
        right_y.append(y_right)
        left, right = st.cams[:2]
        weights.append(
            (
                np.ascontiguousarray(dist[left][sl] * _WEIGHT_SCALE),
                np.ascontiguousarray(dist[right][sl] * _WEIGHT_SCALE),
            )
        )
    rx = np.ascontiguousarray(np.concatenate(right_x, axis=1), np.float32)
    ry = np.ascontiguousarray(np.concatenate(right_y, axis=1), np.float32)
    offsets = np.cumsum([0] + [st.c1 - st.c0 for st in strips])
    return _StackedTables(
        (main_x, main_y),
        (rx, ry),
        weights,
        offsets,
        zero_row + 2,
        {},
    )


def masks_for(dist: np.ndarray, present: frozenset[int]) -> tuple[np.ndarray, np.ndarray]:
    """Validity mask (H, W) bool and source camera (H, W) int8 (−1 = none) for present cameras.

    The present cameras are indices into ``dist``; both arrays are read-only.
    """
    h, w = dist.shape[1:]
    if present:
        idx = np.array(sorted(present))
        d = dist[idx]
        best = np.argmax(d, axis=0)
        mask = d.max(axis=0) > 0
        source = np.where(mask, idx[best], -1).astype(np.int8)
    else:
        mask = np.zeros((h, w), bool)
        source = np.full((h, w), -1, np.int8)
    mask.flags.writeable = False
    source.flags.writeable = False
    return mask, source
