"""A PanoTherm run from a configuration: sources → synchroniser → pipeline → outputs.

:class:`PanoThermRun` does every check when it is built — the sources open (a missing UVC
device or recording folder fails here), their cameras must be the rig's with the rig's
resolutions, the rig, registration, detector and outputs are constructed — and only then
:meth:`PanoThermRun.run` processes frame sets.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from thermokit._check import check_rig_cameras
from thermokit._errors import ThermokitError
from thermokit.apps.panotherm._config import (
    FlirpySourceConfig,
    PanoThermConfig,
    RecordingSourceConfig,
    SimulatorSourceConfig,
    UvcSourceConfig,
)
from thermokit.apps.panotherm._outputs import PicturesFactory, RunOutputs
from thermokit.apps.panotherm._pipeline import PanoThermPipeline, PipelineResult
from thermokit.apps.panotherm._stats import PipelineStats
from thermokit.camera import Rig, load_rig, load_transform
from thermokit.io import VEHICLE_FILE, Recording, VehicleSignals, read_vehicle_signals
from thermokit.rules import Event
from thermokit.sources import (
    DEFAULT_TOLERANCE_PERIODS,
    FlirpySource,
    FrameSource,
    LiveSynchronizer,
    OfflineSynchronizer,
    SyncStats,
    UvcSource,
    recording_sources,
    simulator_scenario,
    simulator_sources,
)
from thermokit.thermal import LeptonRadiometry, LinearRadiometry
from thermokit.vehicle import VehicleShape

#: Offline matching window, in frame periods (the synchroniser's default; kept for callers).
OFFLINE_TOLERANCE_PERIODS = DEFAULT_TOLERANCE_PERIODS


@dataclass
class RunSummary:
    """What a run did.

    Attributes
    ----------
    pipeline : PipelineStats
        Frame sets, gaps, tracks, events, stage timings.
    sync : SyncStats
        Frame-set assembly statistics.
    written : dict[str, Path]
        Output name → file.
    events : list of thermokit.rules.Event
        Every zone enter / leave event, in order.
    unreadable_frames : list of (file, reason)
        Frame files the recording could not read (skipped).
    wall_s : float
        Wall-clock seconds of the whole run (sources, rendering and files included).
    output_s : dict[str, float]
        Seconds spent rendering (``render``), encoding video (``encode``) and writing
        files (``files``).
    notes : list of str
        Things the user should know (e.g. the simulator's true rig was used).
    """

    pipeline: PipelineStats
    sync: SyncStats
    written: dict[str, Path]
    events: list[Event] = field(default_factory=list)
    unreadable_frames: list[tuple[str, str]] = field(default_factory=list)
    wall_s: float = 0.0
    output_s: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _radiometry_note(what: str, radiometry: LeptonRadiometry | LinearRadiometry | None) -> str:
    """What the user should know about how the live frames are turned into °C."""
    if radiometry is None:
        return (
            f"{what} frames are raw counts (radiometry: none): no temperatures; the detector's "
            "°C settings do not apply"
        )
    if isinstance(radiometry, LeptonRadiometry):
        return (
            f"{what} frames are read as radiometric TLinear counts ({radiometry.resolution_k:g} K "
            "per count; FLIR Lepton / PureThermal); set sources radiometry: for other cameras"
        )
    return (
        f"{what} frames: °C = {radiometry.gain_c_per_count:g} · counts + "
        f"{radiometry.offset_c:g} (radiometry: linear)"
    )


def _check_cameras(
    sources: dict[str, FrameSource],
    rig: Rig,
    where: str,
    resolutions: dict[str, tuple[int, int]] | None,
) -> None:
    check_rig_cameras(
        sources, rig.names, where, "is the rig file for this recording / these devices?"
    )
    missing = [c for c in rig.names if c not in sources]
    if missing:
        raise ThermokitError(
            f"rig camera(s) {missing} have no source in {where} (it has "
            f"{', '.join(sources)}): add them, or use the rig file of these cameras"
        )
    for cam, wh in (resolutions or {}).items():
        if tuple(wh) != tuple(rig[cam].resolution_wh):
            raise ThermokitError(
                f"camera {cam!r} delivers {wh[0]}×{wh[1]} frames but the rig camera is "
                f"{rig[cam].resolution_wh[0]}×{rig[cam].resolution_wh[1]}: the rig file does not "
                f"belong to {where}"
            )


class PanoThermRun:
    """A checked, ready PanoTherm run (see the module docstring).

    Parameters
    ----------
    config : PanoThermConfig
        From :func:`~thermokit.apps.panotherm.load_config`.
    rerun : Path, optional
        Also log to this Rerun ``.rrd`` file (needs the ``viz`` extra).
    pictures : PicturesFactory, optional
        Draws the panorama / radar videos and the Rerun log: ``thermokit.viz.PanoThermPictures``
        (what ``thermokit run`` passes). Needed only when one of those outputs is on.

    Raises
    ------
    ThermokitError
        A source that cannot be opened, cameras that do not match the rig, a missing rig or
        registration (except for the simulator, whose true rig is then used and noted), an
        output that cannot be created, or a video / Rerun output without ``pictures``.
    """

    def __init__(
        self,
        config: PanoThermConfig,
        *,
        rerun: Path | None = None,
        pictures: PicturesFactory | None = None,
    ) -> None:
        self.config = config
        self.notes: list[str] = []
        src = config.sources
        rig = load_rig(config.rig, what="'rig:'") if config.rig is not None else None
        vehicle_from_rig = (
            load_transform(config.registration, "vehicle_from_rig")
            if config.registration is not None
            else None
        )
        vehicle = VehicleShape()
        resolutions: dict[str, tuple[int, int]] | None = None
        self.recordings: list[Recording] = []
        self.expected_sets: int | None = None
        rate = config.sync.rate_hz
        signals: VehicleSignals | None = None
        if isinstance(src, RecordingSourceConfig):
            rec = Recording.open(src.folder)
            if (Path(src.folder) / VEHICLE_FILE).is_file() and config.ego_motion != "off":
                signals = read_vehicle_signals(src.folder)
                self.notes.append(f"ego-motion from the vehicle's yaw rate ({VEHICLE_FILE})")
            md = rec.metadata
            vehicle = VehicleShape(
                md.get("car_length_m", vehicle.length_m),
                md.get("car_width_m", vehicle.width_m),
                md.get("car_height_m", vehicle.height_m),
            )
            cams = list(src.cameras) if src.cameras is not None else rec.camera_ids
            unknown = [c for c in cams if c not in rec.camera_ids]
            if unknown:
                raise ThermokitError(
                    f"sources.recording.cameras names {unknown}, which {src.folder} does not "
                    f"have (it has {', '.join(rec.camera_ids)})"
                )
            resolutions = {
                c: tuple(rec.config["cameras"][c]["resolution_wh"])
                for c in cams
                if "resolution_wh" in rec.config["cameras"][c]
            }
            if rig is None:
                raise ThermokitError(
                    f"{config.path or 'the configuration'} has no 'rig:': give the rig "
                    "calibration file of this recording"
                )
            self.sources: dict[str, FrameSource] = dict(
                recording_sources(src.folder, cameras=cams, realtime=src.realtime, speed=src.speed)
            )
            self.recordings = [s.recording for s in self.sources.values()]  # type: ignore[attr-defined]
            self.expected_sets = len(rec) // len(rec.camera_ids)
            live = src.realtime
            where = f"recording {src.folder}"
        elif isinstance(src, SimulatorSourceConfig):
            scenario = simulator_scenario(src.scenario, seed=src.seed, duration_s=src.duration_s)
            if rig is None:
                rig = scenario.rig
                self.notes.append(
                    "no rig file in the configuration: using the simulator's true rig"
                )
            if vehicle_from_rig is None and scenario.vehicle_from_rig is not None:
                vehicle_from_rig = scenario.vehicle_from_rig
                self.notes.append(
                    "no registration in the configuration: using the simulator's true "
                    "vehicle_from_rig"
                )
            self.sources = dict(simulator_sources(scenario, realtime=src.realtime, speed=src.speed))
            self.expected_sets = int(scenario.duration_s * rate)
            live = src.realtime
            where = f"simulator scenario {src.scenario!r}"
        elif isinstance(src, UvcSourceConfig):
            if rig is None:
                raise ThermokitError("a UVC run needs 'rig:' (the rig calibration file)")
            self.sources = {}
            try:
                for cam, dev in src.devices.items():
                    self.sources[cam] = UvcSource(
                        cam,
                        dev,
                        resolution_wh=src.resolution_wh,
                        fps=src.fps,
                        radiometry=src.radiometry,
                    )
            except ThermokitError:
                self._close_sources()
                raise
            resolutions = dict.fromkeys(src.devices, src.resolution_wh)
            live = True
            where = "sources.uvc"
            self.notes.append(_radiometry_note("UVC", src.radiometry))
        elif isinstance(src, FlirpySourceConfig):
            if rig is None:
                raise ThermokitError("a flirpy run needs 'rig:' (the rig calibration file)")
            self.sources = {}
            try:
                for cam, port in src.devices.items():
                    self.sources[cam] = FlirpySource(
                        cam,
                        src.model,
                        port,  # type: ignore[arg-type]
                        radiometry=src.radiometry,
                    )
            except ThermokitError:
                self._close_sources()
                raise
            live = True
            where = "sources.flirpy"
            self.notes.append(_radiometry_note("flirpy", src.radiometry))
        else:  # pragma: no cover - the config only makes the four kinds
            raise ThermokitError(f"unknown source configuration {src!r}")
        try:
            _check_cameras(self.sources, rig, where, resolutions)
            self.pipeline = PanoThermPipeline(
                config,
                rig=rig,
                vehicle_from_rig=vehicle_from_rig,
                vehicle=vehicle,
                vehicle_signals=signals,
            )
            self.outputs = RunOutputs(
                config.outputs,
                zones=self.pipeline.zone_monitor.zones,
                vehicle=vehicle,
                frame_rate_hz=rate,
                rerun=rerun,
                pictures=pictures,
            )
        except BaseException:
            self._close_sources()
            raise
        self.live = live

    def _close_sources(self) -> None:
        for s in getattr(self, "sources", {}).values():
            s.close()

    def run(
        self,
        *,
        max_sets: int | None = None,
        progress: Callable[[PipelineResult], None] | None = None,
    ) -> RunSummary:
        """Process frame sets until the sources end (or ``max_sets``); close everything.

        Parameters
        ----------
        max_sets : int, optional
            Stop after this many frame sets (live sources run until interrupted otherwise).
        progress : callable, optional
            Called with each :class:`PipelineResult` (e.g. to advance a progress bar or show
            zone alerts).
        """
        start = time.perf_counter()
        cfg = self.config.sync
        events: list[Event] = []
        if self.live:
            live_sync = LiveSynchronizer(
                self.sources, camera_rate_hz=cfg.rate_hz, stale_periods=cfg.stale_periods
            )
            sync: LiveSynchronizer | OfflineSynchronizer = live_sync
            stream = live_sync.run(cfg.rate_hz, max_sets=max_sets)
        else:
            sync = OfflineSynchronizer(
                self.sources,
                rate_hz=cfg.rate_hz,
                tolerance_s=cfg.tolerance_s,  # None: DEFAULT_TOLERANCE_PERIODS / rate_hz
                stale_periods=cfg.stale_periods,
            )
            stream = iter(sync)
        notes = list(self.notes)
        try:
            for count, frame_set in enumerate(stream, start=1):
                result = self.pipeline.process(frame_set)
                self.outputs.write(result)
                events.extend(result.events)
                if progress is not None:
                    progress(result)
                if max_sets is not None and count >= max_sets:
                    break
        except KeyboardInterrupt:  # Ctrl-C ends a live run: close the files, report
            notes.append("interrupted (Ctrl-C): the outputs hold every frame set until then")
        finally:
            if isinstance(sync, LiveSynchronizer):
                sync.stop()
            else:
                self._close_sources()
            written = self.outputs.close()
        unreadable = [item for rec in self.recordings for item in rec.skipped]
        unreadable = list(dict.fromkeys(unreadable))
        return RunSummary(
            self.pipeline.stats(),
            sync.stats(),
            written,
            events,
            unreadable,
            time.perf_counter() - start,
            dict(self.outputs.timings_s),
            notes,
        )


def run_config(
    config: PanoThermConfig,
    *,
    rerun: Path | None = None,
    max_sets: int | None = None,
    progress: Callable[[PipelineResult], None] | None = None,
    pictures: PicturesFactory | None = None,
) -> RunSummary:
    """Build a :class:`PanoThermRun` (every check first) and run it."""
    run = PanoThermRun(config, rerun=rerun, pictures=pictures)
    return run.run(max_sets=max_sets, progress=progress)
