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
that column) or part of an *overlap strip* of several cameras; all tables are fixed-point maps
(``cv2.convertMaps(..., cv2.CV_16SC2)``). With every camera present (uint8 or float32 frames
of one size) the frames are stacked (one copy, plus two zero rows that unseen pixels read, so
``cv2.remap`` never takes its slow border path) and the panorama is two remaps — the whole
image (cores, and each strip's left camera) and the strips' right cameras in one wide table —
and one ``cv2.blendLinear`` of the strips. Otherwise (a camera missing, uint16 counts) each
core run is remapped straight into its columns and each strip per camera into a small buffer
before blending, renormalised over the cameras present: a missing camera leaves its sector zero
and invalid in the mask but never raises. Blend weights are the distance of the source pixel
to its image border (OpenCV's feather rule).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from thermokit._check import check_points, check_positive
from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.camera import CylindricalCamera, Rig
from thermokit.pano._panorama import (
    DEFAULT_PROJECTION_RADIUS_M,
    Panorama,
    _check_rig,
    _cylinder_points,
    _pinhole,
    _radius,
    _source_pixels,
    panorama_camera_for_rig,
)
from thermokit.thermal import FrameSet, ThermalFrame

_INVALID_COORD = -10_000.0  # far outside every source image: BORDER_CONSTANT yields 0
_WEIGHT_SCALE = 1000.0  # blendLinear adds 1e-5 to the weight sum; keep that relative bias tiny
_INTERPOLATION = {"linear": cv2.INTER_LINEAR}  # the fixed-point maps are bilinear tables

FrameInput = FrameSet | Mapping[str, ThermalFrame | np.ndarray | None]


# ----------------------------------------------------------------------------- tables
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
    interpolation : ``"linear"`` (bilinear; the only one the fixed-point tables encode)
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
    """

    def __init__(
        self,
        rig: Rig,
        panorama: CylindricalCamera | None = None,
        *,
        projection_radius_m: float | None = DEFAULT_PROJECTION_RADIUS_M,
        feather_px: float | None = None,
        interpolation: str = "linear",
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
        self._build_tables(cap, require_full_circle)
        self._mask_cache: dict[frozenset[int], tuple[np.ndarray, np.ndarray]] = {}
        self._buffers: dict[tuple[int, np.dtype], list[np.ndarray]] = {}
        mask, source = self._masks(frozenset(range(len(self.names))))
        self.valid_mask: np.ndarray = mask
        self.source_camera: np.ndarray = source

    # -- construction --------------------------------------------------------------------
    def _build_tables(self, cap: float | None, require_full_circle: bool) -> None:
        w, h = self.camera.resolution_wh
        pts = _cylinder_points(self.camera, self.camera.pixel_grid(), self.projection_radius_m)
        n = len(self.names)
        self._map_x = np.empty((n, h, w), np.float32)
        self._map_y = np.empty((n, h, w), np.float32)
        self._dist = np.zeros((n, h, w), np.float32)
        near = []
        for k, name in enumerate(self.names):
            cam = self.rig[name]
            uv, ok = _source_pixels(self.rig, name, pts, self.projection_radius_m)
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
            self._map_x[k] = np.where(ok, mx, _INVALID_COORD).reshape(h, w)
            self._map_y[k] = np.where(ok, my, _INVALID_COORD).reshape(h, w)
            self._dist[k] = np.where(ok, d, 0.0).reshape(h, w)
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
        active = np.asarray((self._dist > 0).any(axis=1))  # (n, W)
        if require_full_circle and not active.any(axis=0).all():
            gap = np.nonzero(~active.any(axis=0))[0]
            az = np.rad2deg(self.camera.azimuth_from_u(gap[[0, -1]]))
            raise CalibrationError(
                f"{len(gap)} panorama column(s) (azimuth {az[1]:.0f}°…{az[0]:.0f}°) are seen by "
                "no camera: the rig does not cover 360°; check the rig file or pass "
                "require_full_circle=False"
            )
        self._cores: list[_CoreRun] = []
        self._strips: list[_StripRun] = []
        self._gaps: list[tuple[int, int]] = []
        fixed = [cv2.convertMaps(self._map_x[k], self._map_y[k], cv2.CV_16SC2) for k in range(n)]
        for cams, c0, c1 in _column_runs(active):
            if not cams:
                self._gaps.append((c0, c1))
            elif len(cams) == 1:
                m1, m2 = fixed[cams[0]]
                self._cores.append(
                    _CoreRun(
                        cams[0],
                        c0,
                        c1,
                        np.ascontiguousarray(m1[:, c0:c1]),
                        np.ascontiguousarray(m2[:, c0:c1]),
                    )
                )
            else:
                self._strips.append(
                    _StripRun(
                        cams,
                        c0,
                        c1,
                        [np.ascontiguousarray(near[k][0][:, c0:c1]) for k in cams],
                        [np.ascontiguousarray(near[k][1][:, c0:c1]) for k in cams],
                        [np.ascontiguousarray(fixed[k][0][:, c0:c1]) for k in cams],
                        [np.ascontiguousarray(fixed[k][1][:, c0:c1]) for k in cams],
                        [
                            np.ascontiguousarray(self._dist[k][:, c0:c1] * _WEIGHT_SCALE)
                            for k in cams
                        ],
                    )
                )
        self._wide = self._build_wide_strips()
        yaw = []
        for name in self.names:
            axis = self.rig.rig_from_cam[name][:3, 2]
            yaw.append(np.arctan2(axis[1], axis[0]))
        self._yaw_rad = np.asarray(yaw)

    def _build_wide_strips(self) -> dict[str, Any] | None:
        """All two-camera strips as one wide remap per side over the stacked frames.

        Narrow remaps cost more per pixel than wide ones; with every camera present, the
        frames are stacked vertically (one copy) and the left / right camera of every strip
        is remapped in a single call each, then blended in one ``cv2.blendLinear``.
        """
        sizes = {self.rig[n].resolution_wh for n in self.names}
        if not self._strips or len(sizes) != 1 or any(len(st.cams) != 2 for st in self._strips):
            return None
        _, cam_h = sizes.pop()
        sides = []
        for side in (0, 1):
            mx, my, wt = [], [], []
            for st in self._strips:
                k = st.cams[side]
                x = self._map_x[k][:, st.c0 : st.c1]
                y = self._map_y[k][:, st.c0 : st.c1]
                inside = x > _INVALID_COORD / 2
                # invalid pixels (weight 0) read a pixel of their own camera: no border path,
                # no bleeding into the neighbouring frame of the stack
                mx.append(np.where(inside, x, 0.0))
                my.append(np.where(inside, y, 0.0) + k * cam_h)
                wt.append(self._dist[k][:, st.c0 : st.c1] * _WEIGHT_SCALE)
            map1, map2 = cv2.convertMaps(
                np.concatenate(mx, axis=1).astype(np.float32),
                np.concatenate(my, axis=1).astype(np.float32),
                cv2.CV_16SC2,
            )
            sides.append((map1, map2, np.ascontiguousarray(np.concatenate(wt, axis=1))))
        offsets = np.cumsum([0] + [st.c1 - st.c0 for st in self._strips])
        # the whole panorama from the stacked frames in one call: core columns from their
        # camera (0 where it sees nothing), strip columns from the strip's left camera
        h, w = self.camera.height, self.camera.width
        full_x = np.full((h, w), _INVALID_COORD, np.float32)
        full_y = np.full((h, w), _INVALID_COORD, np.float32)
        zero_row = len(self.names) * cam_h  # two zero rows end the stack: unseen pixels
        for core in self._cores:  # read them (cv2.remap's border path is ~10× slower)
            k, sl = core.cam, np.s_[:, core.c0 : core.c1]
            inside = self._map_x[k][sl] > _INVALID_COORD / 2
            full_x[sl] = np.where(inside, self._map_x[k][sl], 0.0)
            full_y[sl] = np.where(inside, self._map_y[k][sl] + k * cam_h, zero_row)
        left_x, left_y = cv2.convertMaps(sides[0][0], sides[0][1], cv2.CV_32FC1)
        for i, st in enumerate(self._strips):
            full_x[:, st.c0 : st.c1] = left_x[:, offsets[i] : offsets[i + 1]]
            full_y[:, st.c0 : st.c1] = left_y[:, offsets[i] : offsets[i + 1]]
        full = cv2.convertMaps(full_x, full_y, cv2.CV_16SC2)
        return {"sides": sides, "offsets": offsets, "full": full, "buffers": {}}

    def _masks(self, present: frozenset[int]) -> tuple[np.ndarray, np.ndarray]:
        """Validity mask and source map for a set of present cameras (cached, read-only)."""
        cached = self._mask_cache.get(present)
        if cached is not None:
            return cached
        h, w = self.camera.height, self.camera.width
        if present:
            idx = np.array(sorted(present))
            dist = self._dist[idx]
            best = np.argmax(dist, axis=0)
            mask = dist.max(axis=0) > 0
            source = np.where(mask, idx[best], -1).astype(np.int8)
        else:
            mask = np.zeros((h, w), bool)
            source = np.full((h, w), -1, np.int8)
        mask.flags.writeable = False
        source.flags.writeable = False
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

    def _index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise InvalidInputError(
                f"camera {name!r} is not in the rig (cameras: {', '.join(self.names)})"
            ) from None

    # -- frames --------------------------------------------------------------------------
    def _images(self, frames: FrameInput) -> tuple[list[np.ndarray | None], int, float]:
        """Validated per-camera images in rig order (None = missing)."""
        index, timestamp_s = 0, 0.0
        if isinstance(frames, FrameSet):
            index, timestamp_s = frames.index, frames.timestamp_s
            frames = frames.frames
        if not isinstance(frames, Mapping):
            raise InvalidInputError(
                "frames must be a FrameSet or a dict {camera_id: ThermalFrame | array | None}, "
                f"got {type(frames).__name__}"
            )
        unknown = [k for k in frames if k not in self.names]
        if unknown:
            raise InvalidInputError(
                f"frames for camera(s) {unknown} that are not in the rig "
                f"({', '.join(self.names)}): is this frame set from another rig?"
            )
        images: list[np.ndarray | None] = []
        dtype = None
        for name in self.names:
            item = frames.get(name)
            if item is None:
                images.append(None)
                continue
            if isinstance(item, ThermalFrame):
                img = (
                    item.celsius() if item.is_celsius or item.radiometry is not None else item.image
                )
            elif isinstance(item, np.ndarray):
                img = item
            else:
                raise InvalidInputError(
                    f"frame of camera {name!r} must be a ThermalFrame, an array or None, "
                    f"got {type(item).__name__}"
                )
            cam = self.rig[name]
            if img.shape != (cam.height, cam.width):
                raise InvalidInputError(
                    f"frame of camera {name!r} has shape {img.shape}, the rig camera is "
                    f"(H, W) = ({cam.height}, {cam.width}): check the rig file matches the "
                    "recording (resolution / camera order)"
                )
            if img.dtype == np.float64:
                img = img.astype(np.float32)
            if img.dtype not in (np.uint8, np.uint16, np.float32):
                raise InvalidInputError(
                    f"frame of camera {name!r} is {img.dtype}: use uint8 (AGC), uint16 "
                    "(counts) or float32 (°C)"
                )
            if dtype is not None and img.dtype != dtype:
                raise InvalidInputError(
                    f"frames mix dtypes ({dtype} and {img.dtype} for {name!r}): convert all "
                    "cameras to the same representation (°C or the same AGC) first"
                )
            dtype = img.dtype
            images.append(img)
        return images, index, timestamp_s

    # -- composition ---------------------------------------------------------------------
    def compose(self, frames: FrameInput) -> Panorama:
        """Stitch one frame set.

        Parameters
        ----------
        frames : FrameSet, or dict camera id → ThermalFrame / (h, w) array / None
            Arrays are uint8 (AGC), uint16 (counts) or float32 (°C), all the same dtype;
            ThermalFrames give °C when they are °C or carry a radiometry, else raw counts.
            A camera that is None or absent is missing: its sector is 0 and invalid.

        Returns
        -------
        Panorama with ``image`` (H, W) of the frames' dtype (float32 when no camera is
        present), ``valid_mask`` and ``source_camera`` (read-only arrays shared between
        panoramas with the same cameras present).

        Raises
        ------
        InvalidInputError
            A frame of the wrong size or dtype, mixed dtypes, or a camera not in the rig.
        """
        images, index, timestamp_s = self._images(frames)
        present = frozenset(k for k, img in enumerate(images) if img is not None)
        dtype = next((img.dtype for img in images if img is not None), np.dtype(np.float32))
        blendable = dtype in (np.uint8, np.float32)
        complete = [img for img in images if img is not None]
        if self._wide is not None and blendable and len(complete) == len(images):
            mask, source = self._masks(present)
            out = self._compose_stacked(self._wide, complete, dtype)
            return Panorama(out, mask, self.camera, source, self.names, index, timestamp_s)
        h, w = self.camera.height, self.camera.width
        out = np.empty((h, w), dtype)
        interp, border = self._interp, cv2.BORDER_CONSTANT
        for run in self._cores:
            img = images[run.cam]
            view = out[:, run.c0 : run.c1]
            if img is None:
                view.fill(0)
            else:
                cv2.remap(img, run.map1, run.map2, interp, dst=view, borderMode=border)
        for c0, c1 in self._gaps:
            out[:, c0:c1] = 0
        for s, strip in enumerate(self._strips):
            view = out[:, strip.c0 : strip.c1]
            # strip slot j -> frame of its camera, for the cameras present
            frame_of = {
                j: frame for j, k in enumerate(strip.cams) if (frame := images[k]) is not None
            }
            here = list(frame_of)
            if not here:
                view.fill(0)
            elif len(here) == 1:
                j = here[0]
                cv2.remap(
                    frame_of[j], strip.far1[j], strip.far2[j], interp, dst=view, borderMode=border
                )
            else:
                bufs = self._strip_buffers(s, dtype)
                for j in here:
                    cv2.remap(
                        frame_of[j],
                        strip.map1[j],
                        strip.map2[j],
                        interp,
                        dst=bufs[j],
                        borderMode=border,
                    )
                if len(here) == 2 and blendable:
                    a, b = here
                    cv2.blendLinear(bufs[a], bufs[b], strip.weight[a], strip.weight[b], dst=view)
                else:
                    acc = np.zeros(view.shape, np.float64)
                    total = np.zeros(view.shape, np.float64)
                    for j in here:
                        acc += bufs[j] * strip.weight[j].astype(np.float64)
                        total += strip.weight[j]
                    with np.errstate(divide="ignore", invalid="ignore"):
                        val = np.where(total > 0, acc / total, 0.0)
                    if dtype.kind in "ui":
                        val = np.clip(np.rint(val), 0, np.iinfo(dtype).max)
                    view[...] = val.astype(dtype)
        mask, source = self._masks(present)
        return Panorama(out, mask, self.camera, source, self.names, index, timestamp_s)

    __call__ = compose

    def _compose_stacked(
        self, wide: dict[str, Any], images: list[np.ndarray], dtype: np.dtype
    ) -> np.ndarray:
        """All cameras present: 2 remaps of the stacked frames + 1 blend of the strips.

        ``wide`` is ``self._wide`` (not None: every strip has two cameras).
        """
        bufs = wide["buffers"].get(dtype)
        if bufs is None:
            shape = wide["sides"][0][0].shape[:2]
            bufs = [np.empty(shape, dtype) for _ in range(3)]
            bufs.append(np.zeros((2, images[0].shape[1]), dtype))
            wide["buffers"][dtype] = bufs
        stack = np.vstack([*images, bufs[3]])
        full1, full2 = wide["full"]
        out = cv2.remap(stack, full1, full2, self._interp, borderMode=cv2.BORDER_CONSTANT)
        (_, _, lw), (r1, r2, rw) = wide["sides"]
        cv2.remap(stack, r1, r2, self._interp, dst=bufs[1], borderMode=cv2.BORDER_REPLICATE)
        offsets = wide["offsets"]
        for i, strip in enumerate(self._strips):
            bufs[0][:, offsets[i] : offsets[i + 1]] = out[:, strip.c0 : strip.c1]
        cv2.blendLinear(bufs[0], bufs[1], lw, rw, dst=bufs[2])
        for i, strip in enumerate(self._strips):
            out[:, strip.c0 : strip.c1] = bufs[2][:, offsets[i] : offsets[i + 1]]
        return out

    # -- geometry ------------------------------------------------------------------------
    def _camera_centres(self) -> np.ndarray:
        return np.stack([self.rig.rig_from_cam[n][:3, 3] for n in self.names])

    def rays(self, uv: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Viewing rays of panorama pixels, as the stitch formed them.

        Parameters
        ----------
        uv : (N, 2) float64 panorama pixels (column, row); any column (cyclic), any row.

        Returns
        -------
        origins_rig : (N, 3) float64, metres, rig frame — the centre of the source camera
            (the rig origin when ``projection_radius_m`` is None)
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
        src[inside] = self.source_camera[np.clip(row[inside], 0, h - 1), col[inside]]
        seen = src >= 0
        pts = _cylinder_points(self.camera, pix, self.projection_radius_m)
        if self.projection_radius_m is None:
            origins = np.zeros((n, 3))
            dirs = pts
        else:
            azimuth = self.camera.azimuth_from_u(pix[:, 0])
            nearest = np.argmax(np.cos(azimuth[:, None] - self._yaw_rad[None, :]), axis=1)
            src = np.where(seen, src, nearest)
            origins = self._camera_centres()[src]
            dirs = pts - origins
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
