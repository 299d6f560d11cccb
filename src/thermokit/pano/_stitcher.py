"""Precomputed-table 360° stitching: panorama pixel → cylinder point → camera pixel.

Geometry
--------
A panorama pixel ``(u, v)`` is the azimuth ``θ(u)`` and height ``h = (cy − v) / f`` of the
:class:`~thermokit.camera.CylindricalCamera`. With a finite ``projection_radius_m`` R the pixel
is the *point* ``P = R·(cos θ, sin θ, h)`` of the rig frame (a cylinder of radius R about the
rig's z axis), seen by each camera from its own centre: objects at horizontal distance R from
the rig axis are stitched without parallax although the cameras sit off the axis. With
``projection_radius_m=None`` the pixel is the *direction* ``(cos θ, sin θ, h)`` (a cylinder at
infinity). The viewing ray of a pixel (:meth:`Stitcher.rays`) starts at the centre of the
camera it was taken from and passes through ``P``.

Composition
-----------
Every column of the panorama is either the *core* of one camera (only it has blend weight in
that column) or part of an *overlap strip* of several cameras. The tables are built once
(:mod:`._tables`); :meth:`Stitcher.compose` remaps and blends through them (:mod:`._compose`):
with every camera present, two remaps of the stacked frames and one blend; otherwise per run,
renormalised over the cameras present — a missing camera leaves its sector zero and invalid in
the mask but never raises. Blend weights are the distance of the source pixel to its image
border (OpenCV's feather rule).
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit._check import check_points, check_positive
from thermokit._errors import InvalidInputError
from thermokit.camera import CylindricalCamera, Rig
from thermokit.pano._compose import FrameInput, compose_runs, compose_stacked, images_from_frames
from thermokit.pano._panorama import (
    DEFAULT_PROJECTION_RADIUS_M,
    Panorama,
    _check_rig,
    _cylinder_points,
    _pinhole,
    _radius,
    panorama_camera_for_rig,
)
from thermokit.pano._radii import (
    _SAME_INVERSE,
    MIN_RADIUS_M,
    RadiusTables,
    check_radius_profile,
)
from thermokit.pano._tables import build_tables, masks_for

_INTERPOLATION = {"linear": cv2.INTER_LINEAR}  # the fixed-point maps are bilinear tables


class Stitcher:
    """Compose rig frame sets into cylindrical panoramas with precomputed tables.

    Parameters
    ----------
    rig : Rig
        The 360° rig; its insertion order is the camera index of ``source_camera``.
    panorama : CylindricalCamera, optional
        The output panorama (default :func:`panorama_camera_for_rig` of the rig).
    projection_radius_m : float or None
        Radius of the projection cylinder about the rig's z axis, metres: objects at this
        horizontal distance are stitched without parallax. None = infinity.
    feather_px : float, optional
        Cap of the feather ramp in source pixels (default: ramp across the whole overlap).
    interpolation : ``"linear"`` (bilinear; the only one the tables encode)
    min_radius_m : float
        Smallest projection radius a per-column profile (``compose(...,
        radius_by_column=...)``) may ask for, metres (default 0.5; must exceed twice the
        cameras' distance from the rig axis).
    width_px, require_full_circle :
        Passed to :func:`panorama_camera_for_rig` when ``panorama`` is None.

    Raises
    ------
    CalibrationError
        The rig does not cover 360° (``require_full_circle``) or a camera sees nothing of the
        panorama.

    Notes
    -----
    One stitcher per thread: :meth:`compose` reuses internal scratch buffers (the returned
    panorama image is always a new array).

    Examples
    --------
    The simulator's four-camera PanoTherm rig, one camera missing:

    >>> import numpy as np
    >>> from thermokit.pano import Stitcher
    >>> from thermokit.sim import panotherm_rig
    >>> stitcher = Stitcher(panotherm_rig())
    >>> stitcher.camera.resolution_wh
    (776, 188)
    >>> frames = {name: np.full((240, 320), 20.0, np.float32) for name in stitcher.names}
    >>> frames["cam2"] = None
    >>> pano = stitcher(frames)  # a stage: __call__ is compose
    >>> pano.image.shape, pano.image.dtype.name
    ((188, 776), 'float32')
    >>> bool(pano.valid_mask.all()), round(float(pano.image[pano.valid_mask].max()), 3)
    (False, 20.0)
    """

    def __init__(
        self,
        rig: Rig,
        panorama: CylindricalCamera | None = None,
        *,
        projection_radius_m: float | None = DEFAULT_PROJECTION_RADIUS_M,
        feather_px: float | None = None,
        interpolation: str = "linear",
        min_radius_m: float = MIN_RADIUS_M,
        width_px: int | None = None,
        require_full_circle: bool = True,
    ) -> None:
        _check_rig(rig)
        if interpolation not in _INTERPOLATION:
            raise InvalidInputError(
                f"interpolation must be one of {sorted(_INTERPOLATION)}, got {interpolation!r}"
            )
        self.rig = rig
        self.projection_radius_m = _radius(projection_radius_m)
        if panorama is None:
            panorama = panorama_camera_for_rig(
                rig,
                width_px=width_px,
                projection_radius_m=self.projection_radius_m,
                require_full_circle=require_full_circle,
            )
        elif not isinstance(panorama, CylindricalCamera):
            raise InvalidInputError(
                f"panorama must be a CylindricalCamera, got {type(panorama).__name__}"
            )
        self.camera = panorama
        self.names: tuple[str, ...] = tuple(rig.names)
        self._interp = _INTERPOLATION[interpolation]
        cap = None if feather_px is None else check_positive(feather_px, "feather_px")
        tables = build_tables(
            rig, self.names, panorama, self.projection_radius_m, cap, require_full_circle
        )
        self._tables = tables
        self._map_x, self._map_y, self._dist = tables.map_x, tables.map_y, tables.dist
        self._cores, self._strips, self._gaps = tables.cores, tables.strips, tables.gaps
        self._wide, self._yaw_rad = tables.stacked, tables.yaw_rad
        self._mask_cache: dict[frozenset[int], tuple[np.ndarray, np.ndarray]] = {}
        self._buffers: dict[tuple[int, np.dtype], list[np.ndarray]] = {}
        mask, source = self._masks(frozenset(range(len(self.names))))
        self.valid_mask: np.ndarray = mask
        self.source_camera: np.ndarray = source
        self.min_radius_m = check_positive(min_radius_m, "min_radius_m")
        offset = float(np.hypot(*self._camera_centres()[:, :2].T).max())
        if self.min_radius_m <= 2 * offset:
            raise InvalidInputError(
                f"min_radius_m must exceed twice the cameras' distance from the rig axis "
                f"({2 * offset:.3f} m), got {min_radius_m}"
            )
        self._radii = RadiusTables(rig, self.names, panorama, cap, self.min_radius_m)
        self._inverse_radius = (
            0.0 if self.projection_radius_m is None else 1.0 / self.projection_radius_m
        )

    # -- tables ------------------------------------------------------------------------
    def _masks(self, present: frozenset[int]) -> tuple[np.ndarray, np.ndarray]:
        """Validity mask and source map for a set of present cameras (cached, read-only)."""
        cached = self._mask_cache.get(present)
        if cached is not None:
            return cached
        mask, source = masks_for(self._dist, present)
        self._mask_cache[present] = (mask, source)
        return mask, source

    def _strip_buffers(self, s: int, dtype: np.dtype) -> list[np.ndarray]:
        key = (s, dtype)
        bufs = self._buffers.get(key)
        if bufs is None:
            strip = self._strips[s]
            bufs = [np.empty((self.camera.height, strip.c1 - strip.c0), dtype) for _ in strip.cams]
            self._buffers[key] = bufs
        return bufs

    # -- public tables -------------------------------------------------------------------
    def maps(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Backward maps of one camera over the whole panorama.

        Returns
        -------
        map_x, map_y : (H, W) float32 source pixel coordinates (clamped into the image;
            −10000 where the camera does not see the panorama pixel)
        valid : (H, W) bool
        """
        k = self._index(name)
        return self._map_x[k].copy(), self._map_y[k].copy(), self._dist[k] > 0

    def weights(self, name: str) -> np.ndarray:
        """Normalised blend weight of one camera (all cameras present): (H, W) float32 in [0, 1]."""
        k = self._index(name)
        total = self._dist.sum(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(total > 0, self._dist[k] / total, 0.0).astype(np.float32)

    def overlap_columns(self) -> list[tuple[int, int]]:
        """Panorama column ranges ``(first, end)`` seen by several cameras (overlap strips)."""
        return [(st.c0, st.c1) for st in self._strips]

    def _index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise InvalidInputError(
                f"camera {name!r} is not in the rig (cameras: {', '.join(self.names)})"
            ) from None

    def _images(self, frames: FrameInput) -> tuple[list[np.ndarray | None], int, float]:
        """Validated per-camera images in rig order (None = missing), index, time."""
        return images_from_frames(self.rig, self.names, frames)

    # -- composition ---------------------------------------------------------------------
    def compose(
        self,
        frames: FrameInput,
        *,
        out: np.ndarray | None = None,
        radius_by_column: object = None,
    ) -> Panorama:
        """Stitch one frame set.

        Parameters
        ----------
        frames : FrameSet, or dict camera id → ThermalFrame / (h, w) array / None
            Arrays are uint8 (AGC), uint16 (counts) or float32 (°C), all the same dtype;
            ThermalFrames give °C when they are °C or carry a radiometry, else raw counts.
            A camera that is None or absent is missing: its sector is 0 and invalid.
        out : (H, W) array of the frames' dtype, optional
            Written in place and used as the panorama's ``image`` (no allocation per call);
            default: a new array each call. Reusing one ``out`` overwrites the previous
            panorama's image — keep two and alternate when the previous one is still used.
        radius_by_column : (W,) float radii, metres, optional
            Projection radius per panorama column (``np.inf`` = infinity), e.g. from
            :class:`SeamRadiusProfile`: columns whose radius differs from
            ``projection_radius_m`` are re-stitched at their own radius (tables at a grid of
            radii, interpolated per column), so a person at that distance is not doubled or
            cut at a seam; the other columns take the fast path. ``valid_mask`` and
            ``source_camera`` stay those of ``projection_radius_m``; use
            ``rays(uv, radius_by_column=...)`` for the viewing rays of such a panorama.

        Returns
        -------
        Panorama with ``image`` (H, W) of the frames' dtype (float32 when no camera is
        present), ``valid_mask`` and ``source_camera`` (read-only arrays shared between
        panoramas with the same cameras present).

        Raises
        ------
        InvalidInputError
            A frame of the wrong size or dtype, mixed dtypes, a camera not in the rig, an
            ``out`` of the wrong shape / dtype, or a ``radius_by_column`` of the wrong
            length, NaN, ≤ 0 or below ``min_radius_m``.
        """
        inverse = None
        if radius_by_column is not None:
            inverse = check_radius_profile(radius_by_column, self.camera.width, self.min_radius_m)
        images, index, timestamp_s = self._images(frames)
        present = frozenset(k for k, img in enumerate(images) if img is not None)
        dtype = next((img.dtype for img in images if img is not None), np.dtype(np.float32))
        mask, source = self._masks(present)
        shape_hw = (self.camera.height, self.camera.width)
        if out is None:
            out = np.empty(shape_hw, dtype)
        else:
            _check_out(out, shape_hw, dtype)
        if (
            self._wide is not None
            and dtype in (np.uint8, np.float32)
            and len(present) == len(images)
        ):
            complete: list[np.ndarray] = [img for img in images if img is not None]
            compose_stacked(self._wide, self._strips, complete, dtype, self._interp, out)
        else:
            compose_runs(self._tables, images, dtype, out, self._interp, self._strip_buffers)
        if inverse is not None and present:
            columns = np.nonzero(np.abs(inverse - self._inverse_radius) > _SAME_INVERSE)[0]
            if len(columns):
                valid, src = self._radii.recompose(images, out, inverse, columns)
                mask, source = mask.copy(), source.copy()
                mask[:, columns] = valid
                source[:, columns] = src
                mask.flags.writeable = False
                source.flags.writeable = False
        return Panorama(out, mask, self.camera, source, self.names, index, timestamp_s)

    __call__ = compose

    # -- geometry ------------------------------------------------------------------------
    def _camera_centres(self) -> np.ndarray:
        return np.stack([self.rig.rig_from_cam[n][:3, 3] for n in self.names])

    def rays(
        self, uv: object, radius_by_column: object = None, source_camera: object = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Viewing rays of panorama pixels, as the stitch formed them.

        Parameters
        ----------
        uv : (N, 2) float64 panorama pixels (column, row); any column (cyclic), any row.
        radius_by_column : (W,) radii, metres, optional — the profile the panorama was
            composed with (:meth:`compose`); default ``projection_radius_m`` everywhere.
        source_camera : (H, W) int8, optional — the panorama's ``source_camera`` (pass it
            with a profile: which camera a pixel came from can change with the radius);
            default the stitcher's (all cameras present, ``projection_radius_m``).

        Returns
        -------
        origins_rig : (N, 3) float64, metres, rig frame — the centre of the source camera
            (the rig origin where the radius is infinite)
        directions_rig : (N, 3) float64 unit vectors, rig frame
        seen : (N,) bool, the pixel lies inside the panorama and a camera saw it. Outside
            ``seen`` the ray uses the camera whose optical axis is nearest in azimuth.
        """
        pix = check_points(uv, "uv", 2)
        n = len(pix)
        w, h = self.camera.resolution_wh
        col = np.mod(np.rint(pix[:, 0]).astype(np.int64), w)
        row = np.rint(pix[:, 1]).astype(np.int64)
        inside = (pix[:, 1] >= -0.5) & (pix[:, 1] <= h - 0.5)
        src = np.full(n, -1, np.int64)
        source = self.source_camera
        if source_camera is not None:
            source = np.asarray(source_camera)
            if source.shape != (h, w) or source.dtype != np.int8:
                raise InvalidInputError(
                    f"source_camera must be the ({h}, {w}) int8 source_camera of a panorama "
                    f"of this stitcher, got {source.shape} {source.dtype}"
                )
        src[inside] = source[np.clip(row[inside], 0, h - 1), col[inside]]
        seen = src >= 0
        if radius_by_column is None:
            inverse = np.full(n, self._inverse_radius)
        else:
            inverse = check_radius_profile(radius_by_column, w, self.min_radius_m)[col]
        dirs = _cylinder_points(self.camera, pix, None)
        origins = np.zeros((n, 3))
        finite = inverse > 0
        if finite.any():
            azimuth = self.camera.azimuth_from_u(pix[:, 0])
            nearest = np.argmax(np.cos(azimuth[:, None] - self._yaw_rad[None, :]), axis=1)
            src = np.where(seen, src, nearest)
            origins[finite] = self._camera_centres()[src[finite]]
            dirs[finite] = dirs[finite] / inverse[finite, None] - origins[finite]
        dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        return origins, dirs, seen & inside

    def panorama_from_camera(self, name: str, uv_cam: object) -> tuple[np.ndarray, np.ndarray]:
        """Where camera pixels land in the panorama (the stitch's forward map).

        Parameters
        ----------
        name : camera id.
        uv_cam : (N, 2) float64 pixels of that camera.

        Returns
        -------
        uv : (N, 2) float64 panorama pixels, column in [0, W); NaN where invalid
        valid : (N,) bool — the pixel unprojects and meets the projection cylinder
        """
        k = self._index(name)
        pix = check_points(uv_cam, "uv_cam", 2)
        rays_cam, ok = self.rig[name].unproject(pix, return_valid=True)
        rig_from_cam = self.rig.rig_from_cam[name]
        d = np.where(ok[:, None], rays_cam, 0.0) @ rig_from_cam[:3, :3].T
        if self.projection_radius_m is None:
            pts = d
        else:
            c = self._camera_centres()[k]
            a = d[:, 0] ** 2 + d[:, 1] ** 2
            b = 2 * (c[0] * d[:, 0] + c[1] * d[:, 1])
            cc = c[0] ** 2 + c[1] ** 2 - self.projection_radius_m**2
            disc = b * b - 4 * a * cc
            ok &= (a > 1e-12) & (disc >= 0) & (cc < 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (-b + np.sqrt(np.maximum(disc, 0.0))) / (2 * np.where(a > 0, a, 1.0))
            pts = c + s[:, None] * d
        pts = np.where(ok[:, None], pts, 1.0)
        uv, ok2 = self.camera.project(pts, return_valid=True)
        ok &= ok2
        uv[~ok] = np.nan
        return uv, ok

    def project(self, points_rig: object) -> tuple[np.ndarray, np.ndarray]:
        """3D points → panorama pixels through the camera whose blend weight dominates there.

        Parameters
        ----------
        points_rig : (N, 3) float64, metres, rig frame.

        Returns
        -------
        uv : (N, 2) float64 panorama pixels, column in [0, W); NaN where no camera sees it
        valid : (N,) bool — some camera sees the point and it lands in a valid panorama pixel
        """
        pts = check_points(points_rig, "points_rig", 3)
        n = len(pts)
        w, h = self.camera.resolution_wh
        best_uv = np.full((n, 2), np.nan)
        best_w = np.zeros(n)
        for k, name in enumerate(self.names):
            cam_from_rig = self.rig.cam_from_rig(name)
            p_cam = pts @ cam_from_rig[:3, :3].T + cam_from_rig[:3, 3]
            cam = _pinhole(self.rig, name)
            uv_c, ok = cam.project(p_cam, return_valid=True)
            ok &= cam.in_image(np.nan_to_num(uv_c, nan=-1e9))
            if not ok.any():
                continue
            uv_p = np.full((n, 2), np.nan)
            uv_p[ok], ok_p = self.panorama_from_camera(name, uv_c[ok])
            ok[ok] = ok_p
            row = np.rint(np.nan_to_num(uv_p[:, 1], nan=-1)).astype(np.int64)
            col = np.mod(np.rint(np.nan_to_num(uv_p[:, 0], nan=0)).astype(np.int64), w)
            ok &= (row >= 0) & (row < h)
            wk = np.zeros(n)
            wk[ok] = self._dist[k][row[ok], col[ok]]
            better = ok & (wk > best_w)
            best_uv[better] = uv_p[better]
            best_w[better] = wk[better]
        valid = best_w > 0
        return best_uv, valid

    def __repr__(self) -> str:
        w, h = self.camera.resolution_wh
        r = "inf" if self.projection_radius_m is None else f"{self.projection_radius_m:g} m"
        return (
            f"Stitcher({len(self.names)} cameras → {w}×{h}, radius {r}, "
            f"{len(self._cores)} core runs, {len(self._strips)} overlap strips)"
        )


def _check_out(out: object, shape_hw: tuple[int, int], dtype: np.dtype) -> None:
    if (
        not isinstance(out, np.ndarray)
        or out.shape != shape_hw
        or out.dtype != dtype
        or not out.flags.c_contiguous
        or not out.flags.writeable
    ):
        raise InvalidInputError(
            f"out must be a writeable C-contiguous {shape_hw} {np.dtype(dtype).name} array "
            f"(the panorama's (H, W) and the frames' dtype), got "
            f"{getattr(out, 'shape', type(out).__name__)} {getattr(out, 'dtype', '')}: "
            "allocate it with np.empty(stitcher.camera.resolution_wh[::-1], frames' dtype) "
            "or pass out=None"
        )
