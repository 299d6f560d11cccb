"""The PanoTherm pipeline: frame set → panorama → people → tracks → metres → zone alerts.

:class:`PanoThermPipeline` composes the capabilities, one stage each, and owns nothing but the
glue: which pixels the detector may use in this frame set (the stitcher's validity and
per-pixel source camera, minus the vehicle's own body, minus cameras in NUC) and which
azimuth sectors are blind. Per frame set (:meth:`PanoThermPipeline.process`):

1. **stitch** — :class:`thermokit.pano.Stitcher` (raw counts → °C per camera inside); with
   the seam profile on (``seam_profile=True``, off by default) the overlap columns where a
   tracked person stood in the previous frame set are stitched at that person's distance
   (:class:`thermokit.pano.SeamRadiusProfile` from the filtered tracks, smoothed in time), so
   a person crossing a seam at 2–5 m is neither doubled nor cut, and the Localizer uses the
   rays of that geometry (:class:`thermokit.pano.ProfileRayModel`);
2. **detect** — :class:`thermokit.detect.HotSpotDetector` on the °C panorama with the frame
   set's valid mask (an ONNX detector gets the 8-bit AGC panorama; its boxes centred on
   masked pixels are dropped); a detection within 2 px of a blind area (a camera missing or
   in NUC) is cut by it and dropped;
3. **localise** — :class:`thermokit.localize.Localizer` with the stitcher's exact rays;
   detections localised on the vehicle's own footprint (warm car parts) are dropped;
4. **track** — first the ego-motion (:class:`EgoMotion`): the vehicle's yaw change since the
   previous frame set, from its yaw rate (``vehicle_signals``, ``vehicle.csv``) or from the
   panorama's own global shift, moves ByteTrack's tracks by the cyclic shift
   (:meth:`ByteTrack.translate`) and the ground filter's states by the rotation
   (:meth:`GroundFilter.rotate`), so tracks do not break in turns; then
   :class:`thermokit.track.CoastingTracker`: :class:`thermokit.track.ByteTrack`
   with ``wrap_width`` = panorama width (ids survive the seam; the metric columns travel
   with each box). When ByteTrack starts a new track for a person it lost (after a NUC
   freeze, an occlusion, a merge with a passer-by), :class:`thermokit.track.Reacquirer`
   gives it the old id; through a camera's blind spell the tracks there are shown on their
   Kalman prediction (localised by the Localizer, ``data["coasted"]`` True);
   then :class:`thermokit.localize.HeightMemory` localises the boxes whose feet are hidden
   from the height and width the track had while its feet were visible (timed under
   ``localize``), and :class:`thermokit.track.GroundFilter` filters each track's position
   in metres (constant-velocity Kalman, the Localizer's covariance as measurement noise):
   ``data["track_xy_m"]``, ``track_velocity_mps``, ``track_sigma_m``;
5. **zones** — :class:`thermokit.rules.ZoneMonitor` enter / leave events.

Robustness: a camera without a frame (dropped, stale, unplugged) leaves its sector blind in
the panorama and in :attr:`PipelineResult.blind_sectors_rad`; the first time it happens a
warning is logged (once per camera), later gaps are counted in :meth:`PanoThermPipeline.stats`.
A frame that does not fit its rig camera (size / dtype, e.g. a corrupt file) is dropped from
its set, counted and warned about once per camera.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from thermokit._check import check_rig_cameras
from thermokit._errors import CalibrationError, InvalidInputError, ThermokitError
from thermokit.apps.panotherm._alerts import default_zones
from thermokit.apps.panotherm._config import PanoThermConfig
from thermokit.apps.panotherm._defaults import (
    default_detector,
    default_tracker,
    panorama_camera_from_config,
)
from thermokit.apps.panotherm._ego import EgoMotion
from thermokit.apps.panotherm._stats import PipelineStats, StatsCounter
from thermokit.apps.panotherm._vehicle import vehicle_mask
from thermokit.camera import Rig, load_rig, load_transform
from thermokit.detect import Detections, HotSpotDetector
from thermokit.geometry import check_transform, invert_transform
from thermokit.io import VehicleSignals
from thermokit.localize import HeightMemory, Localizer
from thermokit.pano import (
    DEFAULT_PROJECTION_RADIUS_M,
    Panorama,
    ProfileRayModel,
    SeamRadiusProfile,
    Stitcher,
    panorama_camera_for_rig,
)
from thermokit.rules import Event, Zone, ZoneMonitor
from thermokit.thermal import FrameInfo, FrameSet, agc
from thermokit.track import (
    BYTETRACK_REFERENCE,
    ByteTrack,
    CoastingTracker,
    GroundFilter,
    Reacquirer,
)
from thermokit.vehicle import VehicleShape

log = logging.getLogger(__name__)

#: A detection this close to a blind area (pixels) may be cut by it: dropped.
_CUT_MARGIN_PX = 2

#: Stage names, in order, as keys of :attr:`PipelineResult.timings_s`.
STAGES = ("stitch", "detect", "localize", "track", "zones")

Sector = tuple[float, float]


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """What one frame set produced.

    Attributes
    ----------
    index : int
        The frame set's index.
    time_s : float
        The frame set's time, seconds (sensor clock).
    panorama : Panorama
        °C panorama (float32) with its validity mask and source-camera map.
    detections : Detections
        One row per confirmed track in this frame set: ``xyxy`` in panorama pixels,
        ``tracker_id`` ≥ 1, and the Localizer's ``data`` (``ground_xy_m`` (N, 2) metres in
        the vehicle frame, ``distance_m``, ``heading_rad``, ``height_m``,
        ``fallback_height``, ``height_source``, ``valid`` …; :class:`HeightMemory`'s
        ``width_m``, ``feet_occluded``) plus the detector's statistics,
        ``coasted`` (N,) bool: the track is in a blind sector (NUC, dropped camera) and
        shown on its predicted box (the detector's statistics are NaN there), and the
        filtered track (NaN without a filter or before the track's first position):
        ``track_xy_m`` (N, 2) metres, ``track_velocity_mps`` (N, 2) m/s, vehicle frame,
        ``track_sigma_m`` (N,) metres (√ of the position covariance's trace),
        ``track_cov_m2`` (N, 2, 2).
    events : tuple of thermokit.rules.Event
        Zone enter / leave events confirmed by this frame set.
    occupied : tuple of str
        Zones holding a track after this frame set.
    detector_mask : (H, W) bool
        Pixels the detector searched (read-only; shared between frame sets).
    missing_cameras, nuc_cameras : tuple of str
        Cameras without a frame / with a NUC (shutter) frame in this set.
    blind_sectors_rad : tuple of (start_rad, end_rad)
        Azimuths ``atan2(y, x)`` in the vehicle frame, counter-clockwise from start to end,
        that no present camera sees (missing cameras), seen from :attr:`rig_xy_m`.
    nuc_sectors_rad : tuple of (start_rad, end_rad)
        Azimuths the detector ignores this frame set because their camera is in NUC.
    rig_xy_m : (float, float)
        The rig's position on the vehicle, metres (apex of the sectors).
    timings_s : dict[str, float]
        Seconds spent per stage (:data:`STAGES`).
    radius_by_column : (W,) float64 or None
        The seam profile this panorama was stitched with (metres per column), None when it
        used the stitcher's radius everywhere.
    yaw_change_rad : float
        The vehicle's yaw change since the previous frame set (+ = left) the tracking
        compensated, 0 without one.
    yaw_source : str
        Where it came from: ``"vehicle"``, ``"panorama"`` or ``"none"``.
    detected : Detections or None
        The detector's boxes of this frame set (before localisation and tracking; those cut
        by a blind area already dropped).
    """

    index: int
    time_s: float
    panorama: Panorama
    detections: Detections
    events: tuple[Event, ...]
    occupied: tuple[str, ...]
    detector_mask: np.ndarray
    missing_cameras: tuple[str, ...]
    nuc_cameras: tuple[str, ...]
    blind_sectors_rad: tuple[Sector, ...]
    nuc_sectors_rad: tuple[Sector, ...]
    rig_xy_m: tuple[float, float]
    timings_s: dict[str, float] = field(default_factory=dict)
    radius_by_column: np.ndarray | None = None
    yaw_change_rad: float = 0.0
    yaw_source: str = "none"
    detected: Detections | None = None


class PanoThermPipeline:
    """PanoTherm from a configuration or from ready components.

    Parameters
    ----------
    config : PanoThermConfig, optional
        Rig and registration files, panorama, detector, tracker and zones (see
        :func:`~thermokit.apps.panotherm.load_config`). Explicit components override it.
    rig : Rig, optional
        The calibrated rig (default: ``config.rig``).
    vehicle_from_rig : (4, 4) float64, optional
        Registration of the rig on the vehicle (default: ``config.registration``).
    stitcher : Stitcher, optional
        Default: ``Stitcher(rig)`` with the config's panorama (or the rig's default one).
    detector : HotSpotDetector or callable, optional
        ``HotSpotDetector`` (gets the °C panorama and the frame set's mask) or any callable
        ``(uint8 panorama) -> Detections`` such as an :class:`~thermokit.detect.OnnxDetector`.
        Default: the config's, else :func:`default_detector`.
    tracker : ByteTrack, optional
        Default: the config's (``wrap_width`` set to the panorama width), else
        :func:`default_tracker`.
    localizer : Localizer, optional
        Default: exact stitcher rays (with the seam profile: a
        :class:`~thermokit.pano.ProfileRayModel` of the stitcher), valid mask = panorama
        minus the vehicle body.
    zones : sequence of Zone, optional
        Default: the config's, else :func:`default_zones` of ``vehicle``.
    vehicle : VehicleShape, optional
        The car's body (masked out of detection; it hides feet). Default ``VehicleShape()``.
    frame_rate_hz : float, optional
        Frame sets per second (default: ``config.sync.rate_hz``, else 27).
    enter_frames, leave_frames : int
        Zone hysteresis (:class:`ZoneMonitor`).
    reacquire : bool
        Keep a track's id when it is re-found after its sector was blind (NUC, camera down;
        :class:`thermokit.track.Reacquirer`).
    height_memory : HeightMemory or bool
        True (default): a :class:`HeightMemory` on the localizer; False: none (hidden feet
        always use the localizer's prior height).
    ground_filter : GroundFilter or bool
        True (default): ``GroundFilter()``; False: no filtered track columns.
    seam_profile : SeamRadiusProfile or bool, optional
        True: a :class:`~thermokit.pano.SeamRadiusProfile` of the stitcher; False: every
        column at the stitcher's radius. Default: the config's ``panorama.seam_profile``,
        else False — on the simulated drives (``benchmarks/bench_blindspot_tracking.py``)
        the profile about doubles the stitch stage's time while people stand near a seam
        and changes neither doubling nor tracking measurably with the hot-spot detector.
    ego_motion : str, optional
        One of :data:`EGO_MOTION_MODES`: ``auto`` (``vehicle_signals`` where they cover the
        frame sets, else the panorama's shift), ``vehicle``, ``panorama`` or ``off``.
        Default: the config's ``ego_motion``, else ``auto``.
    vehicle_signals : VehicleSignals, optional
        The vehicle's yaw rate (:func:`thermokit.io.read_vehicle_signals` of a recording's
        ``vehicle.csv``), on the frames' clock.

    Attributes
    ----------
    tracking : CoastingTracker
        The tracking stage: :attr:`tracker` (the ByteTrack) + :attr:`reacquirer` (None
        without ``reacquire``) + the :attr:`localizer` for the coasting tracks' boxes.

    Raises
    ------
    ThermokitError
        No rig or no registration, a tracker kind the pipeline cannot use, or components
        that do not fit together (a stitcher of another rig, a localiser of another
        panorama).
    """

    def __init__(
        self,
        config: PanoThermConfig | None = None,
        *,
        rig: Rig | None = None,
        vehicle_from_rig: np.ndarray | None = None,
        stitcher: Stitcher | None = None,
        detector: HotSpotDetector | Callable[[np.ndarray], Detections] | None = None,
        tracker: ByteTrack | None = None,
        localizer: Localizer | None = None,
        zones: Sequence[Zone] | None = None,
        vehicle: VehicleShape | None = None,
        frame_rate_hz: float | None = None,
        enter_frames: int = 3,
        leave_frames: int = 5,
        reacquire: bool = True,
        height_memory: HeightMemory | bool = True,
        ground_filter: GroundFilter | bool = True,
        seam_profile: SeamRadiusProfile | bool | None = None,
        ego_motion: str | None = None,
        vehicle_signals: VehicleSignals | None = None,
    ) -> None:
        if config is not None and not isinstance(config, PanoThermConfig):
            raise InvalidInputError(
                f"config must be a PanoThermConfig (load_config), got {type(config).__name__}"
            )
        self.rig = self._rig(config, rig, stitcher)
        self.vehicle_from_rig = self._registration(config, vehicle_from_rig)
        self.vehicle = VehicleShape() if vehicle is None else vehicle
        rate = (
            frame_rate_hz
            if frame_rate_hz is not None
            else (config.sync.rate_hz if config is not None else 27.0)
        )
        self.frame_rate_hz = float(rate)
        if stitcher is None:
            stitcher = self._stitcher(config)
        elif tuple(stitcher.names) != tuple(self.rig.names):
            raise ThermokitError(
                f"the stitcher's cameras {stitcher.names} are not the rig's {self.rig.names}"
            )
        self.stitcher = stitcher
        self.camera = stitcher.camera
        self.vehicle_pixels = vehicle_mask(stitcher, self.vehicle_from_rig, self.vehicle)
        self.vehicle_pixels.flags.writeable = False
        self.ground_mask = stitcher.valid_mask & ~self.vehicle_pixels
        self.detector = detector if detector is not None else self._detector(config)
        self.tracker = tracker if tracker is not None else self._tracker(config)
        if seam_profile is None:
            seam_profile = config.panorama.seam_profile if config is not None else False
        if seam_profile is True:
            seam_profile = SeamRadiusProfile(stitcher)
        elif isinstance(seam_profile, SeamRadiusProfile) and seam_profile.camera != self.camera:
            raise ThermokitError(
                "the seam profile was made for another panorama: build it with "
                "SeamRadiusProfile(pipeline stitcher), or pass seam_profile=True"
            )
        self.seam_profile: SeamRadiusProfile | None = seam_profile or None
        if localizer is None:
            rays = ProfileRayModel(stitcher) if self.seam_profile is not None else stitcher
            localizer = Localizer(
                self.camera, self.vehicle_from_rig, ray_model=rays, valid_mask=self.ground_mask
            )
        elif localizer.camera != self.camera:
            raise ThermokitError(
                "the localizer was made for another panorama: build it with the stitcher's camera"
            )
        elif self.seam_profile is not None and not isinstance(localizer.ray_model, ProfileRayModel):
            raise ThermokitError(
                "with the seam profile on, the localizer must follow it: build it with "
                "ray_model=ProfileRayModel(stitcher), or pass seam_profile=False"
            )
        self.localizer = localizer
        self._rig_from_vehicle = invert_transform(self.vehicle_from_rig)
        if ego_motion is None:
            ego_motion = config.ego_motion if config is not None else "auto"
        self.ego_motion = EgoMotion(ego_motion, self.camera, self.vehicle_from_rig, vehicle_signals)
        if height_memory is True:
            height_memory = HeightMemory(localizer)
        elif isinstance(height_memory, HeightMemory) and height_memory.localizer is not localizer:
            raise ThermokitError(
                "the height memory was made for another localizer: build it with "
                "HeightMemory(pipeline localizer), or pass height_memory=True"
            )
        self.height_memory: HeightMemory | None = height_memory or None
        if ground_filter is True:
            ground_filter = GroundFilter()
        self.ground_filter: GroundFilter | None = ground_filter or None
        if zones is None:
            zones = (
                config.zones
                if config is not None
                else default_zones(self.vehicle.length_m, self.vehicle.width_m)
            )
        self.zone_monitor = ZoneMonitor(zones, enter_frames=enter_frames, leave_frames=leave_frames)
        self.rig_xy_m = (float(self.vehicle_from_rig[0, 3]), float(self.vehicle_from_rig[1, 3]))
        self._masks: dict[tuple[frozenset[int], frozenset[int]], np.ndarray] = {}
        self._blind: dict[tuple[frozenset[int], frozenset[int]], np.ndarray | None] = {}
        self._sectors: dict[bytes, tuple[Sector, ...]] = {}
        self.reacquirer = Reacquirer(self.camera.width, self.frame_rate_hz) if reacquire else None
        self.tracking = CoastingTracker(
            self.tracker, self.reacquirer, localize=self.localizer.update
        )
        self._frame = 0  # frame sets processed: the tracking stage's frame index
        self._counter = StatsCounter(tuple(self.rig.names), STAGES)

    # -- construction --------------------------------------------------------------------
    @staticmethod
    def _rig(config: PanoThermConfig | None, rig: Rig | None, stitcher: Stitcher | None) -> Rig:
        if rig is None and stitcher is not None:
            rig = stitcher.rig
        if rig is None and config is not None and config.rig is not None:
            rig = load_rig(config.rig, what="'rig:'")
        if rig is None:
            raise ThermokitError(
                "no rig: set 'rig:' in the configuration (a rig calibration file) or pass rig="
            )
        if not isinstance(rig, Rig):
            raise InvalidInputError(f"rig must be a thermokit.camera.Rig, got {type(rig).__name__}")
        return rig

    @staticmethod
    def _registration(config: PanoThermConfig | None, vehicle_from_rig: object) -> np.ndarray:
        if vehicle_from_rig is None and config is not None and config.registration is not None:
            vehicle_from_rig = load_transform(config.registration, "vehicle_from_rig")
        if vehicle_from_rig is None:
            raise ThermokitError(
                "no registration: set 'registration:' in the configuration (vehicle_from_rig, "
                "written by `thermokit register`) or pass vehicle_from_rig="
            )
        return check_transform(vehicle_from_rig, "vehicle_from_rig").copy()

    def _stitcher(self, config: PanoThermConfig | None) -> Stitcher:
        """The config's panorama, or the rig's default one.

        A rig that leaves a gap in azimuth (a poor calibration) still gets a panorama: the gap
        is a permanently blind sector, and one warning says so.
        """
        p = config.panorama if config is not None else None
        radius = p.projection_radius_m if p is not None else DEFAULT_PROJECTION_RADIUS_M
        for full_circle in (True, False):
            try:
                if p is None:
                    natural = panorama_camera_for_rig(
                        self.rig, projection_radius_m=radius, require_full_circle=full_circle
                    )
                else:
                    natural = panorama_camera_from_config(
                        self.rig, p.width, p.rows, radius, require_full_circle=full_circle
                    )
                return Stitcher(
                    self.rig, natural, projection_radius_m=radius, require_full_circle=full_circle
                )
            except CalibrationError as exc:
                if not full_circle or "360" not in str(exc):
                    raise
                log.warning("%s; going on with that sector blind", exc)
        raise AssertionError("unreachable")  # pragma: no cover

    def _detector(self, config: PanoThermConfig | None) -> object:
        if config is None or config.detector.factory is None:
            return default_detector()
        if config.detector.factory is HotSpotDetector:
            return config.detector.build(wrap=True)
        return config.detector.build()

    def _tracker(self, config: PanoThermConfig | None) -> ByteTrack:
        width = float(self.camera.width)
        if config is None or config.tracker.factory is None:
            return default_tracker(width, self.frame_rate_hz)
        if config.tracker.factory is not ByteTrack:
            raise ThermokitError(
                f"tracker kind {config.tracker.kind!r} tracks ground positions of fused "
                "detections (the sensor node); PanoTherm tracks panorama boxes across the seam: "
                "use tracker: {kind: bytetrack}"
            )
        # unset parameters: the reference constants PanoTherm was tuned on, not the library's
        params = {**BYTETRACK_REFERENCE, **config.tracker.params}
        params.setdefault("frame_rate", self.frame_rate_hz)
        return replace(config.tracker, params=params).build(wrap_width=width)

    # -- per frame set -------------------------------------------------------------------
    def _detector_mask(
        self, pano: Panorama, present: frozenset[int], nuc: frozenset[int]
    ) -> np.ndarray:
        key = (present, nuc)
        mask = self._masks.get(key)
        if mask is None:
            mask = pano.valid_mask & ~self.vehicle_pixels
            if nuc and pano.source_camera is not None:
                mask &= ~np.isin(pano.source_camera, sorted(nuc))
            mask.flags.writeable = False
            self._masks[key] = mask
        return mask

    def _blind_pixels(self, mask: np.ndarray, key: tuple) -> np.ndarray | None:
        """(H, W) bool: pixels the rig normally sees that are blind in this frame set, or None.

        Blind: camera missing or in NUC; not the car body. None when there are none.
        """
        if key not in self._blind:
            blind = self.stitcher.valid_mask & ~self.vehicle_pixels & ~mask
            self._blind[key] = blind if blind.any() else None
        return self._blind[key]

    def _not_cut_by_blind(self, dets: Detections, blind: np.ndarray | None) -> Detections:
        """Drop detections within ``_CUT_MARGIN_PX`` pixels of a blind area.

        Where a camera is missing or in NUC its pixels are ignored, so a person standing at
        the sector's edge is cut by it (the edge between two cameras' pixels is not a
        vertical line: the cut may be above or below the box as well as beside it): the box
        keeps a part of the body with a wrong extent and a wrong position on the ground,
        which would pull the track away just before it must coast through the blind spell.
        The margin is there because a person's outermost columns are cooler (blurred into
        the background) and may fall below the detector's threshold.
        """
        if blind is None or len(dets) == 0:
            return dets
        h, w = blind.shape
        m = _CUT_MARGIN_PX
        keep = np.ones(len(dets), bool)
        for i, (x1, y1, x2, y2) in enumerate(dets.xyxy):
            r0 = max(int(np.floor(y1 + 0.5)) - m, 0)  # the box grown by the margin
            r1 = min(int(np.floor(y2 - 0.5)) + m, h - 1) + 1
            cols = np.arange(int(np.floor(x1 + 0.5)) - m, int(np.floor(x2 - 0.5)) + m + 1) % w
            if blind[r0:r1][:, cols].any():
                keep[i] = False
        return dets if keep.all() else dets[keep]

    def _sector_list(self, row_invalid: np.ndarray) -> tuple[Sector, ...]:
        """Runs of invalid columns of the horizon row → vehicle-frame azimuth intervals."""
        key = np.packbits(row_invalid).tobytes()
        cached = self._sectors.get(key)
        if cached is not None:
            return cached
        w = len(row_invalid)
        sectors: list[Sector] = []
        if row_invalid.all():
            sectors.append((-np.pi, np.pi))
        elif row_invalid.any():
            start = int(np.argmin(row_invalid))  # a valid column: runs do not wrap from here
            cols = (np.arange(w) + start) % w
            bad = row_invalid[cols]
            edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(np.int8), 0]))
            rot = self.vehicle_from_rig[:3, :3]
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                u_first, u_last = cols[a] - 0.5, cols[a] + (b - a) - 0.5
                az = self.camera.azimuth_from_u(np.array([u_last, u_first]))
                dirs = np.stack([np.cos(az), np.sin(az), np.zeros(2)], 1) @ rot.T
                start_rad, end_rad = np.arctan2(dirs[:, 1], dirs[:, 0])
                sectors.append((float(start_rad), float(end_rad)))
        out = tuple(sectors)
        self._sectors[key] = out
        return out

    def _frames(self, frame_set: FrameSet) -> dict[str, object]:
        """Frames that fit their rig camera; others dropped (counted, warned once)."""
        frames: dict[str, object] = {}
        for cam in self.rig.names:
            frame = frame_set.frames.get(cam)
            if frame is None:
                self._counter.missing(cam)
                continue
            model = self.rig[cam]
            # ThermalFrame guarantees the dtype (uint16 counts or float32 °C); the size is the
            # rig camera's business.
            if frame.image.shape != (model.height, model.width):
                self._counter.bad(cam, frame.image.shape, frame.image.dtype)
                continue
            frames[cam] = frame
        return frames

    def process(self, frame_set: FrameSet) -> PipelineResult:
        """Run every stage on one frame set.

        Parameters
        ----------
        frame_set : FrameSet
            One frame (or None) per rig camera; cameras not in the rig are refused.

        Returns
        -------
        PipelineResult

        Raises
        ------
        InvalidInputError
            Not a FrameSet, or a camera that is not in the rig.
        """
        if not isinstance(frame_set, FrameSet):
            raise InvalidInputError(
                f"process() takes a thermokit.thermal.FrameSet, got {type(frame_set).__name__}"
            )
        check_rig_cameras(frame_set.frames, self.stitcher.names, "frame set")
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        frames = self._frames(frame_set)
        names = self.stitcher.names
        nuc_names = tuple(c for c in names if c in frames and frames[c].nuc)  # type: ignore[attr-defined]
        slots = {c: frames.get(c) for c in names}
        radius = self._seam_radius()
        pano = self.stitcher.compose(
            FrameSet(slots, frame_set.index, frame_set.timestamp_s),  # type: ignore[arg-type]
            radius_by_column=radius,
        )
        if self.seam_profile is not None:
            self.localizer.ray_model.use(  # type: ignore[union-attr]
                radius, None if radius is None else pano.source_camera
            )
        t1 = time.perf_counter()
        timings["stitch"] = t1 - t0
        nuc = frozenset(names.index(c) for c in nuc_names)
        present = frozenset(names.index(c) for c in frames)
        mask = self._detector_mask(pano, present, nuc)
        detections = self._detect(pano.image, mask)
        detections = self._not_cut_by_blind(detections, self._blind_pixels(mask, (present, nuc)))
        t2 = time.perf_counter()
        timings["detect"] = t2 - t1
        row = int(np.clip(round(self.camera.cy), 0, self.camera.height - 1))
        blind_columns = ~mask[row]
        located = self._outside_vehicle(self.localizer.update(detections))
        t3 = time.perf_counter()
        timings["localize"] = t3 - t2
        blind_now = blind_columns if blind_columns.any() else None  # None: nothing blind
        # One record per frame set for every stage with state; its index counts the frame
        # sets this pipeline processed (a set the caller skipped is not a gap to the tracker).
        frame = FrameInfo(self._frame, frame_set.timestamp_s, blind_now)
        yaw, yaw_source = self.ego_motion.update(
            frame_set.timestamp_s, pano.image, mask, detections.xyxy
        )
        if yaw != 0.0:
            self.tracker.translate(self.ego_motion.columns_from_yaw(yaw))
            if self.ground_filter is not None:
                self.ground_filter.rotate(yaw)
        located = self.tracking.update(located, frame)
        self._frame += 1
        t4 = time.perf_counter()
        if self.height_memory is not None:
            located = self.height_memory.update(located, frame_set.timestamp_s)
        t5 = time.perf_counter()
        located = self._filtered(located, frame)
        self._update_seam_profile(located, frame_set.timestamp_s)
        t6 = time.perf_counter()
        timings["localize"] += t5 - t4
        timings["track"] = (t4 - t3) + (t6 - t5)
        t5 = t6
        events = tuple(self.zone_monitor.update(self._zone_input(located), frame))
        timings["zones"] = time.perf_counter() - t5
        blind = self._sector_list(~pano.valid_mask[row])
        nuc_sectors = self._sector_list(pano.valid_mask[row] & ~mask[row]) if nuc else ()
        missing = tuple(c for c in names if c not in frames)
        self._counter.frame_set(timings, len(located), located.tracker_id, events, nuc_names)
        return PipelineResult(
            frame_set.index,
            frame_set.timestamp_s,
            pano,
            located,
            events,
            self.zone_monitor.occupied,
            mask,
            missing,
            nuc_names,
            blind,
            nuc_sectors,
            self.rig_xy_m,
            timings,
            radius,
            yaw,
            yaw_source,
            detections,
        )

    __call__ = process

    def _seam_radius(self) -> np.ndarray | None:
        """The seam profile for this frame set (from the previous one's tracks), or None."""
        if self.seam_profile is None:
            return None
        radius = self.seam_profile.radius_by_column
        r0 = self.seam_profile.default_radius_m
        with np.errstate(divide="ignore"):
            if np.abs(1.0 / radius - 1.0 / r0).max() <= 1e-4:  # the stitcher's radius
                return None
        return radius

    def _update_seam_profile(self, located: Detections, time_s: float) -> None:
        """Fold the tracked people's columns and filtered distances into the seam profile.

        The distance is horizontal, from the rig's axis (the cylinder's), of the filtered
        position (the per-frame one where there is none yet); rows without a position are
        left out.
        """
        if self.seam_profile is None:
            return
        n = len(located)
        xy = located.data.get("track_xy_m")
        if xy is None:
            xy = np.full((n, 2), np.nan)
        raw = located.data.get("ground_xy_m", np.full((n, 2), np.nan))
        xy = np.where(np.isfinite(xy).all(axis=1, keepdims=True), xy, raw)
        keep = (located.tracker_id >= 0) & np.isfinite(xy).all(axis=1)
        xyxy = located.xyxy[keep]
        u = (xyxy[:, 0] + xyxy[:, 2]) / 2
        p = xy[keep] @ self._rig_from_vehicle[:2, :2].T + self._rig_from_vehicle[:2, 3]
        d = np.hypot(p[:, 0], p[:, 1]) if len(p) else np.zeros(0)
        self.seam_profile.update(u, np.maximum(d, 1e-3), time_s)

    def _outside_vehicle(self, located: Detections) -> Detections:
        """Drop detections localised on the vehicle's own footprint.

        Nobody stands there: they are warm parts of the car the mask missed.
        """
        if len(located) == 0:
            return located
        xy = located.data["ground_xy_m"]
        hx, hy = self.vehicle.length_m / 2, self.vehicle.width_m / 2
        with np.errstate(invalid="ignore"):
            inside = (np.abs(xy[:, 0]) < hx) & (np.abs(xy[:, 1]) < hy)
        return located[~inside] if inside.any() else located

    def _filtered(self, located: Detections, frame: FrameInfo) -> Detections:
        if self.ground_filter is None:
            return located
        return filter_tracks(self.ground_filter, located, frame)

    def _zone_input(self, located: Detections) -> Detections:
        """Tracked positions plus the held last positions of tracks coasting through a blind spell.

        Holding them means a NUC freeze does not make a zone alert flicker.
        """
        ids = located.tracker_id
        xy = located.data["ground_xy_m"]
        if self.reacquirer is not None:
            c_ids, c_xy = self.tracking.coasting()
            fresh = ~np.isin(c_ids, ids)
            ids = np.concatenate([ids, c_ids[fresh]])
            xy = np.concatenate([xy, c_xy[fresh]])
        return Detections(np.zeros((len(ids), 4), np.float32), None, None, ids, {"ground_xy_m": xy})

    def _detect(self, image: np.ndarray, mask: np.ndarray) -> Detections:
        if isinstance(self.detector, HotSpotDetector):
            return self.detector(image, mask)
        image8 = agc(np.where(mask, image, np.nan).astype(np.float32), "percentile")
        dets = self.detector(image8)  # type: ignore[operator]
        if len(dets) == 0:
            return dets
        w, h = self.camera.resolution_wh
        col = np.mod(np.rint((dets.xyxy[:, 0] + dets.xyxy[:, 2]) / 2).astype(np.int64), w)
        row = np.clip(np.rint((dets.xyxy[:, 1] + dets.xyxy[:, 3]) / 2).astype(np.int64), 0, h - 1)
        return dets[mask[row, col]]

    def stats(self) -> PipelineStats:
        """Counts and stage timings of the frame sets processed so far."""
        return self._counter.snapshot()

    def __repr__(self) -> str:
        w, h = self.camera.resolution_wh
        return (
            f"PanoThermPipeline({len(self.rig)} cameras → {w}×{h}, "
            f"{type(self.detector).__name__}, {type(self.tracker).__name__}, "
            f"{len(self.zone_monitor.zones)} zones)"
        )


def filter_tracks(ground_filter: GroundFilter, located: Detections, frame: FrameInfo) -> Detections:
    """Add the filtered metric track columns to tracked, localised detections.

    Each row with ``tracker_id`` ≥ 0 feeds its ``ground_xy_m`` / ``position_cov_m2`` to
    ``ground_filter`` (a ``coasted`` row, whose box is a prediction, and an invalid one only
    predict); adds ``track_xy_m`` (N, 2), ``track_velocity_mps`` (N, 2), ``track_cov_m2``
    (N, 2, 2) and ``track_sigma_m`` (N,), NaN where the track has no state yet.
    """
    n = len(located)
    data = located.data
    ids = located.tracker_id
    z = data.get("ground_xy_m", np.full((n, 2), np.nan)).copy()
    z[data.get("coasted", np.zeros(n, bool))] = np.nan  # a predicted box: no measurement
    cov = data.get("position_cov_m2", np.full((n, 2, 2), np.nan))
    rows = np.flatnonzero(ids >= 0)
    tracks = ground_filter.update(ids[rows], z[rows], cov[rows], frame)
    xy, vel = np.full((n, 2), np.nan), np.full((n, 2), np.nan)
    pcov = np.full((n, 2, 2), np.nan)
    where = {int(t): k for k, t in enumerate(tracks.track_id)}
    for i in rows:
        k = where.get(int(ids[i]))
        if k is not None:
            xy[i], vel[i] = tracks.position_xy_m[k], tracks.velocity_xy_mps[k]
            pcov[i] = tracks.covariance[k, :2, :2]
    out = dict(data)
    out["track_xy_m"], out["track_velocity_mps"], out["track_cov_m2"] = xy, vel, pcov
    out["track_sigma_m"] = np.sqrt(pcov[:, 0, 0] + pcov[:, 1, 1])
    return Detections(located.xyxy, located.confidence, located.class_id, ids, out)
