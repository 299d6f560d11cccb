"""The mapping run: RGB-D → trajectory + TSDF → mesh → thermal poses → per-vertex temperature."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.calib import dejitter_timestamps
from thermokit.camera import PinholeCamera
from thermokit.io import Recording
from thermokit.mapping import (
    MAX_INCIDENCE_DEG,
    OUTLIER_K,
    POSE_METHODS,
    FrameTrack,
    Mesh,
    Reconstruction,
    ReconstructionConfig,
    RGBDSequence,
    TemperatureProjector,
    ThermalView,
    Trajectory,
    VertexTemperatures,
    absolute_trajectory_error,
    extract_mesh,
    interpolate_poses,
    open_rgbd,
    read_time_offset,
    reconstruct,
    recording_camera,
    recording_extrinsics,
    thermal_frames,
)


@dataclass(frozen=True)
class MappingOptions:
    """Everything :func:`run_mapping` can be told.

    Parameters
    ----------
    reconstruction : tracking and TSDF settings
    max_triangles : quadric decimation target (None: keep the full mesh)
    weight_threshold : TSDF weight below which voxels are dropped from the mesh
    intrinsics : depth intrinsics file (None: the data's own)
    depth_scale, frame_rate : for layouts that need them (see ``open_rgbd``)
    thermal_camera : thermal camera id in a recording (None: no temperature)
    thermal_intrinsics : thermal calibration YAML (None: ``groundtruth/cameras/<id>.yaml``)
    depth_from_thermal : transform file (None: ``groundtruth/rig.yaml``)
    time_offset_s : ``t_depth = t_thermal + offset`` (None: from ``time_calibration``)
    time_calibration : YAML with the offset (None: ``groundtruth/time.yaml``, else 0)
    dejitter : de-jitter thermal timestamps with ``thermokit.calib.dejitter_timestamps``
        when that is available
    pose_method : ``spline`` / ``linear`` / ``nearest``
    max_pose_gap_s : a thermal frame between two tracked poses further apart is skipped
    max_incidence_deg, skip_nuc, ray_stride, outlier_k : see ``TemperatureProjector``
    """

    reconstruction: ReconstructionConfig = field(default_factory=ReconstructionConfig)
    max_triangles: int | None = 300_000
    weight_threshold: float = 3.0
    intrinsics: str | Path | None = None
    depth_scale: float | None = None
    frame_rate: float = 30.0
    depth_camera: str = "depth"
    colour_camera: str | None = "rgb"
    thermal_camera: str | None = "thermal"
    thermal_intrinsics: str | Path | None = None
    depth_from_thermal: str | Path | None = None
    time_offset_s: float | None = None
    time_calibration: str | Path | None = None
    dejitter: bool = True
    pose_method: str = "spline"
    max_pose_gap_s: float = 0.25
    max_incidence_deg: float | None = MAX_INCIDENCE_DEG
    skip_nuc: bool = True
    ray_stride: int = 2
    outlier_k: float | None = OUTLIER_K

    def __post_init__(self) -> None:
        if self.pose_method not in POSE_METHODS:
            raise InvalidInputError(
                f"pose_method must be one of {', '.join(POSE_METHODS)}, got {self.pose_method!r}"
            )
        if not self.max_pose_gap_s > 0:
            raise InvalidInputError(f"max_pose_gap_s must be > 0, got {self.max_pose_gap_s}")


@dataclass
class ThermalSummary:
    """What happened to the thermal frames."""

    camera_id: str
    frames: int = 0
    used: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    time_offset_s: float = 0.0
    time_offset_source: str = "none"
    dejittered: bool = False
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)


@dataclass
class MappingResult:
    """The outputs of one mapping run (written by ``write_outputs``)."""

    source: Path
    sequence: RGBDSequence
    reconstruction: Reconstruction
    mesh: Mesh
    temperatures: VertexTemperatures | None
    thermal: ThermalSummary | None
    ate: dict[str, float] | None
    ate_aligned: dict[str, float] | None
    seconds: dict[str, float]
    notes: list[str] = field(default_factory=list)

    @property
    def trajectory(self) -> Trajectory:
        """Tracked depth-camera poses (world = first depth frame's camera frame)."""
        return self.reconstruction.trajectory


Progress = Callable[[str, int, int | None], None]


def thermal_poses(
    rec: Recording,
    trajectory: Trajectory,
    options: MappingOptions,
) -> tuple[dict[int, tuple[float, np.ndarray | None]], ThermalSummary, PinholeCamera]:
    """Pose of every thermal frame.

    Returns ``frame_index → (time on the depth clock, world_from_thermal)`` — the pose is None
    outside the tracked span or in a tracking gap — with a summary and the thermal camera.
    """
    cam_id = options.thermal_camera
    assert cam_id is not None
    thermal_frames(rec, cam_id)  # checks that the camera exists and is thermal
    summary = ThermalSummary(cam_id)
    camera = recording_camera(rec, cam_id, options.thermal_intrinsics)
    depth_from_thermal = recording_extrinsics(
        rec, options.depth_camera, cam_id, options.depth_from_thermal
    )
    if depth_from_thermal is None:
        raise ThermokitError(
            f"no extrinsics between {options.depth_camera!r} and {cam_id!r} in {rec.folder}: "
            "pass --thermal-extrinsics (a transform YAML from thermokit calibrate thermal-depth)"
        )
    if options.time_offset_s is not None:
        summary.time_offset_s, summary.time_offset_source = (
            float(options.time_offset_s),
            "--time-offset",
        )
    else:
        tfile = (
            Path(options.time_calibration)
            if options.time_calibration
            else rec.folder / "groundtruth" / "time.yaml"
        )
        if tfile.is_file():
            summary.time_offset_s = read_time_offset(tfile, cam_id)
            summary.time_offset_source = str(tfile)
        elif options.time_calibration:
            raise InvalidInputError(f"time calibration {tfile} does not exist")
    index, stamps, _ = rec.index(cam_id)  # frame-index order, as de-jitter wants it
    times = stamps
    if options.dejitter and len(stamps) >= 3:
        try:
            times = dejitter_timestamps(stamps, index).timestamps_s
            summary.dejittered = True
        except InvalidInputError as exc:  # e.g. arrival times that go backwards
            summary.notes.append(f"thermal timestamps not de-jittered: {exc}")
    times = times + summary.time_offset_s
    poses, valid = interpolate_poses(
        trajectory,
        times,
        method=options.pose_method,
        max_gap_s=options.max_pose_gap_s,
        return_valid=True,
    )
    out: dict[int, tuple[float, np.ndarray | None]] = {}
    for i, t, p, ok in zip(index, times, poses, valid, strict=True):
        out[int(i)] = (float(t), p @ depth_from_thermal if ok else None)
    return out, summary, camera


def run_mapping(
    source: str | Path,
    options: MappingOptions | None = None,
    *,
    progress: Progress | None = None,
) -> MappingResult:
    """Map an RGB-D(+thermal) sequence.

    Parameters
    ----------
    source : a folder in any layout ``thermokit.mapping.open_rgbd`` reads
    options : MappingOptions or None (defaults)
    progress : called as ``progress(stage, done, total)`` (stages ``tracking``, ``mesh``,
        ``thermal``)

    Returns
    -------
    MappingResult
    """
    options = MappingOptions() if options is None else options
    source = Path(source)
    seconds: dict[str, float] = {}
    seq = open_rgbd(
        source,
        intrinsics=options.intrinsics,
        depth_scale=options.depth_scale,
        frame_rate=options.frame_rate,
        depth_camera=options.depth_camera,
        colour_camera=options.colour_camera,
    )
    total = len(seq)
    done = [0]

    def on_frame(_: FrameTrack) -> None:
        done[0] += 1
        if progress is not None:
            progress("tracking", done[0], total)

    t0 = time.perf_counter()
    recon = reconstruct(seq, options.reconstruction, on_frame=on_frame)
    seconds["reconstruction"] = time.perf_counter() - t0
    if progress is not None:
        progress("mesh", 0, 1)
    t0 = time.perf_counter()
    mesh = extract_mesh(
        recon.grid, weight_threshold=options.weight_threshold, max_triangles=options.max_triangles
    )
    seconds["mesh"] = time.perf_counter() - t0
    if progress is not None:
        progress("mesh", 1, 1)
    ate = ate_aligned = None
    if seq.reference is not None:
        try:
            ate = absolute_trajectory_error(recon.trajectory, seq.reference)
            ate_aligned = absolute_trajectory_error(recon.trajectory, seq.reference, align=True)
        except InvalidInputError:
            ate = ate_aligned = None
    temps: VertexTemperatures | None = None
    thermal: ThermalSummary | None = None
    notes = list(seq.notes)
    if seq.layout == "recording" and options.thermal_camera is not None:
        rec = Recording.open(source)
        if options.thermal_camera in rec.camera_ids:
            t0 = time.perf_counter()
            temps, thermal = _project(rec, recon.trajectory, mesh, options, progress)
            thermal.seconds = time.perf_counter() - t0
            seconds["thermal"] = thermal.seconds
        else:
            notes.append(f"no thermal camera {options.thermal_camera!r}: mesh without temperature")
    if temps is not None:
        mesh.properties["temperature"] = temps.temperature_c
        mesh.properties["temperature_count"] = temps.count.astype(np.float32)
        mesh.properties["temperature_spread"] = temps.spread_c
    return MappingResult(source, seq, recon, mesh, temps, thermal, ate, ate_aligned, seconds, notes)


def _project(
    rec: Recording,
    trajectory: Trajectory,
    mesh: Mesh,
    options: MappingOptions,
    progress: Progress | None,
) -> tuple[VertexTemperatures, ThermalSummary]:
    poses, summary, camera = thermal_poses(rec, trajectory, options)
    proj = TemperatureProjector(
        mesh,
        max_incidence_deg=options.max_incidence_deg,
        skip_nuc=options.skip_nuc,
        stride=options.ray_stride,
        outlier_k=options.outlier_k,
    )
    skipped: dict[str, int] = {}
    total = len(poses)
    n = 0
    assert options.thermal_camera is not None
    for frame in thermal_frames(rec, options.thermal_camera):
        n += 1
        entry = poses.get(frame.frame_index)
        if entry is None or entry[1] is None:
            skipped["no_pose"] = skipped.get("no_pose", 0) + 1
        elif frame.image.shape != (camera.resolution_wh[1], camera.resolution_wh[0]):
            skipped["size_mismatch"] = skipped.get("size_mismatch", 0) + 1
        else:
            view = ThermalView(
                frame.image, entry[1], camera, frame.nuc, frame.frame_index, entry[0]
            )
            if not proj.add(view):
                skipped["nuc"] = skipped.get("nuc", 0) + 1
        if progress is not None:
            progress("thermal", n, total)
    result = proj.result()
    result.frames_skipped_pose = skipped.get("no_pose", 0)
    unread = len(poses) - n
    if unread > 0:
        skipped["unreadable"] = unread
    summary.frames = len(poses)
    summary.used = result.frames_used
    summary.skipped = skipped
    if result.frames_used == 0:
        result.notes.append("no thermal frame could be used: the mesh carries no temperature")
    return result, summary
