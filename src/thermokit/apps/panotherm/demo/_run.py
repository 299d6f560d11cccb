"""``thermokit demo``: PanoTherm end to end on the simulator, scored against ground truth.

1. **simulate** a calibration session (worker process, see :mod:`._calib`) and, at the
   same time, a blind-spot drive (``thermokit.sim`` ``blindspot``: parked, then driving);
2. **calibrate** every camera's intrinsics and the rig from the session's board images
   (:mod:`thermokit.calib`), in the worker;
3. **register** the calibrated rig on the car with the hood marker seen while parked
   (:func:`thermokit.calib.register_marker`);
4. **run** :class:`~thermokit.apps.panotherm.PanoThermPipeline` with the calibrated rig and
   registration on the drive, writing ``panorama.mp4``, ``radar.mp4``, ``tracks.csv``,
   ``events.csv`` and ``tracks_mot.txt``;
5. **score** against the ground truth (:mod:`._evaluate`) and write ``report.html``.

The ground truth is only ever used to *score*: calibration, registration and the pipeline see
the simulated images, the board spec, the hood marker's description and the rig's nominal
design, as they would on a real car.
"""

from __future__ import annotations

import multiprocessing
import os
import queue as queue_module
import time
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import CalibrationError, ThermokitError
from thermokit.apps.panotherm._config import OutputsConfig
from thermokit.apps.panotherm._outputs import PicturesFactory, RunOutputs
from thermokit.apps.panotherm._pipeline import PanoThermPipeline
from thermokit.apps.panotherm._runner import OFFLINE_TOLERANCE_PERIODS
from thermokit.apps.panotherm.demo._evaluate import (
    GroundTruthBoxes,
    RunEvaluation,
    score_zone_alerts,
)
from thermokit.apps.panotherm.demo._report import write_report
from thermokit.apps.panotherm.demo._types import DemoResult, DemoSettings, Progress
from thermokit.camera import Rig, load_rig
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.io import VEHICLE_FILE, Recording, read_vehicle_signals
from thermokit.sim import simulate
from thermokit.sources import OfflineSynchronizer, recording_sources
from thermokit.vehicle import DEFAULT_VEHICLE, VehicleShape

_RATE_HZ = 27.0
_REGISTRATION_SETS = 8


def render_workers() -> int:
    """Render processes per simulation: one per core (at most 4).

    The drive and the calibration session each get this many; they run at the same time and
    the operating system shares the cores, so a core freed by the shorter one serves the other.
    """
    return max(1, min(os.cpu_count() or 1, 4))


def _pump(messages: Any, progress: Progress | None, state: dict[str, Any]) -> None:
    """Forward the worker's messages (non-blocking)."""
    names = {
        "simulate": "simulate calibration",
        "detect": "detect boards",
        "intrinsics": "calibrate",
    }
    while True:
        try:
            msg = messages.get_nowait()
        except queue_module.Empty:
            return
        if msg[0] == "progress":
            if progress is not None:
                progress(names.get(msg[1], msg[1]), msg[2], msg[3])
        else:
            state["result"] = msg


def _marker(metadata: dict[str, Any]) -> Any:
    """The hood marker described in the drive's ``recording.yaml``."""
    from thermokit.calib import HoodMarker

    md = metadata.get("hood_marker")
    if not md:
        raise ThermokitError("the drive recording does not describe its hood marker")
    return HoodMarker(
        md["size_m"],
        (*md["centre_vehicle_m"][:2], md["height_m"]),
        dictionary=md["dictionary"],
        marker_id=md["id"],
    )


def register(drive: Recording, rig: Rig) -> tuple[Any, dict[str, Any]]:
    """``vehicle_from_rig`` from the hood marker in the first (parked) frame sets.

    Returns the :class:`thermokit.calib.Registration` and its errors against the truth.
    """
    from thermokit.calib import register_marker

    sources = recording_sources(drive.folder)
    views = []
    for frame_set in OfflineSynchronizer(sources, rate_hz=_RATE_HZ):
        views.append(
            {c: None if f is None or f.nuc else f.celsius() for c, f in frame_set.frames.items()}
        )
        if len(views) >= _REGISTRATION_SETS:
            break
    for s in sources.values():
        s.close()
    reg = register_marker(rig, views, _marker(drive.metadata))
    info: dict[str, Any] = {
        "camera": reg.camera_id,
        "views": reg.n_views,
        "rays": reg.n_rays,
        "rms_residual_deg": float(np.rad2deg(reg.rms_residual_rad)),
    }
    truth, true_rig = drive.groundtruth.registration, drive.groundtruth.rig
    if truth is not None and true_rig is not None:
        errors = []
        for cam in rig.names:  # vehicle_from_cam does not depend on the rig frame chosen
            err = invert_transform(truth @ true_rig.rig_from_cam[cam]) @ (
                reg.vehicle_from_rig @ rig.rig_from_cam[cam]
            )
            errors.append((np.rad2deg(rotation_angle_rad(err)), 1e3 * np.linalg.norm(err[:3, 3])))
        e = np.array(errors)
        info.update(
            max_rotation_error_deg=float(e[:, 0].max()),
            max_translation_error_mm=float(e[:, 1].max()),
            per_camera_errors={
                c: (float(a), float(b)) for c, (a, b) in zip(rig.names, e, strict=True)
            },
        )
    return reg, info


def _run_pipeline(
    drive: Recording,
    rig: Rig,
    vehicle_from_rig: np.ndarray,
    out: Path,
    progress: Progress | None,
    pictures: PicturesFactory | None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    md = drive.metadata
    vehicle = VehicleShape(
        md.get("car_length_m", DEFAULT_VEHICLE.length_m),
        md.get("car_width_m", DEFAULT_VEHICLE.width_m),
        md.get("car_height_m", DEFAULT_VEHICLE.height_m),
    )
    signals = (
        read_vehicle_signals(drive.folder) if (drive.folder / VEHICLE_FILE).is_file() else None
    )
    pipeline = PanoThermPipeline(
        rig=rig, vehicle_from_rig=vehicle_from_rig, vehicle=vehicle, vehicle_signals=signals
    )
    outputs = RunOutputs(
        OutputsConfig(
            out,
            tracks_csv=out / "tracks.csv",
            mot=out / "tracks_mot.txt",
            panorama_mp4=None if pictures is None else out / "panorama.mp4",
            radar_mp4=None if pictures is None else out / "radar.mp4",
        ),
        zones=pipeline.zone_monitor.zones,
        vehicle=vehicle,
        frame_rate_hz=_RATE_HZ,
        pictures=pictures,
    )
    truth = GroundTruthBoxes(drive, pipeline.stitcher)
    evaluation = RunEvaluation(pipeline.camera.width)
    sync = OfflineSynchronizer(
        recording_sources(drive.folder),
        rate_hz=_RATE_HZ,
        tolerance_s=OFFLINE_TOLERANCE_PERIODS / _RATE_HZ,
    )
    total = int(drive.metadata.get("duration_s", 0) * _RATE_HZ) + 1
    wanted = {int(f * (total or 1)): f"{int(100 * f)} % of the drive" for f in (0.3, 0.6, 0.9)}
    stills: list[tuple[str, np.ndarray, np.ndarray]] = []
    events: list[dict[str, Any]] = []
    times_s: list[float] = []
    seen_nuc = seen_alert = False
    render_s = 0.0
    for k, frame_set in enumerate(sync):
        result = pipeline.process(frame_set)
        times_s.append(result.time_s)
        t0 = time.perf_counter()
        outputs.write(result)
        render_s += time.perf_counter() - t0
        evaluation.add(
            k + 1, truth.for_frame_set(frame_set, result.panorama.source_camera), result.detections
        )
        title = wanted.get(k)
        if result.events and not seen_alert and any(e.kind == "enter" for e in result.events):
            seen_alert, title = True, f"first zone alert ({result.events[0].zone})"
        if result.nuc_cameras and not seen_nuc and len(stills) < 5:
            seen_nuc, title = True, f"{', '.join(result.nuc_cameras)} in NUC (shutter)"
        panorama, radar = outputs.last_panorama, outputs.last_radar
        if title is not None and panorama is not None and radar is not None:
            stills.append((f"t = {result.time_s:.1f} s — {title}", panorama.copy(), radar.copy()))
        events += [
            {"time_s": e.time_s, "kind": e.kind, "zone": e.zone, "track": e.tracker_id}
            for e in result.events
        ]
        if progress is not None:
            progress("pipeline", k + 1, total)
    files = outputs.close()
    stats = pipeline.stats()
    tracking = evaluation.summary(stats.frame_sets)
    entries = truth.zone_entries(pipeline.zone_monitor.zones, times_s)
    tracking["zone_alerts"] = score_zone_alerts(
        [(e["time_s"], e["zone"]) for e in events if e["kind"] == "enter"],
        [(t, zone) for t, zone, _ in entries],
    )
    per_set = stats.total_s / max(stats.frame_sets, 1)
    out_per_set = (outputs.timings_s["render"] + outputs.timings_s["encode"]) / max(
        stats.frame_sets, 1
    )
    return {
        "files": files,
        "pipeline": stats,
        "sync": sync.stats(),
        "evaluation": evaluation,
        "tracking": tracking,
        "stills": stills,
        "rates": {
            "pipeline_sets_per_s": stats.frame_sets_per_s,
            "with_video_sets_per_s": 1.0 / max(per_set + out_per_set, 1e-9),
        },
        "output_ms": {k: 1e3 * v / max(stats.frame_sets, 1) for k, v in outputs.timings_s.items()},
    }, events


def _write_config(out: Path, drive: Path, rig: Path, registration: Path) -> Path:
    """``panotherm.yaml`` to re-run the pipeline on the demo's drive: ``thermokit run``."""
    text = (
        "# written by `thermokit demo`: re-run with `thermokit run "
        f"{out / 'panotherm.yaml'}`\nschema_version: 1\n"
        f"sources:\n  recording: {{folder: {drive.relative_to(out)}}}\n"
        f"rig: {rig.relative_to(out)}\nregistration: {registration.relative_to(out)}\n"
        "outputs:\n  folder: rerun_out\n  tracks_csv: true\n  panorama_mp4: true\n"
        "  radar_mp4: true\n"
    )
    path = out / "panotherm.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def run_demo(
    out: str | Path,
    settings: DemoSettings | None = None,
    *,
    progress: Progress | None = None,
    pictures: PicturesFactory | None = None,
) -> DemoResult:
    """Run the whole demo into ``out`` (see the module docstring).

    ``pictures`` draws the videos and the report's stills: ``thermokit.viz.PanoThermPictures``
    (what ``thermokit demo`` passes; an app never imports the interface layer). Without it
    the demo writes no videos and no stills.

    Raises
    ------
    CalibrationError
        The simulated session could not be calibrated (the message says why).
    ThermokitError
        The calibration worker failed, or the outputs cannot be written.
    """
    settings = settings or DemoSettings()
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    steps: dict[str, float] = {}
    # imported here: the calibration modules load in the worker only
    from thermokit.apps.panotherm.demo._calib import calibration_worker

    context = multiprocessing.get_context("spawn")
    messages = context.Queue()
    worker = context.Process(
        target=calibration_worker,
        args=(
            str(out),
            settings.seed,
            settings.views,
            settings.overlap_views,
            messages,
            render_workers(),
        ),
        daemon=False,  # it runs its own render processes (a daemon may not have children)
    )
    worker.start()
    state: dict[str, Any] = {}
    try:

        def drive_progress(done: int, total: int) -> None:
            if progress is not None:
                progress("simulate drive", done, total)
            _pump(messages, progress, state)

        drive = simulate(
            "blindspot",
            out / "recordings" / "blindspot",
            seed=settings.seed,
            duration_s=settings.duration_s,
            overwrite=True,
            progress=drive_progress,
            workers=render_workers(),
        )
        drive = Recording.open(drive.folder)
        steps["simulate the drive (main process)"] = time.perf_counter() - start
        while "result" not in state:
            if not worker.is_alive() and messages.empty():
                raise ThermokitError("the calibration worker died without a result")
            _pump(messages, progress, state)
            time.sleep(0.05)
        steps["both simulations and the calibration (2 processes)"] = time.perf_counter() - start
    finally:
        worker.join(timeout=5)
        if worker.is_alive():
            worker.terminate()
    message = state["result"]
    if message[0] == "error":
        text = message[1]
        if text.startswith("CalibrationError"):
            raise CalibrationError(f"calibrating the simulated session failed: {text}")
        raise ThermokitError(f"the calibration worker failed: {text}\n{message[2]}")
    calibration = message[1]
    rig_path = Path(calibration["rig_path"])
    rig = load_rig(rig_path)
    t0 = time.perf_counter()
    if progress is not None:
        progress("register", 0, 1)
    reg, registration = register(drive, rig)
    reg_path = reg.save(out / "calibration" / "registration.yaml")
    if progress is not None:
        progress("register", 1, 1)
    steps["registration"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    run, events = _run_pipeline(drive, rig, reg.vehicle_from_rig, out, progress, pictures)
    steps["pipeline + scoring"] = time.perf_counter() - t0
    files = dict(run["files"])
    files["config"] = _write_config(out, drive.folder, rig_path, reg_path)
    files["rig"], files["registration"] = rig_path, reg_path
    files["report"] = out / "report.html"
    result = DemoResult(
        out,
        files,
        calibration,
        registration,
        run["tracking"],
        run["pipeline"],
        run["sync"],
        run["rates"],
        steps,
        events,
        0.0,
        [f"recordings in {out / 'recordings'}; calibration files in {out / 'calibration'}"],
    )
    result.wall_s = time.perf_counter() - start
    t0 = time.perf_counter()
    write_report(
        files["report"], result, run["stills"], run["evaluation"], run["output_ms"], settings
    )
    steps["report"] = time.perf_counter() - t0
    result.wall_s = time.perf_counter() - start
    return result
