"""Ray-casting renderer: apparent temperature per pixel through the full camera model.

Per camera the viewing rays of every pixel are computed once with the camera's
``unproject`` (distortion included) and cached. Per frame:

1. rays → world frame (one 3 × 3 rotation of the cached rays);
2. each part is culled with its bounding sphere against a coarse grid of block rays (a
   block passes when its ray is within the sphere's angular radius plus the block's angular
   size), and intersected analytically only in the bounding rectangle of the passing
   blocks — a z-buffer keeps the nearest hit;
3. shading: material temperature and emissivity at the hit point, sky where nothing is hit;
4. anti-aliasing: pixels on or next to a silhouette or texture edge (part index or
   temperature differs from a 4-neighbour; the mask is grown by one pixel so that pixels a
   corner only clips are included) are re-rendered with ``supersample²`` sub-pixel rays;
5. optics and pixel: what a pixel records is the scene blurred by a continuous Gaussian
   point-spread function and integrated over the pixel's area. The smooth part (one value
   per pixel) is convolved with that response's exact pixel-to-pixel kernel (Gaussian ⊗
   pixel box ⊗ pixel box, sampled at integer offsets); the sub-pixel rays of edge pixels
   add their difference from the pixel's value, each through the exact response (Gaussian
   ⊗ pixel box) at its own offset. Blurring pixel values with a sampled Gaussian instead
   gives edge profiles of a different shape (a sum of shifted pixel boxes), which moves
   fitted hole corners by a few hundredths of a pixel. Without anti-aliasing
   (``supersample = 1``) the pixel values are point samples and the blur is the Gaussian
   sampled at integer offsets.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import erf

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera
from thermokit.geometry import check_transform
from thermokit.sim._kernels import (
    KIND,
    add_subpixel_response,
    edge_mask,
    group_by_part,
    local_hits,
    pack_params,
    subpixel_rays,
    trace_grid,
    trace_list,
    trace_pixel_rays,
)
from thermokit.sim._objects import PosedPart, Scene

_BLOCK_PX = 8
_EDGE_THRESHOLD_C = 0.5
#: bumped whenever rendered pixel values change for the same scene (written to recordings'
#: metadata; caches of simulated recordings key on it). 2: the continuous PSF ⊗ pixel box.
RENDER_MODEL_VERSION = 2


@dataclass(frozen=True)
class RenderResult:
    """One rendered view.

    Attributes
    ----------
    temperature_c : (H, W) float32, apparent temperature, °C (after anti-aliasing and PSF)
    depth_m : (H, W) float32, distance along the pixel's central ray to the first hit, metres
        (inf = sky)
    part_index : (H, W) int32, index into :attr:`parts` of the first hit (−1 = sky)
    object_index : (H, W) int32, index into ``scene.objects`` (−1 = sky)
    parts : the posed parts rendered
    """

    temperature_c: np.ndarray
    depth_m: np.ndarray
    part_index: np.ndarray
    object_index: np.ndarray
    parts: list[PosedPart]


class _Rays:
    """Structure-of-arrays ray bundle in the camera frame (float32)."""

    def __init__(self, rays: np.ndarray) -> None:
        r = np.ascontiguousarray(rays, dtype=np.float32)
        self.x, self.y, self.z = r[..., 0].copy(), r[..., 1].copy(), r[..., 2].copy()


class Renderer:
    """Renders scenes through one camera model (any pose).

    Parameters
    ----------
    camera : PinholeCamera (any distortion).
    supersample : n ≥ 1; edge pixels get n × n sub-pixel rays (1 = off).
    psf_sigma_px : standard deviation of the continuous Gaussian optical blur, pixels
        (0 = off: pixel values are box-integrated over the pixel only).
    cull : bounding-sphere culling (False = intersect every part with every pixel).
    backend : ``numba`` (compiled loops) or ``numpy`` (vectorised per part; with
        ``cull=False`` the naive baseline of the benchmark).
    reference : True = the renderer as it was before the compiled anti-aliasing (sub-pixel
        rays interpolated and the pixel response scattered in numpy); kept so that the
        benchmark and the tests compare against it in the same run. Same pixel values to
        float rounding.
    """

    def __init__(
        self,
        camera: PinholeCamera,
        *,
        supersample: int = 2,
        psf_sigma_px: float = 0.5,
        cull: bool = True,
        backend: str = "numba",
        reference: bool = False,
    ) -> None:
        if not isinstance(camera, PinholeCamera):
            raise InvalidInputError(f"the renderer needs a PinholeCamera, got {camera!r}")
        if isinstance(supersample, bool) or not isinstance(supersample, int) or supersample < 1:
            raise InvalidInputError(f"supersample must be an int >= 1, got {supersample!r}")
        if psf_sigma_px != 0:
            check_positive(psf_sigma_px, "psf_sigma_px")
        self.camera = camera
        self.supersample = supersample
        self.psf_sigma_px = float(psf_sigma_px)
        self.cull = cull
        if backend not in ("numba", "numpy"):
            raise InvalidInputError(f"backend must be 'numba' or 'numpy', got {backend!r}")
        self.backend = backend
        self.reference = bool(reference) or backend == "numpy"
        w, h = camera.resolution_wh
        rays, valid = camera.unproject(camera.pixel_grid(), return_valid=True)
        if not np.all(valid):
            raise InvalidInputError(
                f"{np.count_nonzero(~valid)} pixels of {camera!r} lie outside its lens model: "
                "the renderer needs every pixel to have a viewing ray"
            )
        self._rays = _Rays(rays.reshape(h, w, 3))
        # coarse block rays and the largest angle between a pixel ray and its block's ray
        bh, bw = -(-h // _BLOCK_PX), -(-w // _BLOCK_PX)
        bu = np.minimum(np.arange(bw) * _BLOCK_PX + (_BLOCK_PX - 1) / 2, w - 1)
        bv = np.minimum(np.arange(bh) * _BLOCK_PX + (_BLOCK_PX - 1) / 2, h - 1)
        buv = np.stack(np.meshgrid(bu, bv), -1).reshape(-1, 2)
        block_rays = camera.unproject(buv).reshape(bh, bw, 3)
        rows, cols = np.arange(h) // _BLOCK_PX, np.arange(w) // _BLOCK_PX
        own = block_rays[rows[:, None], cols[None, :]]
        grid = rays.reshape(h, w, 3)
        cos_dev = np.clip(np.sum(own * grid, -1), -1, 1)
        cos_step = min(
            np.sum(grid[1:] * grid[:-1], -1).min(), np.sum(grid[:, 1:] * grid[:, :-1], -1).min()
        )
        step = float(np.arccos(np.clip(cos_step, -1, 1)))
        self._block_rays = block_rays
        self._block_slack = float(np.arccos(cos_dev.min()) + step)
        self._xy_ext: np.ndarray | None = None
        # the pixel response (step 5) depends on the PSF and the sub-pixel grid only
        reach = int(np.ceil(0.5 + 4.0 * self.psf_sigma_px))
        self._taps = np.arange(-reach, reach + 1)
        if self.psf_sigma_px > 0:
            self._kernel = _pixel_kernel(self._taps, self.psf_sigma_px)
            # response of output pixel p + a to the sub-pixel point p + off_i, per axis
            off = _subpixel_grid(supersample)
            self._sub_response = _box_gaussian(self._taps[:, None] - off[None, :],
                                               self.psf_sigma_px) / supersample  # fmt: skip

    # -- caches --------------------------------------------------------------------------
    def prepare(self) -> None:
        """Compute the lazily built tables now (e.g. before worker processes are forked)."""
        if self.supersample > 1:
            self._subpixel_rays(np.zeros(1, np.int64), np.zeros(1, np.int64))

    def _subpixel_rays(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(M, n², 3) float32 rays through the n² sub-pixel points of pixels ``(rows, cols)``.

        The undistorted normalised coordinates are computed exactly (``unproject``) once on
        the pixel grid extended by one pixel and interpolated bilinearly in between (error
        < 0.005 px for the PanoTherm lens: the map is smooth at the pixel scale).
        """
        if self._xy_ext is None:
            w, h = self.camera.resolution_wh
            u, v = np.meshgrid(np.arange(-1.0, w + 1), np.arange(-1.0, h + 1))
            rays, valid = self.camera.unproject(np.stack([u.ravel(), v.ravel()], 1),
                                                return_valid=True)  # fmt: skip
            xy = np.where(valid[:, None], rays[:, :2] / rays[:, 2:], np.nan)
            self._xy_ext = _fill_invalid(xy.reshape(h + 2, w + 2, 2))
        xy = self._xy_ext
        off = subpixel_offsets(self.supersample)
        if not self.reference:
            out = np.empty((len(rows) * len(off), 3), np.float32)
            subpixel_rays(xy, rows.astype(np.int64), cols.astype(np.int64), off, out)
            return out.reshape(len(rows), len(off), 3)
        su, sv = np.sign(off[:, 0]).astype(int), np.sign(off[:, 1]).astype(int)
        fu, fv = np.abs(off[:, 0])[None, :, None], np.abs(off[:, 1])[None, :, None]
        r, c = rows[:, None] + 1, cols[:, None] + 1
        val = ((1 - fu) * (1 - fv) * xy[r, c] + fu * (1 - fv) * xy[r, c + su]
               + (1 - fu) * fv * xy[r + sv, c] + fu * fv * xy[r + sv, c + su])  # fmt: skip
        ray = np.concatenate([val, np.ones((*val.shape[:2], 1))], -1)
        return (ray / np.linalg.norm(ray, axis=-1, keepdims=True)).astype(np.float32)

    # -- culling -------------------------------------------------------------------------
    def _rect(self, part: PosedPart, cam_from_world: np.ndarray) -> tuple[slice, slice] | None:
        """Pixel rectangle that may see ``part`` (None: invisible)."""
        w, h = self.camera.resolution_wh
        full = (slice(0, h), slice(0, w))
        sphere = part.shape.bounding_sphere()
        if sphere is None or not self.cull:
            return full
        centre_local, radius = sphere
        centre = (
            cam_from_world[:3, :3]
            @ (part.world_from_local[:3, :3] @ centre_local + part.world_from_local[:3, 3])
            + cam_from_world[:3, 3]
        )
        dist = float(np.linalg.norm(centre))
        if dist <= radius * 1.0001:
            return full
        limit = np.arcsin(radius / dist) + self._block_slack
        if limit >= np.pi:
            return full
        m = self._block_rays @ (centre / dist) >= np.cos(limit)
        if not m.any():
            return None
        rows, cols = np.flatnonzero(m.any(1)), np.flatnonzero(m.any(0))
        return (
            slice(rows[0] * _BLOCK_PX, min(h, (rows[-1] + 1) * _BLOCK_PX)),
            slice(cols[0] * _BLOCK_PX, min(w, (cols[-1] + 1) * _BLOCK_PX)),
        )

    # -- main ----------------------------------------------------------------------------
    def _pack(
        self, parts: list[PosedPart], world_from_cam: np.ndarray, cull: bool = True
    ) -> _Packed:
        cam_from_world = _rigid_inverse(world_from_cam)
        n = len(parts)
        packed = _Packed(
            kinds=np.empty(n, np.int32),
            params=np.empty((n, 6)),
            rot=np.empty((n, 3, 3)),
            origin=np.empty((n, 3)),
            rects=np.full((n, 4), -1, np.int32),
        )
        w, h = self.camera.resolution_wh
        for k, part in enumerate(parts):
            local_from_world = _rigid_inverse(part.world_from_local)
            packed.kinds[k] = KIND[type(part.shape).__name__]
            packed.params[k] = pack_params(part.shape)
            packed.rot[k] = local_from_world[:3, :3] @ world_from_cam[:3, :3]
            packed.origin[k] = (
                local_from_world[:3, :3] @ world_from_cam[:3, 3] + local_from_world[:3, 3]
            )
            rect = (
                self._rect(part, cam_from_world)
                if cull and self.cull
                else (slice(0, h), slice(0, w))
            )
            if rect is not None:
                packed.rects[k] = (rect[0].start, rect[0].stop, rect[1].start, rect[1].stop)
        return packed

    def render(self, scene: Scene, world_from_cam: np.ndarray, t_s: float = 0.0) -> RenderResult:
        """Render ``scene`` at time ``t_s`` seen from ``world_from_cam``.

        Parameters
        ----------
        scene : the world
        world_from_cam : (4, 4) float64, camera pose (camera = OpenCV frame)
        t_s : seconds, scene time (object poses)
        """
        world_from_cam = check_transform(world_from_cam, "world_from_cam")
        parts = scene.posed_parts(t_s)
        pk = self._pack(parts, world_from_cam)
        r = self._rays
        h, w = r.x.shape
        depth = np.full((h, w), np.inf, np.float32)
        index = np.full((h, w), -1, np.int32)
        if self.backend == "numba":
            trace_grid(
                r.x, r.y, r.z, pk.kinds, pk.params, pk.rot, pk.origin, pk.rects, depth, index
            )
        else:
            for k, part in enumerate(parts):
                if pk.rects[k, 0] < 0:
                    continue
                rect = pk.rect(k)
                d_loc = _rotate(pk.rot[k], (r.x[rect], r.y[rect], r.z[rect]))
                t = part.shape.intersect(tuple(pk.origin[k]), d_loc)
                dv, iv = depth[rect], index[rect]
                closer = t < dv
                dv[closer] = t[closer]
                iv[closer] = k
        up = world_from_cam[2, :3].astype(np.float32)
        if not self.reference:
            flat = _shade_rays(scene, parts, pk, r.x.ravel(), r.y.ravel(), r.z.ravel(),
                               depth.ravel(), index.ravel(), up, False).reshape(h, w)  # fmt: skip
            sub_fast = self._antialias_fast(scene, parts, pk, up, flat, index)
            image = self._pixel_response(flat, sub_fast)
            objects = np.array([p.object_index for p in parts] + [-1], np.int32)
            return RenderResult(image, depth, index, objects[index], parts)
        temp: np.ndarray = np.empty((h, w), np.float32)
        sky = index < 0
        temp[sky] = scene.sky(up[0] * r.x[sky] + up[1] * r.y[sky] + up[2] * r.z[sky])
        for k, part in enumerate(parts):
            if pk.rects[k, 0] < 0:
                continue
            rect = pk.rect(k)
            sel = index[rect] == k
            if sel.any():
                d_cam = (r.x[rect][sel], r.y[rect][sel], r.z[rect][sel])
                temp[rect][sel] = _shade(part, pk, k, d_cam, depth[rect][sel], scene.reflected_c)
        sub = self._antialias(scene, parts, pk, up, temp, index) if self.supersample > 1 else None
        temp = self._pixel_response(temp, sub)
        objects = np.array([p.object_index for p in parts] + [-1], np.int32)
        return RenderResult(temp, depth, index, objects[index], parts)

    def trace(
        self, scene: Scene, world_from_cam: np.ndarray, t_s: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray, list[PosedPart]]:
        """First hits of the pixels' central rays only (no shading): a depth / id camera.

        Returns
        -------
        depth_m : (H, W) float32 distance along each pixel's ray (inf = nothing hit)
        part_index : (H, W) int32 index into ``parts`` (−1 = nothing hit)
        parts : the posed parts traced
        """
        world_from_cam = check_transform(world_from_cam, "world_from_cam")
        parts = scene.posed_parts(t_s)
        pk = self._pack(parts, world_from_cam)
        r = self._rays
        depth = np.full(r.x.shape, np.inf, np.float32)
        index = np.full(r.x.shape, -1, np.int32)
        trace_grid(r.x, r.y, r.z, pk.kinds, pk.params, pk.rot, pk.origin, pk.rects, depth, index)
        return depth, index, parts

    def _antialias(
        self,
        scene: Scene,
        parts: list[PosedPart],
        pk: _Packed,
        up: np.ndarray,
        temp: np.ndarray,
        index: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Sub-pixel values of the pixels on or next to an edge: ``(rows, cols, values)``.

        ``values`` (M, n, n) indexed [v, u] like :func:`subpixel_offsets` (None: no edges).
        """
        edge = np.zeros(index.shape, np.bool_)
        edge_mask(index, temp, _EDGE_THRESHOLD_C, edge)
        # one pixel more: a corner can clip a pixel whose 4-neighbours all agree
        edge = cv2.dilate(edge.view(np.uint8), np.ones((3, 3), np.uint8)).view(np.bool_)
        rows, cols = np.nonzero(edge)
        if len(rows) == 0:
            return None
        n2 = self.supersample**2
        sub = self._subpixel_rays(rows, cols).reshape(-1, 3)
        rr = np.repeat(rows.astype(np.int32), n2)
        cc = np.repeat(cols.astype(np.int32), n2)
        depth, hit = self._trace_list(parts, pk, sub, rr, cc)
        values = np.empty(len(rr), np.float32)
        sky = hit < 0
        values[sky] = scene.sky(sub[sky] @ up)
        order = np.argsort(hit, kind="stable")
        bounds = np.searchsorted(hit[order], np.arange(len(parts) + 1))
        for k, part in enumerate(parts):
            sel = order[bounds[k] : bounds[k + 1]]
            if len(sel):
                d_cam = (sub[sel, 0], sub[sel, 1], sub[sel, 2])
                values[sel] = _shade(part, pk, k, d_cam, depth[sel], scene.reflected_c)
        n = self.supersample
        return rows, cols, values.reshape(-1, n, n)

    def _antialias_fast(
        self,
        scene: Scene,
        parts: list[PosedPart],
        pk: _Packed,
        up: np.ndarray,
        temp: np.ndarray,
        index: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """:meth:`_antialias` with compiled ray generation, tracing and hit points.

        Same rays, the same (ray, part) tests and the same shading arithmetic, so the same
        values; ``None`` without anti-aliasing or edges.
        """
        if self.supersample == 1:
            return None
        edge = np.zeros(index.shape, np.bool_)
        edge_mask(index, temp, _EDGE_THRESHOLD_C, edge)
        edge = cv2.dilate(edge.view(np.uint8), np.ones((3, 3), np.uint8)).view(np.bool_)
        rows, cols = np.nonzero(edge)  # row-major order
        if len(rows) == 0:
            return None
        n = self.supersample
        sub = self._subpixel_rays(rows, cols).reshape(-1, 3)
        row_start = np.searchsorted(rows, np.arange(index.shape[0] + 1)).astype(np.int64)
        depth = np.full(len(sub), np.inf, np.float32)
        hit = np.full(len(sub), -1, np.int32)
        trace_pixel_rays(sub, n * n, rows.astype(np.int64), cols.astype(np.int64), row_start,
                         pk.kinds, pk.params, pk.rot, pk.origin, pk.rects, depth, hit)  # fmt: skip
        values = _shade_rays(scene, parts, pk, sub[:, 0], sub[:, 1], sub[:, 2], depth, hit, up,
                             True, sub)  # fmt: skip
        return rows, cols, values.reshape(-1, n, n)

    def _pixel_response(
        self, temp: np.ndarray, sub: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    ) -> np.ndarray:
        """Pixel values from the per-pixel values and the edge pixels' sub-pixel values.

        ``temp`` (H, W): the per-pixel values; ``sub``: the edge pixels' sub-pixel values (see
        the module docstring, step 5).
        """
        sigma = self.psf_sigma_px
        if sub is None and sigma == 0:
            return temp
        if sub is None and self.supersample == 1:  # point samples: the sampled Gaussian
            return cv2.GaussianBlur(temp, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
        h, w = temp.shape
        if sigma == 0:  # box integration only
            assert sub is not None
            rows, cols, values = sub
            out = temp.copy()
            out[rows, cols] = values.mean(axis=(1, 2))
            return out
        kernel, taps, resp = self._kernel, self._taps, self._sub_response
        out = cv2.sepFilter2D(temp, cv2.CV_32F, kernel, kernel, borderType=cv2.BORDER_REFLECT)
        if sub is None:
            return out
        rows, cols, values = sub
        if not self.reference:
            acc = np.zeros((h, w))
            add_subpixel_response(rows.astype(np.int64), cols.astype(np.int64),
                                  np.ascontiguousarray(values, np.float32), temp[rows, cols],
                                  resp, int(taps[-1]), acc)  # fmt: skip
            return (out + acc).astype(np.float32)
        delta = (values - temp[rows, cols][:, None, None]).astype(np.float64)
        contrib = np.einsum("ai,mij,bj->mab", resp, delta, resp)
        rr = rows[:, None, None] + taps[None, :, None]
        cc = cols[:, None, None] + taps[None, None, :]
        rr, cc = np.broadcast_arrays(rr, cc)
        inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        add = np.bincount((rr * w + cc)[inside], contrib[inside], minlength=h * w)
        return (out + add.reshape(h, w)).astype(np.float32)

    def _trace_list(
        self, parts: list[PosedPart], pk: _Packed, rays: np.ndarray, rows: np.ndarray,
        cols: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        depth = np.full(len(rays), np.inf, np.float32)
        hit = np.full(len(rays), -1, np.int32)
        rays = np.ascontiguousarray(rays, np.float32)
        if self.backend == "numba" and not self.reference and np.all(cols < 0):
            # free rays (cast): every ray in one "pixel" that every rectangle contains
            n = len(rays)
            one = np.zeros(n, np.int64)
            rects = np.where(pk.rects[:, :1] >= 0, np.array([0, 1, 0, 1], np.int32), -1)
            trace_pixel_rays(rays, 1, one, one, np.array([0, n], np.int64), pk.kinds,
                             pk.params, pk.rot, pk.origin, rects.astype(np.int32), depth,
                             hit)  # fmt: skip
            return depth, hit
        if self.backend == "numba":
            trace_list(rays, rows, cols, pk.kinds, pk.params, pk.rot, pk.origin, pk.rects, depth,
                       hit)  # fmt: skip
            return depth, hit
        for k, part in enumerate(parts):
            r0, r1, c0, c1 = pk.rects[k]
            if r0 < 0:
                continue
            sel = np.flatnonzero((cols < 0) | ((rows >= r0) & (rows < r1) & (cols >= c0) &
                                               (cols < c1)))  # fmt: skip
            if len(sel) == 0:
                continue
            d_loc = _rotate(pk.rot[k], (rays[sel, 0], rays[sel, 1], rays[sel, 2]))
            t = part.shape.intersect(tuple(pk.origin[k]), d_loc)
            closer = t < depth[sel]
            depth[sel[closer]] = t[closer]
            hit[sel[closer]] = k
        return depth, hit

    def cast(
        self, scene: Scene, world_from_cam: np.ndarray, rays_cam: np.ndarray, t_s: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """First hit of arbitrary camera-frame rays (e.g. towards ground-truth corners).

        Parameters
        ----------
        rays_cam : (N, 3) float64 unit vectors, camera frame

        Returns
        -------
        depth_m : (N,) float32 distance to the first hit (inf = sky)
        object_index : (N,) int32 index into ``scene.objects`` (−1 = sky)
        """
        parts = scene.posed_parts(t_s)
        pk = self._pack(parts, check_transform(world_from_cam, "world_from_cam"), cull=False)
        pk.rects[:] = (0, 1, 0, 1)  # free rays: no culling
        n = len(rays_cam)
        depth, hit = self._trace_list(
            parts, pk, np.asarray(rays_cam), np.zeros(n, np.int32), np.full(n, -1, np.int32)
        )
        objects = np.array([p.object_index for p in parts] + [-1], np.int32)
        return depth, objects[hit]


@dataclass
class _Packed:
    kinds: np.ndarray
    params: np.ndarray
    rot: np.ndarray  # local_from_cam
    origin: np.ndarray  # camera centre, local frame
    rects: np.ndarray

    def rect(self, k: int) -> tuple[slice, slice]:
        r0, r1, c0, c1 = self.rects[k]
        return slice(r0, r1), slice(c0, c1)


def _box_gaussian(d: np.ndarray, sigma: float) -> np.ndarray:
    """1-D response of a pixel centred at ``d`` (px) to a point at 0.

    The Gaussian of ``sigma`` integrated over the pixel's width.
    """
    s = np.sqrt(2.0) * sigma
    return 0.5 * (erf((d + 0.5) / s) - erf((d - 0.5) / s))


def _pixel_kernel(taps: np.ndarray, sigma: float) -> np.ndarray:
    """1-D pixel-to-pixel kernel at integer offsets ``taps``, normalised.

    A pixel-wide uniform source seen by a pixel through the Gaussian (Gaussian ⊗ box ⊗ box).
    """
    u = _subpixel_grid(64)  # midpoint rule over the source pixel
    k = _box_gaussian(taps[:, None] - u[None, :], sigma).mean(axis=1)
    return (k / k.sum()).reshape(-1, 1)


def _subpixel_grid(n: int) -> np.ndarray:
    """(n,) centres of n equal cells across a pixel, symmetric about 0."""
    return (np.arange(n) + 0.5) / n - 0.5


def subpixel_offsets(n: int) -> np.ndarray:
    """(n², 2) sub-pixel offsets (u, v): the centres of an n × n grid over the pixel.

    Symmetric about 0 (edges are resolved to 1/n px; the calibration scenario uses n = 8).
    """
    off = _subpixel_grid(n)
    ou, ov = np.meshgrid(off, off)
    return np.stack([ou.ravel(), ov.ravel()], 1)


def _fill_invalid(xy: np.ndarray) -> np.ndarray:
    """Replace NaN entries of the (H+2, W+2, 2) border ring by their inner neighbour."""
    if np.isnan(xy).any():
        xy = xy.copy()
        for sl, src in ((np.s_[0], np.s_[1]), (np.s_[-1], np.s_[-2])):
            bad = np.isnan(xy[sl])
            xy[sl][bad] = xy[src][bad]
            bad = np.isnan(xy[:, sl])
            xy[:, sl][bad] = xy[:, src][bad]
    return xy


def _rigid_inverse(dst_from_src: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    rot_t = dst_from_src[:3, :3].T
    out[:3, :3] = rot_t
    out[:3, 3] = -rot_t @ dst_from_src[:3, 3]
    return out


def _rotate(
    m: np.ndarray, d: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m32 = m.astype(np.float32)
    return tuple(m32[k, 0] * d[0] + m32[k, 1] * d[1] + m32[k, 2] * d[2] for k in range(3))


def _shade_rays(
    scene: Scene,
    parts: list[PosedPart],
    pk: _Packed,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    depth: np.ndarray,
    index: np.ndarray,
    up: np.ndarray,
    sky_by_matmul: bool,
    rays: np.ndarray | None = None,
) -> np.ndarray:
    """(N,) float32 apparent temperature of N camera-frame rays with their first hits.

    Rays are grouped by hit part (a counting sort), each textured part's hit points are
    computed compiled in its local frame and its texture evaluated once on them; the
    arithmetic is :func:`_shade`'s. The sky: ``up · d`` elementwise, or (``sky_by_matmul``,
    as the numpy anti-aliasing does) ``rays @ up``.
    """
    n = len(index)
    order = np.empty(n, np.int64)
    bounds = np.empty(len(parts) + 2, np.int64)
    group_by_part(index, len(parts), order, bounds)
    values = np.empty(n, np.float32)
    sky = order[bounds[0] : bounds[1]]
    if len(sky):
        if sky_by_matmul and rays is not None:
            values[sky] = scene.sky(rays[sky] @ up)
        else:
            values[sky] = scene.sky(up[0] * x[sky] + up[1] * y[sky] + up[2] * z[sky])
    rot32, origin32 = pk.rot.astype(np.float32), pk.origin.astype(np.float32)
    reflected_c = scene.reflected_c
    for k, part in enumerate(parts):
        lo, hi = int(bounds[k + 1]), int(bounds[k + 2])
        if hi == lo:
            continue
        sel = order[lo:hi]
        mat = part.material
        if mat.texture is None:
            values[sel] = np.float32(
                mat.emissivity * mat.temperature_c + (1.0 - mat.emissivity) * reflected_c
            )
            continue
        pts = np.empty((3, hi - lo), np.float32)
        local_hits(x, y, z, depth, index, order, lo, hi, rot32, origin32, pts)
        temp_c, eps = mat.evaluate(pts[0], pts[1], pts[2])
        values[sel] = np.asarray(
            eps * np.asarray(temp_c) + (1.0 - np.asarray(eps)) * reflected_c, np.float32
        )
    return values


def _shade(
    part: PosedPart,
    pk: _Packed,
    k: int,
    d_cam: tuple[np.ndarray, np.ndarray, np.ndarray],
    t: np.ndarray,
    reflected_c: float,
) -> np.ndarray:
    """Apparent temperature (float32 °C) of part ``k``'s hits.

    The hits at distance ``t`` along the camera-frame rays ``d_cam``.
    """
    mat = part.material
    if mat.texture is None:  # uniform: no hit point needed
        value = mat.emissivity * mat.temperature_c + (1.0 - mat.emissivity) * reflected_c
        return np.full(t.shape, value, np.float32)
    d_loc = _rotate(pk.rot[k], d_cam)
    o = pk.origin[k]
    x = np.float32(o[0]) + t * d_loc[0]
    y = np.float32(o[1]) + t * d_loc[1]
    z = np.float32(o[2]) + t * d_loc[2]
    temp_c, eps = part.material.evaluate(x, y, z)
    out = np.asarray(eps * np.asarray(temp_c) + (1.0 - np.asarray(eps)) * reflected_c, np.float32)
    return np.broadcast_to(out, t.shape)
