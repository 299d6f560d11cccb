"""The per-frame projection: depth → points → temperature → projector image.

Per frame (:class:`SarProjection`):

1. every valid depth pixel becomes a point in the depth camera's frame (the rays of the
   pixel grid are computed once per set-up); NaN, 0, inf and depths outside
   ``[min_depth_m, max_depth_m]`` are holes (counted);
2. each point is transformed into the thermal camera and projected through its lens model
   (distortion included). A thermal-view z-buffer keeps the nearest point per thermal pixel;
   a point farther than that by more than ``occlusion_abs_m + occlusion_rel · z`` is hidden
   from the thermal camera (occluded: no temperature). Visible points sample the thermal
   image bilinearly;
3. the organised cloud is meshed (two triangles per 2 × 2 block of depth pixels, none across
   a depth discontinuity) and rasterised into the projector image with a z-buffer per
   projector pixel: the nearest surface wins, and a continuous surface leaves no holes
   however much denser the projector's pixels are than the depth camera's. The temperature
   is interpolated across each triangle from its vertices that have one;
4. the colour scale (:class:`ColourScale`) turns the temperatures into RGB; pixels without a
   surface and pixels whose surface has no temperature are black, and both are counted.

``backend="numba"`` runs steps 1–4 compiled (:mod:`._kernels`); ``backend="numpy"`` is the
straightforward vectorised formulation through the camera models' ``project`` (the
benchmark's baseline and the tests' cross-check).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import FisheyeDistortion, NoDistortion, PinholeCamera, RadTanDistortion
from thermokit.sar._colour import ColourScale
from thermokit.sar._setup import SarSetup

BACKENDS = ("numba", "numpy")
#: How the cloud covers the projector: a triangle mesh (interpolated) or point rectangles.
SPLAT_MODES = ("mesh", "square")


@dataclass(frozen=True)
class SarStats:
    """Counts of one projected frame.

    Attributes
    ----------
    depth_holes : depth pixels without a valid depth (NaN, 0, inf, out of range)
    outside_thermal : points outside the thermal image (no temperature)
    occluded : points the thermal camera does not see (hidden behind a nearer surface)
    blank_pixels : projector pixels without a surface (black)
    no_temperature_pixels : projector pixels on a surface without a temperature (black)
    triangles : triangles rasterised (``splat="square"``: points splatted)
    oversized_triangles : triangles (points) skipped as larger than ``max_triangle_px``
    """

    depth_holes: int
    outside_thermal: int
    occluded: int
    blank_pixels: int
    no_temperature_pixels: int
    triangles: int
    oversized_triangles: int


@dataclass(frozen=True, eq=False)
class SarFrame:
    """One projected frame.

    Attributes
    ----------
    image_rgb : (Hp, Wp, 3) uint8, what the projector shows
    temperature_c : (Hp, Wp) float32 °C per projector pixel (NaN = black)
    projector_z_m : (Hp, Wp) float32, z of the surface in the projector frame (inf = none)
    points_depth : (H, W, 3) float32 metres, depth camera frame (NaN = hole)
    point_temperature_c : (H, W) float32 °C per depth pixel (NaN = none)
    stats : :class:`SarStats`
    """

    image_rgb: np.ndarray
    temperature_c: np.ndarray
    projector_z_m: np.ndarray
    points_depth: np.ndarray
    point_temperature_c: np.ndarray
    stats: SarStats


def lens_params(camera: PinholeCamera) -> tuple[int, np.ndarray, float]:
    """``(kind, coefficients (8,), max_radius)`` of a camera's lens for the compiled kernels.

    Raises
    ------
    InvalidInputError
        A radial–tangential model with thin-prism or tilt terms (12 / 14 coefficients).
    """
    dist = camera.distortion
    coef = np.zeros(8)
    if isinstance(dist, NoDistortion):
        return 0, coef, 1e6
    if isinstance(dist, RadTanDistortion):
        c = dist.coefficients
        if len(c) > 8:
            raise InvalidInputError(
                f"the compiled projection handles radtan lenses with up to 8 coefficients, this "
                f"one has {len(c)} (thin prism / tilt): use backend='numpy' (configuration: "
                "projection: {backend: numpy})"
            )
        coef[: len(c)] = c
        return 1, coef, float(dist.max_radius)
    if isinstance(dist, FisheyeDistortion):
        coef[:4] = dist.coefficients
        return 2, coef, float(dist.max_radius)
    raise InvalidInputError(f"unsupported lens model {dist!r}")  # pragma: no cover


class SarProjection:
    """The projection stage: ``__call__(depth_m, thermal_c) -> SarFrame``.

    Parameters
    ----------
    setup : the calibrated devices (:class:`SarSetup`).
    scale : the colour scale (default 10 … 40 °C).
    min_depth_m, max_depth_m : depths outside this range are holes.
    occlusion_abs_m, occlusion_rel : tolerance of the thermal occlusion test (a point is
        seen when its thermal-frame z ≤ nearest z · (1 + rel) + abs at its thermal pixel).
    discontinuity_rel : no triangle spans a z range above this fraction of its nearest z.
    max_triangle_px : triangles whose projector bounding box exceeds this many pixels are
        skipped (counted; a sign of a surface almost edge-on to the depth camera).
    splat : ``mesh`` (default: two triangles per 2 × 2 block of depth pixels, temperatures
        interpolated) or ``square`` (each point an axis-aligned rectangle reaching half way
        to its continuous neighbours, its own temperature: ~2.5× faster, blockier, edges
        bleed by up to half a depth pixel). Both leave no holes in continuous surfaces.
    backend : ``numba`` (compiled) or ``numpy`` (the straightforward baseline).
    projector_resolution_wh : the output's (width, height) when known independently (the
        display's or the patterns'); must equal the projector calibration's.

    Raises
    ------
    InvalidInputError
        Bad parameter, or a projector resolution that differs from the calibration's.
    """

    def __init__(
        self,
        setup: SarSetup,
        scale: ColourScale | None = None,
        *,
        min_depth_m: float = 0.1,
        max_depth_m: float = 10.0,
        occlusion_abs_m: float = 0.02,
        occlusion_rel: float = 0.02,
        discontinuity_rel: float = 0.03,
        max_triangle_px: int = 4096,
        backend: str = "numba",
        projector_resolution_wh: tuple[int, int] | None = None,
        splat: str = "mesh",
    ) -> None:
        if not isinstance(setup, SarSetup):
            raise InvalidInputError(f"setup must be a SarSetup, got {type(setup).__name__}")
        if backend not in BACKENDS:
            raise InvalidInputError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if splat not in SPLAT_MODES:
            raise InvalidInputError(f"splat must be one of {SPLAT_MODES}, got {splat!r}")
        if not 0 < min_depth_m < max_depth_m:
            raise InvalidInputError(
                f"need 0 < min_depth_m < max_depth_m, got {min_depth_m!r}, {max_depth_m!r}"
            )
        for name, value in (("occlusion_abs_m", occlusion_abs_m), ("occlusion_rel",
                            occlusion_rel), ("discontinuity_rel", discontinuity_rel)):  # fmt: skip
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be finite and >= 0, got {value!r}")
        if (
            isinstance(max_triangle_px, bool)
            or not isinstance(max_triangle_px, int)
            or (max_triangle_px < 1)
        ):
            raise InvalidInputError(f"max_triangle_px must be an int >= 1, got {max_triangle_px!r}")
        if projector_resolution_wh is not None and tuple(projector_resolution_wh) != tuple(
            setup.projector.resolution_wh
        ):
            raise InvalidInputError(
                f"the projector output is {tuple(projector_resolution_wh)} pixels but the "
                f"projector calibration is for {setup.projector.resolution_wh}: calibrate the "
                "projector at the resolution it runs at (or set the display mode to match)"
            )
        self.setup = setup
        self.scale = scale if scale is not None else ColourScale()
        self.min_depth_m, self.max_depth_m = float(min_depth_m), float(max_depth_m)
        self.occlusion_abs_m, self.occlusion_rel = float(occlusion_abs_m), float(occlusion_rel)
        self.discontinuity_rel = float(discontinuity_rel)
        self.max_triangle_px = int(max_triangle_px)
        self.backend = backend
        self.splat = splat
        # fixed per set-up: the depth pixels' normalised rays, the lenses, the rotations
        depth = setup.depth
        w, h = depth.resolution_wh
        rays = depth.unproject(depth.pixel_grid())
        self._xy = np.ascontiguousarray((rays[:, :2] / rays[:, 2:]).reshape(h, w, 2))
        self._lens_t = lens_params(setup.thermal) if backend == "numba" else None
        self._lens_p = lens_params(setup.projector) if backend == "numba" else None
        self._rt = np.ascontiguousarray(setup.thermal_from_depth[:3, :3])
        self._tt = np.ascontiguousarray(setup.thermal_from_depth[:3, 3])
        self._rp = np.ascontiguousarray(setup.projector_from_depth[:3, :3])
        self._tp = np.ascontiguousarray(setup.projector_from_depth[:3, 3])
        self._zbuf_t = np.empty(setup.thermal.resolution_wh[::-1], np.float32)

    # -- input ---------------------------------------------------------------------------
    def _check(self, depth_m: object, thermal_c: object) -> tuple[np.ndarray, np.ndarray]:
        d = np.asarray(depth_m)
        w, h = self.setup.depth.resolution_wh
        if d.shape != (h, w):
            raise InvalidInputError(
                f"depth image must be (H, W) = {(h, w)} like the depth calibration, got shape "
                f"{d.shape}: check that the calibration belongs to this depth camera and mode"
            )
        if not np.issubdtype(d.dtype, np.floating):
            raise InvalidInputError(
                f"depth image must be float metres (NaN = no data), got {d.dtype}: divide raw "
                "units by the depth scale (Recording.images gives metres)"
            )
        t = np.asarray(thermal_c)
        tw, th = self.setup.thermal.resolution_wh
        if t.shape != (th, tw):
            raise InvalidInputError(
                f"thermal image must be (H, W) = {(th, tw)} like the thermal calibration, got "
                f"shape {t.shape}"
            )
        if not np.issubdtype(t.dtype, np.floating):
            raise InvalidInputError(
                f"thermal image must be float °C, got {t.dtype}: convert raw counts first "
                "(ThermalFrame.celsius())"
            )
        return np.ascontiguousarray(d, np.float32), np.ascontiguousarray(t, np.float32)

    # -- main ----------------------------------------------------------------------------
    def __call__(self, depth_m: np.ndarray, thermal_c: np.ndarray) -> SarFrame:
        """Project one frame.

        Parameters
        ----------
        depth_m : (H, W) float, metres (z along the depth camera's axis); NaN / 0 / inf = hole
        thermal_c : (h, w) float, °C, the thermal image to paint with (latency-matched)

        Raises
        ------
        InvalidInputError
            Wrong shapes or dtypes (what to do is in the message).
        """
        depth, thermal = self._check(depth_m, thermal_c)
        if self.backend == "numba":
            return self._numba(depth, thermal)
        return self._numpy(depth, thermal)

    def _numba(self, depth: np.ndarray, thermal: np.ndarray) -> SarFrame:
        from thermokit.sar import _kernels as k

        assert self._lens_t is not None and self._lens_p is not None
        h, w = depth.shape
        pts = np.empty((h, w, 3), np.float32)
        valid = np.empty((h, w), np.bool_)
        holes = k.cloud(depth, self._xy, self.min_depth_m, self.max_depth_m, pts, valid)
        temp = np.empty((h, w), np.float32)
        cam_t = self.setup.thermal
        kt, ct, mt = self._lens_t
        outside, occluded = k.thermal_lookup(
            pts, valid, self._rt, self._tt, kt, ct, mt, cam_t.fx, cam_t.fy, cam_t.cx, cam_t.cy,
            thermal, self._zbuf_t, self.occlusion_abs_m, self.occlusion_rel, temp,
        )  # fmt: skip
        cam_p = self.setup.projector
        wp, hp = cam_p.resolution_wh
        zbuf = np.empty((hp, wp), np.float32)
        tbuf = np.empty((hp, wp), np.float32)
        kp, cp, mp = self._lens_p
        draw = k.rasterise if self.splat == "mesh" else k.splat_squares
        drawn, big = draw(
            pts, valid, temp, self._rp, self._tp, kp, cp, mp, cam_p.fx, cam_p.fy, cam_p.cx,
            cam_p.cy, self.discontinuity_rel, self.max_triangle_px, zbuf, tbuf,
        )  # fmt: skip
        rgb = np.empty((hp, wp, 3), np.uint8)
        blank, no_temp = k.colourise(tbuf, zbuf, self.scale.low_c, self.scale.high_c,
                                     self.scale.lut, rgb)  # fmt: skip
        stats = SarStats(int(holes), int(outside), int(occluded), int(blank), int(no_temp),
                         int(drawn), int(big))  # fmt: skip
        return SarFrame(rgb, tbuf, zbuf, pts, temp, stats)

    def _numpy(self, depth: np.ndarray, thermal: np.ndarray) -> SarFrame:
        setup = self.setup
        h, w = depth.shape
        with np.errstate(invalid="ignore"):
            valid = (depth >= self.min_depth_m) & (depth <= self.max_depth_m)
        pts = np.full((h, w, 3), np.nan, np.float32)
        z = depth[valid].astype(np.float64)
        pts_v = np.concatenate([self._xy[valid] * z[:, None], z[:, None]], 1)
        pts[valid] = pts_v
        # thermal: project, z-buffer, occlusion test, bilinear sample
        cam_t = setup.thermal
        tw, th = cam_t.resolution_wh
        p_t = pts_v.astype(np.float32).astype(np.float64) @ self._rt.T + self._tt
        uv, ok = cam_t.project(p_t, return_valid=True)
        ok &= cam_t.in_image(np.nan_to_num(uv, nan=-1e9))
        idx = np.flatnonzero(ok)
        iu = np.minimum((uv[idx, 0] + 0.5).astype(np.int64), tw - 1)
        iv = np.minimum((uv[idx, 1] + 0.5).astype(np.int64), th - 1)
        zt = p_t[idx, 2].astype(np.float32)
        zbuf_t = np.full((th, tw), np.inf, np.float32)
        np.minimum.at(zbuf_t, (iv, iu), zt)
        seen = zt <= zbuf_t[iv, iu] * (1.0 + self.occlusion_rel) + self.occlusion_abs_m
        uc = np.clip(uv[idx, 0], 0, tw - 1)
        vc = np.clip(uv[idx, 1], 0, th - 1)
        u0 = np.minimum(uc.astype(np.int64), max(tw - 2, 0))
        v0 = np.minimum(vc.astype(np.int64), max(th - 2, 0))
        fu, fv = uc - u0, vc - v0
        u1, v1 = np.minimum(u0 + 1, tw - 1), np.minimum(v0 + 1, th - 1)
        sample = ((1 - fu) * (1 - fv) * thermal[v0, u0] + fu * (1 - fv) * thermal[v0, u1]
                  + (1 - fu) * fv * thermal[v1, u0] + fu * fv * thermal[v1, u1])  # fmt: skip
        t_v = np.full(len(pts_v), np.nan)
        t_v[idx[seen]] = sample[seen]
        temp = np.full((h, w), np.nan, np.float32)
        temp[valid] = t_v
        # projector: project every point, mesh, rasterise with a z-buffer
        cam_p = setup.projector
        wp, hp = cam_p.resolution_wh
        p_p = pts_v.astype(np.float32).astype(np.float64) @ self._rp.T + self._tp
        uvp, okp = cam_p.project(p_p, return_valid=True)
        up = np.full((h, w), np.nan)
        vp = np.full((h, w), np.nan)
        zp = np.full((h, w), np.nan)
        okg = np.zeros((h, w), bool)
        up[valid], vp[valid], zp[valid] = uvp[:, 0], uvp[:, 1], p_p[:, 2]
        okg[valid] = okp
        zd = pts[..., 2]
        if self.splat == "mesh":
            zbuf, tbuf, n_tri, n_big = self._numpy_mesh(up, vp, zp, temp, okg, zd, wp, hp)
        else:
            zbuf, tbuf, n_tri, n_big = self._numpy_squares(up, vp, zp, temp, okg, zd, wp, hp)
        zbuf_img, tbuf_img = zbuf.reshape(hp, wp), tbuf.reshape(hp, wp)
        rgb = self.scale(tbuf_img)
        nan_t = np.isnan(tbuf_img)
        no_point = np.isinf(zbuf_img)
        stats = SarStats(
            int((~valid).sum()), int(len(pts_v) - len(idx)), int((~seen).sum()),
            int(no_point.sum()), int((nan_t & ~no_point).sum()), n_tri, n_big,
        )  # fmt: skip
        return SarFrame(rgb, tbuf_img, zbuf_img, pts, temp, stats)

    def _numpy_mesh(
        self, up: np.ndarray, vp: np.ndarray, zp: np.ndarray, temp: np.ndarray, okg: np.ndarray,
        zd: np.ndarray, wp: int, hp: int,
    ) -> tuple[np.ndarray, np.ndarray, int, int]:  # fmt: skip
        """The mesh raster in numpy: candidates per bounding-box offset, then a z-sort."""
        h, w = okg.shape
        tris = []
        for (ra, ca), (rb, cb), (rc, cc) in (((0, 0), (0, 1), (1, 0)), ((0, 1), (1, 1), (1, 0))):
            sa = (slice(ra, h - 1 + ra), slice(ca, w - 1 + ca))
            sb = (slice(rb, h - 1 + rb), slice(cb, w - 1 + cb))
            sc = (slice(rc, h - 1 + rc), slice(cc, w - 1 + cc))
            m = okg[sa] & okg[sb] & okg[sc]
            with np.errstate(invalid="ignore"):
                lo = np.minimum(np.minimum(zd[sa], zd[sb]), zd[sc])
                hi = np.maximum(np.maximum(zd[sa], zd[sb]), zd[sc])
                m &= hi - lo <= self.discontinuity_rel * lo
            tris.append(np.stack([np.stack([a[s][m] for s in (sa, sb, sc)], 1)
                                  for a in (up, vp, zp, temp)], 0))  # fmt: skip
        tri = np.concatenate(tris, 1)  # (4, T, 3): u, v, z, temperature per vertex
        n_tri = tri.shape[1]
        u, v, zz, tt = tri[0], tri[1], tri[2], tri[3]
        area = (u[:, 1] - u[:, 0]) * (v[:, 2] - v[:, 0]) - (u[:, 2] - u[:, 0]) * (v[:, 1] - v[:, 0])
        x0 = np.maximum(np.ceil(u.min(1)), 0).astype(np.int64)
        x1 = np.minimum(np.floor(u.max(1)), wp - 1).astype(np.int64)
        y0 = np.maximum(np.ceil(v.min(1)), 0).astype(np.int64)
        y1 = np.minimum(np.floor(v.max(1)), hp - 1).astype(np.int64)
        bw, bh = x1 - x0 + 1, y1 - y0 + 1
        keep = (np.abs(area) >= 1e-12) & (bw > 0) & (bh > 0)
        big = keep & (bw * bh > self.max_triangle_px)
        keep &= ~big
        sel0 = np.flatnonzero(keep)
        has_t = ~np.isnan(tt)
        ts = np.where(has_t, tt, 0.0)
        pix, zs, temps = [], [], []
        for dy in range(int(bh[sel0].max()) if len(sel0) else 0):
            sel_y = sel0[bh[sel0] > dy]
            for dx in range(int(bw[sel_y].max()) if len(sel_y) else 0):
                s = sel_y[bw[sel_y] > dx]
                px, py = x0[s] + dx, y0[s] + dy
                us, vs = u[s], v[s]
                inv = 1.0 / area[s]
                w0 = ((us[:, 1] - px) * (vs[:, 2] - py) - (us[:, 2] - px) * (vs[:, 1] - py)) * inv
                w1 = ((us[:, 2] - px) * (vs[:, 0] - py) - (us[:, 0] - px) * (vs[:, 2] - py)) * inv
                w2 = 1.0 - w0 - w1
                inside = (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
                wts = np.stack([w0, w1, w2], 1)[inside]
                si = s[inside]
                pix.append(py[inside] * wp + px[inside])
                zs.append((wts * zz[si]).sum(1))
                wsum = (wts * has_t[si]).sum(1)
                with np.errstate(invalid="ignore", divide="ignore"):
                    temps.append(np.where(wsum > 1e-6, (wts * ts[si]).sum(1) / wsum, np.nan))
        zbuf = np.full(hp * wp, np.inf, np.float32)
        tbuf = np.full(hp * wp, np.nan, np.float32)
        if pix:
            all_pix, all_z, all_t = np.concatenate(pix), np.concatenate(zs), np.concatenate(temps)
            order = np.lexsort((all_z, all_pix))  # per pixel, nearest first
            first = np.unique(all_pix[order], return_index=True)[1]
            win = order[first]
            zbuf[all_pix[win]] = all_z[win]
            tbuf[all_pix[win]] = all_t[win]
        return zbuf, tbuf, int(n_tri - big.sum()), int(big.sum())

    def _numpy_squares(
        self, up: np.ndarray, vp: np.ndarray, zp: np.ndarray, temp: np.ndarray, okg: np.ndarray,
        zd: np.ndarray, wp: int, hp: int,
    ) -> tuple[np.ndarray, np.ndarray, int, int]:  # fmt: skip
        """The square splat in numpy (same rectangles as the compiled kernel)."""
        h, w = okg.shape
        u32, v32, z32 = (a.astype(np.float32) for a in (up, vp, zp))
        au = np.zeros((h, w))  # float64, as the kernel's maxima
        av, bu, bv = au.copy(), au.copy(), au.copy()
        n = np.zeros((h, w), np.int64)
        pad = {name: np.pad(a, 1, constant_values=np.nan) for name, a in
               (("u", u32), ("v", v32), ("z", zd))}  # fmt: skip
        okp = np.pad(okg, 1, constant_values=False)
        for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            sl = (slice(1 + dr, h + 1 + dr), slice(1 + dc, w + 1 + dc))
            with np.errstate(invalid="ignore"):
                cont = okg & okp[sl] & (np.abs(pad["z"][sl] - zd) <= self.discontinuity_rel * zd)
            du = np.where(cont, np.abs(pad["u"][sl] - u32), 0)
            dv = np.where(cont, np.abs(pad["v"][sl] - v32), 0)
            n += cont
            if dr == 0:
                au, av = np.maximum(au, du), np.maximum(av, dv)
            else:
                bu, bv = np.maximum(bu, du), np.maximum(bv, dv)
        sel = okg & (n > 0)
        uu, vv = u32[sel], v32[sel]
        hu, hv = 0.5 * (au[sel] + bu[sel]), 0.5 * (av[sel] + bv[sel])
        x0 = np.maximum(np.ceil(uu - hu), 0).astype(np.int64)
        x1 = np.minimum(np.floor(uu + hu), wp - 1).astype(np.int64)
        y0 = np.maximum(np.ceil(vv - hv), 0).astype(np.int64)
        y1 = np.minimum(np.floor(vv + hv), hp - 1).astype(np.int64)
        bw, bh = x1 - x0 + 1, y1 - y0 + 1
        keep = (bw > 0) & (bh > 0)
        big = keep & (bw * bh > self.max_triangle_px)
        keep &= ~big
        zs, ts = z32[sel], temp[sel]
        idx = np.flatnonzero(keep)
        pix, zc, tc = [], [], []
        for dy in range(int(bh[idx].max()) if len(idx) else 0):
            sy = idx[bh[idx] > dy]
            for dx in range(int(bw[sy].max()) if len(sy) else 0):
                s = sy[bw[sy] > dx]
                pix.append((y0[s] + dy) * wp + x0[s] + dx)
                zc.append(zs[s])
                tc.append(ts[s])
        zbuf = np.full(hp * wp, np.inf, np.float32)
        tbuf = np.full(hp * wp, np.nan, np.float32)
        if pix:
            all_pix, all_z, all_t = np.concatenate(pix), np.concatenate(zc), np.concatenate(tc)
            order = np.lexsort((all_z, all_pix))
            win = order[np.unique(all_pix[order], return_index=True)[1]]
            zbuf[all_pix[win]] = all_z[win]
            tbuf[all_pix[win]] = all_t[win]
        return zbuf, tbuf, int(keep.sum()), int(big.sum())
