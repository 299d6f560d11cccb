"""The steps of a camera chain: each a self-contained object with one method, ``__call__(state)``.

A chain (:class:`thermokit.node.CameraChain`) runs its steps in the configured order on a
:class:`FrameState`; each step reads what the earlier ones left in it and adds its own part.
:data:`STEPS` is the registry (name → class) the YAML names; :func:`register_step` adds one.

Steps and what they add:

- ``undistort`` — the image in the ideal pinhole of the camera (``cv2.remap`` with tables
  precomputed once; colour cameras: one table per channel, which also undoes the transversal
  chromatic aberration ``tca_scale``), at the chain's ``scale``.
- ``stabilize`` — :class:`thermokit.stabilize.Stabilizer`: the image warped onto the
  reference (the survey frame when the chain was primed with it), so that the ground
  calibration's pixels stay right in the wind.
- ``foreground`` — a foreground mask: ``gaussian`` (a per-pixel running Gaussian; on °C for
  thermal cameras, with shadow suppression on visible ones), ``mog2`` / ``knn`` (OpenCV's
  subtractors, their shadow label dropped).
- ``blobs`` — connected components, size gates, split blobs merged (boxes that overlap in
  columns and are close in rows).
- ``refpoint`` — the ground contact pixel of each blob: the bottom-centre of its box.
- ``ground`` — the reference pixel through the ground calibration to site metres (plane,
  σ from the pixel error through the local Jacobian, ground-projected blob area, the viewing
  direction on the ground).
- ``temperature`` — mean / min / max °C over each blob (thermal cameras).
- ``wgs84`` — latitude / longitude / altitude through the site anchor.
- ``thumbnail`` — only when the operator enables thumbnails: each blob's box downscaled and
  masked by the foreground.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera, remap_tables
from thermokit.fusion import SiteAnchor
from thermokit.stabilize import Stabilizer


class GroundMapping(Protocol):
    """What a chain needs of a ground calibration (``thermokit.calib.GroundCalibration``)."""

    def image_to_site(self, camera: str, pts_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def site_to_image(self, camera: str, xyz_m: np.ndarray) -> np.ndarray: ...


@dataclass
class ChainContext:
    """What the steps of one camera's chain are built from.

    camera : camera id; kind : ``thermal`` / ``hdr`` / ``color``
    model : the camera's calibrated model (distorted, full resolution)
    scale : the chain works at this fraction of the full resolution
    tca_scale : per-channel radial scale ``{"r", "g", "b"}`` (colour cameras)
    ground : the ground calibration or None (then ``ground`` yields no positions)
    anchor : the site anchor or None
    plane_mask : (H, W) bool at the working size, where the calibrated planes are, or None
    thumbnail_px : longest side of a thumbnail
    """

    camera: str
    kind: str
    model: PinholeCamera
    scale: float = 1.0
    tca_scale: dict[str, float] | None = None
    ground: GroundMapping | None = None
    anchor: SiteAnchor | None = None
    plane_mask: np.ndarray | None = None
    thumbnail_px: int = 32

    @property
    def work_wh(self) -> tuple[int, int]:
        w, h = self.model.resolution_wh
        return max(1, round(w * self.scale)), max(1, round(h * self.scale))


@dataclass
class Blob:
    """One foreground object in the working image (pixels of the working size)."""

    box: tuple[int, int, int, int]  # x0, y0, x1, y1 (x1, y1 exclusive)
    labels: tuple[int, ...]  # component labels merged into it
    area_px: int
    ref_px: tuple[float, float] = (math.nan, math.nan)  # full-size undistorted pixels
    xyz_m: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    plane: str = ""
    sigma_m: float = math.nan
    area_m2: float = math.nan
    view_xy: tuple[float, float] | None = None
    temps_c: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # mean, min, max
    lla: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    thumbnail: np.ndarray | None = None


@dataclass
class FrameState:
    """One frame as it goes through a chain."""

    image: np.ndarray
    kind: str
    celsius: np.ndarray | None = None  # thermal: the working image in °C
    mask: np.ndarray | None = None  # uint8 0 / 255 foreground
    labels: np.ndarray | None = None  # int32 component labels
    blobs: list[Blob] = field(default_factory=list)
    stabilized_ok: bool = True
    priming: bool = False  # the survey frame that primes the stabiliser: no detection
    grey: np.ndarray | None = None  # the image the foreground model compared (float32)
    background: np.ndarray | None = None  # its background model (float32), if it has one
    absorb: Callable[[np.ndarray, tuple[int, int, int, int]], None] | None = None
    ghosts: int = 0  # blobs found to be ghosts (dropped, taken into the background)


class Step(Protocol):
    def __call__(self, state: FrameState) -> FrameState: ...


def _member(labels: np.ndarray, wanted: tuple[int, ...]) -> np.ndarray:
    """``labels`` ∈ ``wanted`` (bool), without ``np.isin``'s sort for the usual single label."""
    if len(wanted) == 1:
        return labels == wanted[0]
    return np.isin(labels, wanted)


def _opt(opts: dict[str, Any], key: str, default: Any, kind: type, where: str) -> Any:
    v = opts.pop(key, default)
    if v is None:
        return None
    if kind is float and isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    if kind is int and isinstance(v, int) and not isinstance(v, bool):
        return v
    if kind is str and isinstance(v, str):
        return v
    if kind is bool and isinstance(v, bool):
        return v
    raise InvalidInputError(f"{where}.{key} must be a {kind.__name__}, got {v!r}")


def _done(opts: dict[str, Any], where: str) -> None:
    if opts:
        raise InvalidInputError(f"unknown option(s) {', '.join(map(repr, opts))} of step {where}")


# ---------------------------------------------------------------------------------------
class Undistort:
    """Remap into the ideal pinhole at the working size; per channel for TCA on colour."""

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        _done(dict(opts), f"{ctx.camera}.undistort")
        cam = ctx.model
        w, h = ctx.work_wh
        k = np.array(cam.K, float)
        s = np.diag([w / cam.width, h / cam.height, 1.0])
        ideal = PinholeCamera(s @ k, (w, h))
        map_x, map_y, _ = remap_tables(ideal, cam)
        self.maps: list[tuple[np.ndarray, np.ndarray]] = []
        if ctx.kind == "color" and ctx.tca_scale:
            cx, cy = cam.cx, cam.cy
            for ch in ("r", "g", "b"):
                sc = float(ctx.tca_scale.get(ch, 1.0))
                mx = np.where(map_x >= 0, cx + sc * (map_x - cx), -1).astype(np.float32)
                my = np.where(map_y >= 0, cy + sc * (map_y - cy), -1).astype(np.float32)
                m1, m2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)
                self.maps.append((m1, m2))
        else:
            m1, m2 = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)
            self.maps.append((m1, m2))

    def __call__(self, state: FrameState) -> FrameState:
        img = state.image
        if len(self.maps) == 3 and img.ndim == 3:
            chans = [
                cv2.remap(img[..., c], m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                for c, (m1, m2) in enumerate(self.maps)
            ]
            state.image = np.dstack(chans)
        else:
            m1, m2 = self.maps[0]
            state.image = cv2.remap(img, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return state


class Stabilize:
    """:class:`thermokit.stabilize.Stabilizer` on the working image (warped onto the reference)."""

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        o = dict(opts)
        where = f"{ctx.camera}.stabilize"
        mode = _opt(o, "mode", "homography", str, where)
        max_corners = _opt(o, "max_corners", 400, int, where)
        min_inliers = _opt(o, "min_inliers", 30, int, where)
        _done(o, where)
        w, h = ctx.work_wh
        cam = PinholeCamera(
            np.diag([w / ctx.model.width, h / ctx.model.height, 1.0]) @ ctx.model.K, (w, h)
        )
        self.stabilizer = Stabilizer(
            mode=mode, camera=cam, mask=ctx.plane_mask, max_corners=max_corners,
            min_inliers=min_inliers, warp=False,
        )  # fmt: skip

    def __call__(self, state: FrameState) -> FrameState:
        src = state.image
        grey = src if src.ndim == 2 else cv2.cvtColor(src, cv2.COLOR_RGB2GRAY)
        out = self.stabilizer.update(grey)  # the map only: the frame itself is warped here
        state.stabilized_ok = out.ok
        hmat = out.ref_from_frame
        if not np.allclose(hmat, np.eye(3), atol=1e-9):
            h, w = src.shape[:2]
            state.image = cv2.warpPerspective(src, hmat, (w, h), flags=cv2.INTER_LINEAR,
                                              borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        return state


class Foreground:
    """Foreground mask: ``gaussian`` (running Gaussian, °C on thermal), ``mog2``, ``knn``.

    Options: ``method``; gaussian: ``k_sigma`` (threshold in σ), ``min_delta`` (least
    difference: °C on thermal, grey levels 0–255 on visible), ``alpha`` (learning rate of
    background pixels), ``alpha_foreground`` (of foreground pixels: how fast a parked object
    fades in), ``shadows`` (visible: drop pixels darker by a constant factor with the
    background's texture), ``polarity`` (``warm``: only pixels above the background — the
    thermal default: people and engines are warm, and ground revealed behind a cold object
    is no object; ``cold``; ``both``: the visible default), ``border_px`` (6: the image
    border the stabiliser's warp fills is never foreground), ``warmup_frames`` (1),
    ``reset_fraction`` (0.3: more of the image foreground than this is a change of light,
    the model starts over from the frame);
    mog2 / knn: ``history``, ``threshold``, ``shadows``.
    """

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        o = dict(opts)
        where = f"{ctx.camera}.foreground"
        self.method = _opt(o, "method", "gaussian", str, where)
        self.thermal = ctx.kind == "thermal"
        if self.method == "gaussian":
            self.k = _opt(o, "k_sigma", 4.0, float, where)
            self.min_delta = _opt(o, "min_delta", 1.5 if self.thermal else 12.0, float, where)
            self.alpha = _opt(o, "alpha", 0.02, float, where)
            self.alpha_fg = _opt(o, "alpha_foreground", 0.0005, float, where)
            self.shadows = _opt(o, "shadows", not self.thermal, bool, where)
            self.warmup = _opt(o, "warmup_frames", 1, int, where)
            self.polarity = _opt(o, "polarity", "warm" if self.thermal else "both", str, where)
            if self.polarity not in ("warm", "cold", "both"):
                raise InvalidInputError(f"{where}.polarity must be warm, cold or both")
            self.border = round(_opt(o, "border_px", 6.0, float, where) * ctx.scale)
            self.reset_fraction = _opt(o, "reset_fraction", 0.3, float, where)
            self.resets = 0
            self._mean: np.ndarray | None = None
            self._last: np.ndarray | None = None
            self._var: np.ndarray | None = None
            self._n = 0
        elif self.method in ("mog2", "knn"):
            history = _opt(o, "history", 300, int, where)
            thr = _opt(o, "threshold", 16.0 if self.method == "mog2" else 400.0, float, where)
            self.shadows = _opt(o, "shadows", not self.thermal, bool, where)
            self.model: Any
            if self.method == "mog2":
                self.model = cv2.createBackgroundSubtractorMOG2(history, thr, self.shadows)
            else:
                self.model = cv2.createBackgroundSubtractorKNN(history, thr, self.shadows)
        else:
            raise InvalidInputError(
                f"{where}.method must be gaussian, mog2 or knn, got {self.method!r}"
            )
        _done(o, where)

    def _grey(self, state: FrameState) -> np.ndarray:
        img = state.image
        if self.thermal:
            return np.asarray(img, np.float32)
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        if img.dtype == np.uint16:  # hdr linear: log-ish to 0..255 (contrast 10^4:1)
            return (np.log2(img.astype(np.float32) + 16.0) * (255.0 / 16.0)).astype(np.float32)
        return img.astype(np.float32)

    def __call__(self, state: FrameState) -> FrameState:
        if self.method != "gaussian":
            if state.priming:
                return state
            img = state.image
            if img.dtype == np.uint16:
                img = np.clip(self._grey(state), 0, 255).astype(np.uint8)
            mask = self.model.apply(img)
            state.mask = np.where(mask == 255, 255, 0).astype(np.uint8)  # 127 = shadow
            return state
        x = self._grey(state)
        self._last = x
        if self.thermal:
            state.celsius = x
        if self._mean is None or self._mean.shape != x.shape:
            self._mean = x.copy()
            self._var = np.full_like(x, (self.min_delta / self.k) ** 2)
            self._n = 0
        assert self._var is not None
        d = x - self._mean
        thr2 = np.maximum(self.k * self.k * self._var, self.min_delta * self.min_delta)
        fg = d * d > thr2
        if self.polarity == "warm":
            fg &= d > 0
        elif self.polarity == "cold":
            fg &= d < 0
        if self.border > 0:  # the warp's replicated edges are no objects
            b = self.border
            fg[:b], fg[-b:], fg[:, :b], fg[:, -b:] = False, False, False, False
        if self.shadows and not self.thermal:
            fg &= ~self._shadow(x, d)
        self._n += 1
        if state.priming or self._n <= self.warmup:
            fg[:] = False
        elif fg.mean() > self.reset_fraction:  # the light changed (night, clouds): start over
            self._mean, self._var = x.copy(), np.full_like(x, (self.min_delta / self.k) ** 2)
            self.resets += 1
            fg[:] = False
        state.grey, state.background = x, self._mean.copy()
        state.absorb = self._absorb
        a = np.where(fg, np.float32(self.alpha_fg), np.float32(self.alpha))
        self._mean += a * d
        self._var += a * (d * d - self._var)
        state.mask = fg.astype(np.uint8) * 255
        return state

    def _absorb(self, region: np.ndarray, box: tuple[int, int, int, int]) -> None:
        """Take ``region`` (bool, the box's size) of the last frame into the background."""
        if self._mean is None or self._last is None:
            return
        x0, y0, x1, y1 = box
        self._mean[y0:y1, x0:x1][region] = self._last[y0:y1, x0:x1][region]

    def _shadow(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Shadow pixels: darker than the background by a locally constant factor.

        A shadow keeps the ground's texture, so the ratio frame / background is flat over
        5 × 5 px and in [0.3, 0.95]; a dark object over textured ground is not.
        """
        assert self._mean is not None
        # a background of -1 (a dark pixel the model has pushed below zero) divides by zero:
        # its inf / NaN ratio is no shadow by the comparisons below, without a warning
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = (x + 1.0) / (self._mean + 1.0)
            mean_r = cv2.blur(ratio, (5, 5))
            var_r = cv2.blur(ratio * ratio, (5, 5)) - mean_r * mean_r
            return (d < 0) & (ratio > 0.3) & (ratio < 0.95) & (var_r < 0.004)


class Blobs:
    """Connected components of the mask → blobs (size gates, split blobs merged).

    Options: ``open_px`` / ``close_px`` (morphology kernel sizes at full resolution),
    ``min_area_px`` / ``max_area_fraction`` (size gates, full-resolution pixels / fraction of
    the image), ``merge_gap_px`` (split parts of one object: boxes overlapping in columns by
    half the narrower and at most this far apart in rows), ``ghost_ratio`` (0.5; 0 = off).

    Ghosts: an object that was in the background model and has left (a car parked at start
    that drives away, a person who walked on) leaves a blob where the *background* differs
    from its surroundings but the frame does not. A blob whose contrast to the ring around it
    is below ``ghost_ratio`` × that contrast in the background model is a ghost: it is
    dropped and taken into the background at once (foreground models that keep their
    background, i.e. ``gaussian``).
    """

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        o = dict(opts)
        where = f"{ctx.camera}.blobs"
        s = ctx.scale
        self.open_px = max(1, round(_opt(o, "open_px", 3, int, where) * s))
        self.close_px = max(1, round(_opt(o, "close_px", 5, int, where) * s))
        self.min_area = max(1.0, _opt(o, "min_area_px", 20.0, float, where) * s * s)
        self.max_fraction = _opt(o, "max_area_fraction", 0.25, float, where)
        self.merge_gap = _opt(o, "merge_gap_px", 12.0, float, where) * s
        self.ghost_ratio = _opt(o, "ghost_ratio", 0.5, float, where)
        _done(o, where)

    def __call__(self, state: FrameState) -> FrameState:
        if state.mask is None:
            raise InvalidInputError("the blobs step needs a foreground step before it")
        m = state.mask
        if self.open_px > 1:
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((self.open_px, self.open_px), np.uint8))
        if self.close_px > 1:
            m = cv2.morphologyEx(
                m, cv2.MORPH_CLOSE, np.ones((self.close_px, self.close_px), np.uint8)
            )
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        state.labels = labels
        h, w = m.shape
        parts: list[tuple[int, int, int, int, int, list[int]]] = []
        for i in range(1, n):
            x, y, bw, bh, area = (int(v) for v in stats[i])
            if area >= max(2, 0.3 * self.min_area):
                parts.append((x, y, x + bw, y + bh, area, [i]))
        merged = True
        while merged and len(parts) > 1:
            merged = False
            for a in range(len(parts)):
                for b in range(a + 1, len(parts)):
                    pa, pb = parts[a], parts[b]
                    ov = min(pa[2], pb[2]) - max(pa[0], pb[0])
                    narrow = min(pa[2] - pa[0], pb[2] - pb[0])
                    gap = max(pa[1], pb[1]) - min(pa[3], pb[3])
                    if ov >= 0.5 * narrow and gap <= self.merge_gap:
                        parts[a] = (min(pa[0], pb[0]), min(pa[1], pb[1]), max(pa[2], pb[2]),
                                    max(pa[3], pb[3]), pa[4] + pb[4], pa[5] + pb[5])  # fmt: skip
                        del parts[b]
                        merged = True
                        break
                if merged:
                    break
        blobs = [
            Blob((p[0], p[1], p[2], p[3]), tuple(p[5]), p[4])
            for p in parts
            if self.min_area <= p[4] <= self.max_fraction * h * w
        ]
        if self.ghost_ratio > 0 and state.background is not None and state.grey is not None:
            kept: list[Blob] = []
            for blob in blobs:
                if self._ghost(state, blob, labels):
                    state.ghosts += 1
                else:
                    kept.append(blob)
            blobs = kept
        state.blobs = blobs
        return state

    def _ghost(self, state: FrameState, b: Blob, labels: np.ndarray) -> bool:
        assert state.grey is not None and state.background is not None
        h, w = labels.shape
        pad = 3
        x0, y0 = max(b.box[0] - pad, 0), max(b.box[1] - pad, 0)
        x1, y1 = min(b.box[2] + pad, w), min(b.box[3] + pad, h)
        inside = _member(labels[y0:y1, x0:x1], b.labels)
        ring = (
            cv2.dilate(inside.astype(np.uint8), np.ones((2 * pad + 1, 2 * pad + 1), np.uint8)) > 0
        )
        ring &= ~inside & (labels[y0:y1, x0:x1] == 0)
        if not ring.any() or not inside.any():
            return False
        cur, bg = state.grey[y0:y1, x0:x1], state.background[y0:y1, x0:x1]
        c_now = abs(float(cur[inside].mean()) - float(cur[ring].mean()))
        c_bg = abs(float(bg[inside].mean()) - float(bg[ring].mean()))
        if c_now < self.ghost_ratio * c_bg:
            if state.absorb is not None:
                state.absorb(inside, (x0, y0, x1, y1))
            return True
        return False


class RefPoint:
    """The ground contact pixel: the bottom-centre of the box, in full-size undistorted pixels."""

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        _done(dict(opts), f"{ctx.camera}.refpoint")
        self.inv_scale = 1.0 / ctx.scale

    def __call__(self, state: FrameState) -> FrameState:
        f = self.inv_scale
        for b in state.blobs:
            x0, _, x1, y1 = b.box
            # pixel centres at integer coordinates: the box's edges are x0 - 0.5 … x1 - 0.5
            # working pixels, x0·f − 0.5 … x1·f − 0.5 full-size ones
            b.ref_px = (0.5 * (x0 + x1) * f - 0.5, y1 * f - 0.5)
        return state


class Ground:
    """Reference pixels → site metres through the ground calibration, with σ and area.

    Options: ``sigma_px`` — 1-σ error of a reference pixel at full resolution (the box edge
    of a blob).
    """

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        o = dict(opts)
        where = f"{ctx.camera}.ground"
        self.sigma_px = _opt(o, "sigma_px", 1.0, float, where)
        _done(o, where)
        self.ground = ctx.ground
        self.camera = ctx.camera
        self.inv_scale = 1.0 / ctx.scale

    def __call__(self, state: FrameState) -> FrameState:
        if self.ground is None or not state.blobs:
            return state
        ref = np.array([b.ref_px for b in state.blobs], float)
        e = 1.0
        pts = np.concatenate([ref, ref + np.array([e, 0.0]), ref + np.array([0.0, -e])])
        xyz, planes = self.ground.image_to_site(self.camera, pts)
        xyz = np.asarray(xyz, float)
        n = len(ref)
        p0, pu, pv = xyz[:n], xyz[n : 2 * n], xyz[2 * n :]
        for i, b in enumerate(state.blobs):
            if not np.all(np.isfinite(p0[i])):
                continue
            ju = pu[i, :2] - p0[i, :2]
            jv = pv[i, :2] - p0[i, :2]  # one pixel up (away from the camera)
            if not (np.all(np.isfinite(ju)) and np.all(np.isfinite(jv))):
                ju = jv = np.zeros(2)
            b.xyz_m = (float(p0[i, 0]), float(p0[i, 1]), float(p0[i, 2]))
            b.plane = str(planes[i])
            b.sigma_m = float(max(self.sigma_px * math.sqrt(0.5 * (ju @ ju + jv @ jv)), 1e-3))
            det = abs(float(ju[0] * jv[1] - ju[1] * jv[0]))
            b.area_m2 = float(b.area_px * self.inv_scale**2 * det)
            nv = float(np.hypot(*jv))
            b.view_xy = (float(jv[0] / nv), float(jv[1] / nv)) if nv > 0 else None
        return state


class Temperature:
    """Mean / min / max °C over each blob's pixels (thermal cameras; others: NaN)."""

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        _done(dict(opts), f"{ctx.camera}.temperature")

    def __call__(self, state: FrameState) -> FrameState:
        img = state.celsius if state.celsius is not None else (
            state.image if state.kind == "thermal" else None
        )  # fmt: skip
        if img is None or state.labels is None:
            return state
        for b in state.blobs:
            x0, y0, x1, y1 = b.box
            sel = _member(state.labels[y0:y1, x0:x1], b.labels)
            v = img[y0:y1, x0:x1][sel]
            if v.size:
                b.temps_c = (float(v.mean()), float(v.min()), float(v.max()))
        return state


class Wgs84:
    """Site metres → WGS84 through the site anchor."""

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        _done(dict(opts), f"{ctx.camera}.wgs84")
        self.anchor = ctx.anchor

    def __call__(self, state: FrameState) -> FrameState:
        if self.anchor is None:
            return state
        located = [b for b in state.blobs if np.all(np.isfinite(b.xyz_m))]
        if located:
            lat, lon, alt = self.anchor.to_wgs84([b.xyz_m for b in located])
            for b, la, lo, al in zip(located, lat, lon, alt, strict=True):
                b.lla = (float(la), float(lo), float(al))
        return state


class Thumbnail:
    """Each blob's box, downscaled to ``thumbnail_px`` and masked by the foreground (uint8)."""

    def __init__(self, ctx: ChainContext, **opts: Any) -> None:
        o = dict(opts)
        self.px = _opt(o, "px", ctx.thumbnail_px, int, f"{ctx.camera}.thumbnail")
        _done(o, f"{ctx.camera}.thumbnail")

    def __call__(self, state: FrameState) -> FrameState:
        if state.labels is None:
            return state
        img = state.image
        if img.dtype != np.uint8:
            f = img.astype(np.float32)
            lo, hi = np.percentile(f, (1, 99))
            img = np.clip((f - lo) * (255.0 / max(hi - lo, 1e-6)), 0, 255).astype(np.uint8)
        for b in state.blobs:
            x0, y0, x1, y1 = b.box
            sel = _member(state.labels[y0:y1, x0:x1], b.labels)
            crop = img[y0:y1, x0:x1].copy()
            crop[~sel] = 0
            s = self.px / max(x1 - x0, y1 - y0)
            if s < 1:
                size = (max(1, round((x1 - x0) * s)), max(1, round((y1 - y0) * s)))
                crop = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
            b.thumbnail = crop
        return state


StepFactory = Callable[..., Step]

#: The step registry: name in the YAML → class ``(ctx, **options)``.
STEPS: dict[str, StepFactory] = {
    "undistort": Undistort,
    "stabilize": Stabilize,
    "foreground": Foreground,
    "blobs": Blobs,
    "refpoint": RefPoint,
    "ground": Ground,
    "temperature": Temperature,
    "wgs84": Wgs84,
    "thumbnail": Thumbnail,
}


def register_step(name: str, factory: StepFactory) -> None:
    """Add (or replace) a step under ``name``: ``factory(ctx: ChainContext, **options)``."""
    if not isinstance(name, str) or not name.isidentifier():
        raise InvalidInputError(f"a step name must be an identifier, got {name!r}")
    STEPS[name] = factory
