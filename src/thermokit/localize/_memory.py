"""Each track's measured size, remembered: positions for boxes whose feet are hidden.

When a tracked person's feet are visible the :class:`~thermokit.localize.Localizer` measures
the position on the ground and, from it, the person's height (top ray) and body width (the
box's angular width times the range). :class:`HeightMemory` keeps a robust running estimate of
both per track (median of the last ``window`` measurements, spread from the median absolute
deviation; refreshed every 5 measurements). When the feet are later hidden — behind the car
body, at the panorama's lower edge, behind another object or person — the box is localised
from what is remembered instead of the 1.7 m prior:

- the head plane at the remembered height (the Localizer with ``height_m``), and
- the range at which the remembered width subtends the box's angular width,

fused by their variances (the head plane is ill-conditioned when the head is near the rig's
height; the width is not), and bounded by the box's bottom ray as the Localizer does.

Hidden feet the valid mask does not know about (another car, another person in front) are
found from the width: a box whose ground position makes the person much wider than remembered
(``occlusion_ratio``) stands on a false "ground contact". A wide box may also be two people
merged into one, whose bottom is on the ground: of the two explanations the one whose range
continues the track's last range is taken.

Tracks never seen whole use the priors — the Localizer's ``person_height_m`` and a body
width ``prior_width_m`` — fused the same way (``height_source`` = ``HEIGHT_PRIOR``).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError
from thermokit.detect import Detections
from thermokit.localize._localizer import (
    HEIGHT_MEASURED,
    HEIGHT_PRIOR,
    HEIGHT_REMEMBERED,
    Localizer,
)

#: 1.4826 · MAD is the standard deviation of a normal distribution.
_MAD_TO_SIGMA = 1.4826
#: A track's estimate is recomputed after this many new measurements (once it has
#: 2 · min_samples of them; before that after every one).
_REFRESH = 5
#: The Localizer's columns a position from memory replaces.
_CHANGED = (
    "ground_xy_m",
    "distance_m",
    "heading_rad",
    "height_m",
    "position_cov_m2",
    "position_sigma_m",
    "fallback_height",
    "height_source",
    "valid",
    "localization_status",
)


class _Sizes:
    """Measured heights and widths of one track (the last ``window``)."""

    __slots__ = ("cached", "fresh", "heights", "last_range_m", "last_time_s", "widths")

    def __init__(self, window: int) -> None:
        self.heights: deque[float] = deque(maxlen=window)
        self.widths: deque[float] = deque(maxlen=window)
        self.last_range_m = np.nan
        self.last_time_s = np.nan
        self.cached: tuple[float, float, float, float] | None = None  # estimate()
        self.fresh = 0  # measurements added since ``cached`` was computed


def _median(values: list[float]) -> float:
    a = sorted(values)
    k = len(a) // 2
    return a[k] if len(a) % 2 else 0.5 * (a[k - 1] + a[k])


def _robust(values: deque[float], floor: float) -> tuple[float, float]:
    """Median and the σ of the median (MAD-based, ≥ ``floor``).

    Plain Python: for the ≤ ``window`` values of one track it is several times faster than
    ``np.median`` (called per track and frame set).
    """
    a = list(values)
    med = _median(a)
    spread = _MAD_TO_SIGMA * _median([abs(x - med) for x in a])
    return med, float(np.hypot(spread / np.sqrt(len(a)), floor))


class HeightMemory:
    """A stage after tracking: ``update(detections, time_s) -> detections``.

    Parameters
    ----------
    localizer : Localizer
        The one that localised the detections (its panorama, rays and prior).
    window : int
        Measurements kept per track (the running estimate is their median).
    min_samples : int
        Measurements a track needs before its size is used.
    occlusion_ratio : float
        A box with visible feet whose width, at its ground range, exceeds the remembered
        width by this factor is treated as having its feet hidden (see the module notes) …
    min_excess_px : float
        … and by at least this many pixels (a far person's box is a few pixels wide).
    height_sigma_floor_m : float
        Least 1σ of a remembered height, metres (the box top's own bias between frames).
    width_sigma_floor : float
        Least relative 1σ of a remembered width.
    pixel_sigma_px : float
        1σ of a box's width in pixels.
    max_speed_mps : float
        Fastest range change a track may make, m/s (to tell a merge from an occlusion).
    forget_after_s : float
        A track not seen for this long is forgotten.
    use_width : bool
        Also range hidden-feet boxes by the remembered width (and find hidden feet the mask
        does not know from it); False: the remembered height only.
    prior_width_m : float or None
        For tracks never seen whole: a prior body width, metres, fused like a remembered one
        with the localizer's prior height (``height_source`` stays ``HEIGHT_PRIOR``); None:
        such boxes keep the localizer's position (prior height only).
    prior_width_sigma : float
        Relative 1σ of ``prior_width_m`` (people's widths and orientations vary). 0.40 m ±
        10 % was chosen on simulated drives (seeds 0 and 1 of
        ``benchmarks/bench_panotherm_metric.py``) over no prior width and ± 15 %.

    Notes
    -----
    Reads ``xyxy``, ``tracker_id`` and the Localizer's columns (``ground_xy_m``,
    ``height_m``, ``height_source``, ``valid`` …; ``coasted`` rows are passed through).
    Changes the rows it localises from memory: ``ground_xy_m``, ``distance_m``,
    ``heading_rad``, ``height_m`` (the remembered height), ``position_cov_m2``,
    ``position_sigma_m``, ``fallback_height`` True, ``height_source`` =
    ``HEIGHT_REMEMBERED``, ``valid`` and ``localization_status``. Adds ``width_m`` (N,)
    (the body width the box implies at its range, NaN where not localised) and
    ``feet_occluded`` (N,) bool (hidden feet found from the width).
    """

    def __init__(
        self,
        localizer: Localizer,
        *,
        window: int = 40,
        min_samples: int = 3,
        occlusion_ratio: float = 1.25,
        height_sigma_floor_m: float = 0.01,
        width_sigma_floor: float = 0.02,
        pixel_sigma_px: float = 0.5,
        max_speed_mps: float = 3.0,
        min_excess_px: float = 2.0,
        forget_after_s: float = 30.0,
        use_width: bool = True,
        prior_width_m: float | None = 0.40,
        prior_width_sigma: float = 0.10,
    ) -> None:
        if not isinstance(localizer, Localizer):
            raise InvalidInputError(
                f"localizer must be a thermokit.localize.Localizer, got {type(localizer).__name__}"
            )
        if int(window) < 1 or int(min_samples) < 1 or int(min_samples) > int(window):
            raise InvalidInputError(
                f"need 1 <= min_samples <= window, got min_samples={min_samples}, window={window}"
            )
        self.localizer = localizer
        self.window = int(window)
        self.min_samples = int(min_samples)
        self.occlusion_ratio = check_positive(occlusion_ratio, "occlusion_ratio")
        if self.occlusion_ratio <= 1.0:
            raise InvalidInputError(f"occlusion_ratio must be > 1, got {occlusion_ratio}")
        self.height_sigma_floor_m = check_positive(height_sigma_floor_m, "height_sigma_floor_m")
        self.width_sigma_floor = check_positive(width_sigma_floor, "width_sigma_floor")
        self.pixel_sigma_px = check_positive(pixel_sigma_px, "pixel_sigma_px")
        self.max_speed_mps = check_positive(max_speed_mps, "max_speed_mps")
        self.min_excess_px = check_positive(min_excess_px, "min_excess_px")
        self.use_width = bool(use_width)
        self.prior_width_m = (
            None if prior_width_m is None else check_positive(prior_width_m, "prior_width_m")
        )
        self.prior_width_sigma = check_positive(prior_width_sigma, "prior_width_sigma")
        self.forget_after_s = check_positive(forget_after_s, "forget_after_s")
        self._rad_per_px = 2 * np.pi / localizer.camera.width
        self._origin_xy = localizer.vehicle_from_rig[:2, 3].copy()
        self.reset()

    def reset(self) -> None:
        """Forget every track."""
        self._tracks: dict[int, _Sizes] = {}

    def estimate(self, track_id: int) -> tuple[float, float, float, float] | None:
        """``(height_m, height_sigma_m, width_m, width_sigma_m)`` of a track, None if unknown."""
        sizes = self._tracks.get(int(track_id))
        if sizes is None or len(sizes.heights) < self.min_samples:
            return None
        if sizes.cached is None:
            sizes.fresh = 0
            h, hs = _robust(sizes.heights, self.height_sigma_floor_m)
            w, ws = _robust(sizes.widths, 0.0)
            sizes.cached = (h, hs, w, float(np.hypot(ws, self.width_sigma_floor * w)))
        return sizes.cached

    def _origins(self, xyxy: np.ndarray) -> np.ndarray:
        """(N, 2) vehicle-frame xy of each box's bottom-centre ray origin (its camera)."""
        if not len(xyxy):
            return np.zeros((0, 2))
        u = np.mod((xyxy[:, 0] + xyxy[:, 2]) / 2.0, self.localizer.camera.width)
        v = np.clip(xyxy[:, 3], -0.5, self.localizer.camera.height - 0.5)
        o, _ = self.localizer._rays_cached(np.stack([u, v], axis=1).astype(np.float64))
        return o[:, :2]

    def _widths(self, xyxy: np.ndarray, range_m: np.ndarray) -> np.ndarray:
        half = 0.5 * (xyxy[:, 2] - xyxy[:, 0]).astype(np.float64) * self._rad_per_px
        return 2.0 * range_m * np.tan(np.minimum(half, 1.5))

    def update(self, detections: Detections, time_s: float) -> Detections:
        """Remember the sizes of tracks with visible feet; localise hidden feet from memory.

        Parameters
        ----------
        detections : Detections
            Tracked detections (``tracker_id`` ≥ 0 are tracks) with the Localizer's columns.
        time_s : float
            Their time, seconds.

        Returns
        -------
        Detections
            The same rows; see the class notes for the columns changed and added.

        Raises
        ------
        InvalidInputError
            Not Detections, the Localizer's columns missing, or a non-finite time.
        """
        if not isinstance(detections, Detections):
            raise InvalidInputError(
                f"update() takes thermokit.detect.Detections, got {type(detections).__name__}"
            )
        t = float(time_s)
        if not np.isfinite(t):
            raise InvalidInputError(f"time_s must be finite, got {time_s}")
        data = detections.data
        missing = [
            k for k in ("ground_xy_m", "height_m", "height_source", "valid") if k not in data
        ]
        if missing:
            raise InvalidInputError(
                f"detections lack the Localizer's columns {missing}: run Localizer.update first"
            )
        self._forget(t)
        n = len(detections)
        xy = data["ground_xy_m"]
        origin = self._origins(detections.xyxy)  # the bottom rays' camera centres
        range_m = np.hypot(xy[:, 0] - origin[:, 0], xy[:, 1] - origin[:, 1])
        width = self._widths(detections.xyxy, range_m)
        ids = detections.tracker_id
        coasted = data.get("coasted", np.zeros(n, bool))
        tracked = ids >= 0
        measured = tracked & data["valid"] & (data["height_source"] == HEIGHT_MEASURED)
        hidden = tracked & (data["height_source"] != HEIGHT_MEASURED)
        seen = measured & ~coasted  # a coasted row's box is a prediction: not measured
        known = np.array([self.estimate(int(i)) is not None for i in ids], bool)
        occluded = np.zeros(n, bool)
        width_px = (detections.xyxy[:, 2] - detections.xyxy[:, 0]).astype(np.float64)
        for i in np.flatnonzero(measured & known & self.use_width):
            _, _, w_mem, _ = self.estimate(int(ids[i]))  # type: ignore[misc]
            # the remembered width at this box's ground range, in pixels
            expected_px = width_px[i] * w_mem / width[i]
            excess = width_px[i] - expected_px
            occluded[i] = excess > max(
                (self.occlusion_ratio - 1.0) * expected_px, self.min_excess_px
            )
        redo = (hidden | occluded) & known
        if self.prior_width_m is not None and self.use_width:
            redo |= hidden & ~known
        out = dict(data)
        if redo.any():  # the columns _from_memory changes, copied (the input stays as it was)
            for key in _CHANGED:
                if key in out:
                    out[key] = out[key].copy()
        out["width_m"] = np.where(measured, width, np.nan)
        out["feet_occluded"] = np.zeros(n, bool)
        if redo.any():
            self._from_memory(detections, out, np.flatnonzero(redo), occluded, range_m, t)
        for i in np.flatnonzero(seen & ~occluded):
            h = float(data["height_m"][i])
            sizes = self._tracks.setdefault(int(ids[i]), _Sizes(self.window))
            if np.isfinite(h) and np.isfinite(width[i]):
                sizes.heights.append(h)
                sizes.widths.append(float(width[i]))
                sizes.fresh += 1
                # the running median moves slowly: refreshed every few measurements
                if sizes.cached is not None and (
                    sizes.fresh >= _REFRESH or len(sizes.heights) < 2 * self.min_samples
                ):
                    sizes.cached = None
        for i in np.flatnonzero(tracked & ~coasted & out["valid"]):
            sizes = self._tracks.setdefault(int(ids[i]), _Sizes(self.window))
            p = out["ground_xy_m"][i]
            sizes.last_range_m = float(np.hypot(*(p - origin[i])))
            sizes.last_time_s = t
        return Detections(detections.xyxy, detections.confidence, detections.class_id, ids, out)

    def _from_memory(
        self,
        dets: Detections,
        out: dict[str, np.ndarray],
        rows: np.ndarray,
        occluded: np.ndarray,
        range_m: np.ndarray,
        t: float,
    ) -> None:
        """Localise ``rows`` from their tracks' remembered height and width (in place)."""
        loc = self.localizer
        prior = (
            loc.person_height_m,
            loc.person_height_sigma_m,
            self.prior_width_m or np.nan,
            (self.prior_width_m or np.nan) * self.prior_width_sigma,
        )
        ests = [self.estimate(int(i)) for i in dets.tracker_id[rows]]
        remembered = np.array([e is not None for e in ests], bool)
        est = np.array([prior if e is None else e for e in ests], np.float64).reshape(-1, 4)
        h_mem, h_sig, w_mem, w_sig = est.T
        xyxy = dets.xyxy[rows].astype(np.float64)
        cols = self.localizer.localize(
            xyxy, height_m=h_mem, height_sigma_m=h_sig, feet_hidden=np.ones(len(rows), bool)
        )
        # range from the width: the remembered width subtends the box's angular width
        u = np.mod((xyxy[:, 0] + xyxy[:, 2]) / 2, loc.camera.width)
        o, d = loc._rays_cached(np.stack([u, xyxy[:, 3]], axis=1))
        origin = o[:, :2]
        horiz = d[:, :2] / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
        half = np.minimum(0.5 * (xyxy[:, 2] - xyxy[:, 0]) * self._rad_per_px, 1.5)
        r_w = w_mem / (2.0 * np.tan(np.maximum(half, 1e-6)))
        rel_w = np.hypot(
            w_sig / w_mem, self.pixel_sigma_px / np.maximum(xyxy[:, 2] - xyxy[:, 0], 1)
        )
        var_w = (r_w * rel_w) ** 2
        xy_h, cov_h = cols["ground_xy_m"], cols["position_cov_m2"]
        ok_h = cols["valid"]
        with np.errstate(invalid="ignore", divide="ignore"):
            r_h = np.hypot(xy_h[:, 0] - origin[:, 0], xy_h[:, 1] - origin[:, 1])
            # the head plane's variance along the line of sight
            var_h = np.einsum("ni,nij,nj->n", horiz, cov_h, horiz)
            w_h = np.where(ok_h & np.isfinite(var_h) & (var_h > 0), 1.0 / var_h, 0.0)
            w_w = 1.0 / var_w if self.use_width else np.zeros(len(rows))
            r = (w_h * np.nan_to_num(r_h) + w_w * r_w) / (w_h + w_w)
            var_r = 1.0 / (w_h + w_w)
        # the hidden feet lie below the bottom ray: no farther than its ground point
        bound = np.where(occluded[rows], range_m[rows], np.nan)
        reach = self._reach(o, d)
        bound = np.fmin(bound, reach)
        r = np.where(np.isfinite(bound), np.minimum(r, bound), r)
        # a wide box with visible feet: an occlusion, or a merge whose bottom is the ground
        for k, i in enumerate(rows):
            if not occluded[i]:
                continue
            sizes = self._tracks.get(int(dets.tracker_id[i]))
            if sizes is None or not np.isfinite(sizes.last_range_m):
                continue
            allowed = self.max_speed_mps * max(t - sizes.last_time_s, 1e-3)
            if abs(range_m[i] - sizes.last_range_m) <= max(allowed, abs(r[k] - sizes.last_range_m)):
                r[k] = np.nan  # the ground contact continues the track: keep it (a merge)
        take = np.isfinite(r)
        xy = origin + r[:, None] * horiz
        # covariance: the range's along the line of sight, the azimuth's across it
        across = np.stack([-horiz[:, 1], horiz[:, 0]], axis=1)
        var_az = (r * self.pixel_sigma_px * self._rad_per_px) ** 2
        cov = (
            var_r[:, None, None] * horiz[:, :, None] * horiz[:, None, :]
            + var_az[:, None, None] * across[:, :, None] * across[:, None, :]
        )
        sel = rows[take]
        out["ground_xy_m"][sel] = xy[take]
        out["distance_m"][sel] = np.hypot(xy[take, 0], xy[take, 1])
        out["heading_rad"][sel] = np.arctan2(xy[take, 1], xy[take, 0])
        out["height_m"][sel] = h_mem[take]
        if "position_cov_m2" in out:
            out["position_cov_m2"][sel] = cov[take]
        if "position_sigma_m" in out:
            out["position_sigma_m"][sel] = np.sqrt(cov[take, 0, 0] + cov[take, 1, 1])
        out["fallback_height"][sel] = True
        out["height_source"][sel] = np.where(remembered[take], HEIGHT_REMEMBERED, HEIGHT_PRIOR)
        out["valid"][sel] = True
        if "localization_status" in out:
            out["localization_status"][sel] = 0
        out["feet_occluded"][sel] = occluded[sel]

    def _reach(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Range (M,) where bottom rays (origins, directions) meet the ground (+ body radius)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(d[:, 2] < -1e-9, -o[:, 2] / d[:, 2], np.nan)
        return s * np.hypot(d[:, 0], d[:, 1]) + self.localizer.body_radius_m

    def _forget(self, t: float) -> None:
        stale = [
            k
            for k, v in self._tracks.items()
            if np.isfinite(v.last_time_s) and t - v.last_time_s > self.forget_after_s
        ]
        for k in stale:
            del self._tracks[k]
