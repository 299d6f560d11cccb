"""The fusion stage: observations of all cameras → tracked, classified objects → rule events.

Per frame set (:meth:`Fusion.update`):

1. **Association across cameras.** Observations with a ground position are grouped into
   objects camera by camera (in the order the cameras are configured): each camera's
   observations are assigned to the objects built so far (``scipy`` Hungarian) on the
   squared distance over the combined variance ``σ_a² + σ_b² + model_sigma_m²``, gated at the
   chi-square quantile ``gate_probability`` and at ``gate_m`` metres; unassigned ones start
   objects. An object's position is the inverse-variance mean of its observations.
2. **Tracking.** :class:`thermokit.track.GroundTracker` (constant velocity, gated Mahalanobis
   assignment with each object's σ) gives every object a stable id; each track is joined
   back to the object it was corrected with. A car whose detections stop while it stands
   (absorbed into a background model) is kept parked for ``park_s``; a new track starting
   where it stands takes its id back.
3. **Attributes and class.** Area (the largest of the cameras' ground-projected blob
   areas), temperatures (thermal cameras), boxes per camera — cameras that missed the object
   get a box estimated through the ground frame (``site_to_image`` of the detected box's
   bottom corners, height scaled from the detecting camera) — and the class by
   :func:`classify` on the track's running medians.
4. **Footprint.** The bottom-centre of a box is the object's near edge; its footprint centre
   lies half the object's depth further along the viewing direction: for objects at a track
   classified car ``L/2·|cos θ| + W/2·|sin θ|``, for others ``person_ref_offset_m`` (see
   :class:`FusionConfig`), applied before tracking.
5. **Rules.** :class:`thermokit.fusion.RuleSet` on the tracks (coasting ones at their last
   observed position) → events with WGS84.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from thermokit._errors import InvalidInputError
from thermokit.fusion._config import FusionConfig
from thermokit.fusion._geo import SiteAnchor
from thermokit.fusion._rules import RuleSet
from thermokit.fusion._types import Observation, Ooi
from thermokit.rules import Event
from thermokit.thermal import FrameInfo
from thermokit.track import GroundTracker, Tracks, TrackState

_HISTORY = 25  # frame sets of attributes kept per track for the running medians


class SiteToImage(Protocol):
    """What the fusion needs of a ground calibration (``thermokit.calib.GroundCalibration``)."""

    def site_to_image(self, camera: str, xyz_m: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class ImageToSite(Protocol):
    """A ground calibration that also maps pixels to site metres."""

    def image_to_site(self, camera: str, pts_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


def classify(area_m2: float, speed_mps: float, temp_mean_c: float, cfg: FusionConfig) -> str:
    """The class of an object from its (median) attributes — the rule, in order.

    1. ``car`` if the ground-projected area ≥ ``car_min_area_m2`` or the speed ≥
       ``car_min_speed_mps`` (people walk below it);
    2. ``unknown`` if the area is unknown (NaN);
    3. ``debris`` if the area < ``person_min_area_m2`` (too small for a person);
    4. ``person`` if a thermal camera saw it at ≥ ``warm_c`` (a body);
    5. ``unknown`` if no thermal camera saw it (NaN temperature: a person is warm, and a
       thermal camera sees people wherever the visible ones do — a small blob only the
       visible cameras see is a shadow, a reflection, a part of a car);
    6. ``debris`` otherwise (a small object at ambient temperature).

    Examples
    --------
    >>> cfg = FusionConfig()
    >>> classify(9.0, 0.0, 12.0, cfg), classify(1.2, 1.3, 31.0, cfg), classify(1.0, 0.0, 9.0, cfg)
    ('car', 'person', 'debris')
    >>> classify(1.2, 1.3, float("nan"), cfg)
    'unknown'
    """
    if (math.isfinite(area_m2) and area_m2 >= cfg.car_min_area_m2) or (
        math.isfinite(speed_mps) and speed_mps >= cfg.car_min_speed_mps
    ):
        return "car"
    if not math.isfinite(area_m2):
        return "unknown"
    if area_m2 < cfg.person_min_area_m2:
        return "debris"
    if not math.isfinite(temp_mean_c):
        return "unknown"
    if temp_mean_c >= cfg.warm_c:
        return "person"
    return "debris"


@dataclass
class _Object:
    """One object of this frame set: the observations of the cameras that saw it."""

    obs: list[Observation]
    xy: np.ndarray  # (2,) fused ground position
    z: float
    sigma: float

    @classmethod
    def of(cls, obs: list[Observation]) -> _Object:
        xyz = np.array([o.xyz_m for o in obs], float)
        w = np.array([1.0 / o.sigma_m**2 for o in obs])
        mean = (w[:, None] * xyz).sum(0) / w.sum()
        return cls(obs, mean[:2], float(mean[2]), float(1.0 / math.sqrt(w.sum())))


@dataclass
class _TrackInfo:
    first_t: float
    last_seen_t: float
    xyz: np.ndarray
    start_xy: np.ndarray
    area: deque[float] = field(default_factory=lambda: deque(maxlen=_HISTORY))
    temp: deque[float] = field(default_factory=lambda: deque(maxlen=_HISTORY))
    tmin: float = math.nan
    tmax: float = math.nan
    cls: str = "unknown"
    heading: np.ndarray | None = None
    boxes: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    estimated: tuple[str, ...] = ()
    cameras: tuple[str, ...] = ()
    thumbnails: dict[str, np.ndarray] = field(default_factory=dict)
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    sigma: float = math.nan


@dataclass
class _Parked:
    info: _TrackInfo
    since_t: float
    limbo: bool = False  # a lost object waiting to be re-acquired, not a parked car


class Fusion:
    """The fusion stage (see the module docstring).

    Parameters
    ----------
    cameras : camera ids in association order (observations of others are an error)
    config : FusionConfig
    rules : RuleSet (zones, positions) or None for none
    anchor : the site anchor for WGS84 (None: lat / lon are NaN)
    ground : camera id → an object with ``site_to_image(camera, xyz_m)`` (the ground
        calibration), for the boxes of cameras that missed an object; cameras without one
        get no estimated box

    Attributes
    ----------
    stats : dict[str, int]
        ``frame_sets``, ``observations``, ``unlocated`` (observations without a ground
        position, ignored), ``objects`` (distinct ids reported), ``events``.
    """

    def __init__(
        self,
        cameras: Sequence[str],
        config: FusionConfig | None = None,
        rules: RuleSet | None = None,
        anchor: SiteAnchor | None = None,
        ground: Mapping[str, SiteToImage] | None = None,
    ) -> None:
        if not cameras:
            raise InvalidInputError("Fusion needs at least one camera id")
        self.cameras = tuple(cameras)
        self.config = config or FusionConfig()
        self.rules = rules if rules is not None else RuleSet()
        self.anchor = anchor
        self.ground = dict(ground or {})
        c = self.config
        self.tracker = GroundTracker(
            measurement_std_m=0.3,
            accel_std_mps2=c.accel_std_mps2,
            confirm_hits=c.confirm_hits,
            max_misses=c.max_misses,
            history_length=0,
        )
        self._gate_d2 = float(chi2.ppf(c.gate_probability, df=2))
        self._info: dict[int, _TrackInfo] = {}  # output id → info
        self._alias: dict[int, int] = {}  # tracker id → output id
        self._parked: dict[int, _Parked] = {}
        self._silent: set[int] = set()  # ended tracks whose end is no leave (fragments)
        self._prev_t: float | None = None
        self._frames = 0
        self._reported: set[int] = set()
        # class, last-seen time and height of every id ever reported: a leave of a track that
        # ended is dated and classed by them
        self._gone_classes: dict[int, str] = {}
        self._gone_seen: dict[int, float] = {}
        self._gone_z: dict[int, float] = {}
        self.stats = {"frame_sets": 0, "observations": 0, "unlocated": 0, "objects": 0, "events": 0}

    # -- association ------------------------------------------------------------------
    def _associate(self, observations: Mapping[str, Sequence[Observation]]) -> list[_Object]:
        objects: list[_Object] = []
        m2 = self.config.model_sigma_m**2
        for cam in self.cameras:
            obs = [o for o in observations.get(cam, ()) if np.all(np.isfinite(o.xyz_m))]
            if not obs:
                continue
            if not objects:
                objects = [_Object.of([o]) for o in obs]
                continue
            oxy = np.array([o.xyz_m[:2] for o in obs])
            osig = np.array([o.sigma_m for o in obs])
            cxy = np.array([ob.xy for ob in objects])
            csig = np.array([ob.sigma for ob in objects])
            d2 = ((cxy[:, None, :] - oxy[None]) ** 2).sum(-1)
            var = csig[:, None] ** 2 + osig[None] ** 2 + m2
            cost = d2 / var
            ok = (cost <= self._gate_d2) & (d2 <= self.config.gate_m**2)
            big = 1e9
            rows, cols = linear_sum_assignment(np.where(ok, cost, big))
            used = set()
            for r, cc in zip(rows, cols, strict=True):
                if ok[r, cc]:
                    objects[r] = _Object.of([*objects[r].obs, obs[cc]])
                    used.add(int(cc))
            objects += [_Object.of([o]) for j, o in enumerate(obs) if j not in used]
        return objects

    # -- the stage ----------------------------------------------------------------------
    def update(
        self, t: float, observations: Mapping[str, Sequence[Observation]]
    ) -> tuple[list[Ooi], list[Event]]:
        """Fuse one frame set.

        Parameters
        ----------
        t : the frame set's time, seconds (non-decreasing)
        observations : camera id → that camera's observations of this frame set (a camera
            that delivered nothing may be absent or map to an empty list)

        Returns
        -------
        oois : the objects at ``t`` (confirmed tracks, coasting and parked ones included)
        events : the rule events of this update (``attributes["type"]``: arrive, leave …)
        """
        t = float(t)
        if not math.isfinite(t):
            raise InvalidInputError(f"Fusion.update: t must be finite seconds, got {t}")
        unknown = [c for c in observations if c not in self.cameras]
        if unknown:
            raise InvalidInputError(
                f"Fusion.update: observations of unknown camera(s) {unknown}; the fusion was "
                f"built for {list(self.cameras)}"
            )
        self.stats["frame_sets"] += 1
        n_obs = sum(len(v) for v in observations.values())
        self.stats["observations"] += n_obs
        objects = self._associate(observations)
        self.stats["unlocated"] += n_obs - sum(len(o.obs) for o in objects)
        if self._prev_t is not None and t > self._prev_t:
            self.rules.frame_dt_s = min(max(t - self._prev_t, 1e-3), 1.0)
            self.rules.confirm_delay_s = (self.config.confirm_hits - 1) * self.rules.frame_dt_s
        self._prev_t = t
        self._frames += 1

        # car footprint: objects near a car track's prediction move to its footprint centre
        self._car_footprints(objects)
        z = np.array([o.xy for o in objects]).reshape(-1, 2)
        sig = np.array([max(o.sigma, self.config.min_sigma_m) for o in objects])
        cov = (sig**2)[:, None, None] * np.eye(2)[None]
        tracks = self.tracker.update(
            z, FrameInfo(self._frames, t), covariances_m2=cov if len(objects) else None
        )
        matched = self._match(tracks, objects)
        alive: set[int] = set()
        oois: list[Ooi] = []
        for i in range(len(tracks)):
            tid = self._output_id(int(tracks.track_id[i]), tracks.position_xy_m[i], t)
            alive.add(tid)
            info = self._info[tid]
            info.velocity = tracks.velocity_xy_mps[i].copy()
            info.sigma = float(math.sqrt(max(np.trace(tracks.covariance[i][:2, :2]) / 2, 0.0)))
            speed = float(np.hypot(*info.velocity))
            if speed > 0.7:
                info.heading = info.velocity / speed
            ob = matched.get(i)
            if ob is not None:
                self._observe(info, ob, tracks.position_xy_m[i], t)
            else:
                info.cameras = ()
            info.cls = classify(_median(info.area), speed, _median(info.temp), self.config)
        self._car_parts(alive)
        self._park(alive, t)
        oois = [self._ooi(tid, t) for tid in sorted(alive | set(self._parked))]
        self._reported.update(o.id for o in oois)
        self.stats["objects"] = len(self._reported)
        events = self._events(oois, t, alive | set(self._parked))
        self.stats["events"] += len(events)
        return oois, events

    def _car_footprints(self, objects: list[_Object]) -> None:
        c = self.config
        if not objects:
            return
        known = list(self._info.values())
        for ob in objects:
            views = [o for o in ob.obs if o.view_xy is not None and np.all(np.isfinite(o.view_xy))]
            if not views:
                continue
            view = np.asarray(views[0].view_xy, float)
            view = view / max(float(np.hypot(*view)), 1e-9)
            # the object is the track nearest to it (its footprint centre lies beyond it)
            d = [float(np.hypot(*(ob.xy - info.xyz[:2]))) for info in known]
            k = int(np.argmin(d)) if d else -1
            if not c.car_footprint or k < 0 or d[k] > c.gate_m or known[k].cls != "car":
                ob.xy = ob.xy + c.person_ref_offset_m * view
                continue
            info = known[k]
            lateral = self._lateral_extent(views[0])
            if info.heading is None and math.isfinite(lateral):
                # a standing car: its orientation from its width across the view,
                # L·|sin θ| + W·|cos θ| = lateral (θ: heading vs view)
                th = np.linspace(0.0, 0.5 * np.pi, 46)
                fit = np.abs(c.car_length_m * np.sin(th) + c.car_width_m * np.cos(th) - lateral)
                a = float(th[int(np.argmin(fit))])
                depth = 0.5 * c.car_length_m * math.cos(a) + 0.5 * c.car_width_m * math.sin(a)
            elif info.heading is None:
                depth = 0.25 * (c.car_length_m + c.car_width_m)
            else:
                cos = abs(float(view @ info.heading))
                sin = math.sqrt(max(0.0, 1 - cos * cos))
                depth = 0.5 * c.car_length_m * cos + 0.5 * c.car_width_m * sin
            ob.xy = ob.xy + (depth - c.car_ref_offset_m) * view

    def _car_parts(self, alive: set[int]) -> None:
        """Small objects that stay next to a car are parts of it (class car).

        Not having travelled ``fragment_max_travel_m``, within ``park_gate_m`` of a car: the
        warm bonnet a thermal camera sees, a window — not a person.
        """
        c = self.config
        cars = [self._info[o] for o in alive | set(self._parked) if self._info[o].cls == "car"]
        if not cars:
            return
        for tid in alive:
            info = self._info[tid]
            if info.cls == "car" or float(np.hypot(*(info.xyz[:2] - info.start_xy))) >= (
                c.fragment_max_travel_m
            ):
                continue
            if any(
                o is not info and float(np.hypot(*(o.xyz[:2] - info.xyz[:2]))) < c.park_gate_m
                for o in cars
            ):
                info.cls = "car"

    def _lateral_extent(self, o: Observation) -> float:
        """Metres between the box's bottom corners on the ground (NaN without a mapping)."""
        g = self.ground.get(o.camera)
        if g is None or not isinstance(g, ImageToSite):
            return math.nan
        x0, _, x1, y1 = o.box_px
        try:
            xyz, _ = g.image_to_site(o.camera, np.array([[x0, y1], [x1, y1]], float))
        except Exception:
            return math.nan
        xyz = np.asarray(xyz, float)
        return float(np.hypot(*(xyz[1, :2] - xyz[0, :2]))) if np.all(np.isfinite(xyz)) else math.nan

    def _match(self, tracks: Tracks, objects: list[_Object]) -> dict[int, _Object]:
        """Track row → the object it was corrected with (tracks updated at this time)."""
        rows = np.flatnonzero(tracks.misses == 0)
        if not len(rows) or not objects:
            return {}
        oxy = np.array([o.xy for o in objects])
        d2 = ((tracks.position_xy_m[rows][:, None] - oxy[None]) ** 2).sum(-1)
        r, c = linear_sum_assignment(d2)
        return {
            int(rows[i]): objects[j]
            for i, j in zip(r, c, strict=True)
            if d2[i, j] <= self.config.gate_m**2
        }

    def _output_id(self, tracker_id: int, xy: np.ndarray, t: float) -> int:
        if tracker_id in self._alias:
            return self._alias[tracker_id]
        out = tracker_id
        # a new track where a car is parked takes the parked car's id back
        # … and a new track where a lost object would be now takes the lost one's id back
        c = self.config
        best, best_d = None, math.inf
        for pid, p in self._parked.items():
            at = p.info.xyz[:2]
            if p.limbo:
                at = at + p.info.velocity * min(t - p.info.last_seen_t, c.reacquire_s)
            d = float(np.hypot(*(at - xy)))
            if d <= (c.reacquire_gate_m if p.limbo else c.park_gate_m) and d < best_d:
                best, best_d = pid, d
        if best is not None:
            out = best
            del self._parked[best]
        else:
            out = self._fresh_id(tracker_id)
            self._info[out] = _TrackInfo(t, t, np.array([xy[0], xy[1], 0.0]), np.array(xy[:2]))
        self._alias[tracker_id] = out
        return out

    def _fresh_id(self, tracker_id: int) -> int:
        # tracker ids never recur, and a parked car keeps the id of a dead track: free
        return tracker_id

    def _observe(self, info: _TrackInfo, ob: _Object, xy: np.ndarray, t: float) -> None:
        info.last_seen_t = t
        info.xyz = np.array([xy[0], xy[1], ob.z])
        areas = [o.area_m2 for o in ob.obs if math.isfinite(o.area_m2)]
        if areas:
            info.area.append(max(areas))
        temps = [o for o in ob.obs if math.isfinite(o.temp_mean_c)]
        if temps:
            info.temp.append(float(np.mean([o.temp_mean_c for o in temps])))
            info.tmin = float(min(o.temp_min_c for o in temps))
            info.tmax = float(max(o.temp_max_c for o in temps))
        boxes = {o.camera: o.box_px for o in ob.obs}
        info.cameras = tuple(sorted(boxes))
        info.thumbnails = {o.camera: o.thumbnail for o in ob.obs if o.thumbnail is not None}
        estimated = []
        src = ob.obs[0]
        for cam in self.cameras:
            if cam in boxes or cam not in self.ground:
                continue
            box = self._estimate_box(cam, src, ob.z)
            if box is not None:
                boxes[cam] = box
                estimated.append(cam)
        info.boxes = boxes
        info.estimated = tuple(estimated)

    def _estimate_box(
        self, cam: str, src: Observation, z: float
    ) -> tuple[float, float, float, float] | None:
        """The box of ``src``'s object in ``cam``: its bottom corners through the ground."""
        src_ground = self.ground.get(src.camera)
        x0, y0, x1, y1 = src.box_px
        if src_ground is None or not isinstance(src_ground, ImageToSite):
            return None
        try:
            xyz, _ = src_ground.image_to_site(src.camera, np.array([[x0, y1], [x1, y1]]))
            uv = np.asarray(self.ground[cam].site_to_image(cam, np.asarray(xyz, float)), float)
        except Exception:
            return None
        if not np.all(np.isfinite(uv)):
            return None
        w_src = max(x1 - x0, 1e-6)
        w = float(abs(uv[1, 0] - uv[0, 0]))
        h = (y1 - y0) * w / w_src
        u0, u1 = float(min(uv[:, 0])), float(max(uv[:, 0]))
        v1 = float(np.mean(uv[:, 1]))
        return (u0, v1 - h, u1, v1)

    def _park(self, alive: set[int], t: float) -> None:
        c = self.config
        for tid, info in list(self._info.items()):
            if tid in alive or tid in self._parked:
                continue
            speed = float(np.hypot(*info.velocity))
            near_other = any(
                float(np.hypot(*(self._info[o].xyz[:2] - info.xyz[:2]))) < c.park_gate_m
                for o in (alive | set(self._parked))
                if o != tid and o in self._info
            )
            if info.cls == "car" and speed <= c.park_speed_mps and not near_other:
                self._parked[tid] = _Parked(info, t)
                continue
            moved = float(np.hypot(*(info.xyz[:2] - info.start_xy)))
            near_car = any(
                self._info[o].cls == "car"
                and float(np.hypot(*(self._info[o].xyz[:2] - info.xyz[:2]))) < c.park_gate_m
                for o in (alive | set(self._parked))
                if o != tid and o in self._info
            )
            if near_car and (info.cls == "car" or moved < c.fragment_max_travel_m):
                # a fragment or duplicate of a car that is still there: the object did not
                # leave (a person who walked to the car and vanished did)
                self._silent.add(tid)
                del self._info[tid]
            elif c.reacquire_s > 0:
                self._parked[tid] = _Parked(info, t, limbo=True)  # may be re-acquired
            else:
                del self._info[tid]
        for pid, p in list(self._parked.items()):
            if t - p.since_t > (c.reacquire_s if p.limbo else c.park_s):
                del self._parked[pid]
                self._info.pop(pid, None)

    def _ooi(self, tid: int, t: float) -> Ooi:
        info = self._info[tid]
        parked = tid in self._parked
        xyz = info.xyz
        lat = lon = alt = math.nan
        if self.anchor is not None:
            la, lo, al = self.anchor.to_wgs84(xyz[None])
            lat, lon, alt = float(la[0]), float(lo[0]), float(al[0])
        temp = _median(info.temp)
        seen_now = info.last_seen_t == t and not parked
        return Ooi(
            id=tid,
            t=t,
            cls=info.cls,
            xyz_m=(float(xyz[0]), float(xyz[1]), float(xyz[2])),
            velocity_mps=(0.0, 0.0)
            if parked
            else (float(info.velocity[0]), float(info.velocity[1])),
            sigma_m=info.sigma,
            lat_deg=lat,
            lon_deg=lon,
            alt_m=alt,
            area_m2=_median(info.area),
            temp_mean_c=temp,
            temp_min_c=info.tmin,
            temp_max_c=info.tmax,
            boxes_px=dict(info.boxes) if seen_now else {},
            estimated=info.estimated if seen_now else (),
            cameras=info.cameras if seen_now else (),
            last_seen_t=info.last_seen_t,
            thumbnails=dict(info.thumbnails) if seen_now else {},
        )

    def _events(self, oois: list[Ooi], t: float, alive: set[int]) -> list[Event]:
        n = len(oois)
        tracks = Tracks(
            t,
            np.array([o.id for o in oois], np.int64),
            np.full(n, int(TrackState.CONFIRMED), np.int8),
            np.array([o.xyz_m[:2] for o in oois], float).reshape(n, 2),
            np.array([o.velocity_mps for o in oois], float).reshape(n, 2),
            np.broadcast_to(np.eye(4), (n, 4, 4)).copy(),
            np.ones(n, np.int64),
            np.zeros(n, np.int64),
        )
        classes = {o.id: o.cls for o in oois}
        for tid, info in self._info.items():
            classes.setdefault(tid, info.cls)
        last_seen = {tid: info.last_seen_t for tid, info in self._info.items()}
        events = self.rules.update(tracks, t, self._frames, {**self._gone_classes, **classes},
                                   {**self._gone_seen, **last_seen}, alive,
                                   silent=self._silent)  # fmt: skip
        self._gone_classes.update(classes)
        self._gone_seen.update(last_seen)
        out = []
        for ev in events:
            attrs = dict(ev.attributes)
            if self.anchor is not None and ev.position_xy_m is not None:
                z = self._gone_z.get(ev.track_id, 0.0)
                la, lo, _ = self.anchor.to_wgs84([[*ev.position_xy_m, z]])
                attrs["lat"], attrs["lon"] = round(float(la[0]), 8), round(float(lo[0]), 8)
            out.append(
                Event(ev.kind, ev.time_s, ev.track_id, ev.rule, ev.position_xy_m, ev.frame, attrs)
            )
        for o in oois:
            self._gone_z[o.id] = o.xyz_m[2]
        return out


def _median(values: deque[float]) -> float:
    return float(np.median(np.asarray(values))) if len(values) else math.nan
