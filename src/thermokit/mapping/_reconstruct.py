"""RGB-D tracking and TSDF fusion on Open3D's tensor pipeline, with tracking-loss detection.

Tracking is Open3D's multi-scale RGB-D odometry, either **frame-to-model** (each frame against
a raycast of the TSDF built so far, ``t.pipelines.slam.Model.track_frame_to_model``) or
**frame-to-frame** (``t.pipelines.odometry.rgbd_odometry_multi_scale`` against the previous
frame). Fusion is ``t.geometry.VoxelBlockGrid`` TSDF integration with colour. A frame whose
odometry fits badly (fitness below ``min_fitness``), or whose pose jumps more than the rig can
move in one frame period, is *lost*: it is neither integrated nor given a pose, the next frame
is tracked from the last good pose, and the run of lost frames is reported as a skipped span.
Open3D is imported here only (``import thermokit`` stays light).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.mapping._frames import RGBDFrame
from thermokit.mapping._open3d import open3d
from thermokit.mapping._trajectory import Trajectory

TRACKING_MODES = ("frame-to-model", "frame-to-frame")
ODOMETRY_METHODS = ("hybrid", "point-to-plane", "intensity")


@dataclass(frozen=True)
class ReconstructionConfig:
    """Settings of :func:`reconstruct` (defaults measured on livingroom1_micro, docs/mapping.md).

    Parameters
    ----------
    voxel_size_m : TSDF voxel edge, metres.
    depth_min_m, depth_max_m : depth range used for tracking and fusion, metres.
    tracking : ``frame-to-model`` or ``frame-to-frame``.
    method : ``hybrid`` (depth + intensity), ``point-to-plane`` or ``intensity``; frames
        without colour always use ``point-to-plane``.
    iterations : Gauss–Newton iterations per pyramid level, coarse to fine is last to first
        (Open3D's order: finest level first).
    depth_diff_m : largest depth difference of a correspondence, metres.
    trunc_voxel_multiplier : TSDF truncation in voxels.
    block_count : initial voxel-block capacity (the hash map grows when needed).
    min_fitness : odometry fitness (inlier fraction) below which a frame is lost.
    max_step_m, max_step_deg : largest motion between consecutive frames before a frame is
        lost (a jump), per frame period of 1/30 s — scaled by the actual time step.
    exposure_compensation : undo auto-exposure: each frame's colour is scaled by its
        brightness ratio to the last tracked frame (:func:`exposure_ratio`), cumulatively.
    dark_luma : frames whose mean colour luma (0–1) is below this are tracked on depth only
        (point-to-plane): in the dark the intensity term sees only sensor noise.
    """

    voxel_size_m: float = 0.01
    depth_min_m: float = 0.1
    depth_max_m: float = 4.0
    tracking: str = "frame-to-frame"
    method: str = "hybrid"
    iterations: tuple[int, ...] = (30, 20, 10)
    depth_diff_m: float = 0.07
    trunc_voxel_multiplier: float = 8.0
    block_count: int = 40000
    min_fitness: float = 0.3
    max_step_m: float = 0.15
    max_step_deg: float = 15.0
    dark_luma: float = 0.04
    exposure_compensation: bool = True

    def __post_init__(self) -> None:
        if self.tracking not in TRACKING_MODES:
            raise InvalidInputError(
                f"tracking must be one of {', '.join(TRACKING_MODES)}, got {self.tracking!r}"
            )
        if self.method not in ODOMETRY_METHODS:
            raise InvalidInputError(
                f"method must be one of {', '.join(ODOMETRY_METHODS)}, got {self.method!r}"
            )
        for name in (
            "voxel_size_m",
            "depth_max_m",
            "depth_diff_m",
            "trunc_voxel_multiplier",
            "max_step_m",
            "max_step_deg",
        ):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0 <= self.depth_min_m < self.depth_max_m:
            raise InvalidInputError(
                f"need 0 <= depth_min_m < depth_max_m, got {self.depth_min_m}, {self.depth_max_m}"
            )
        if not 0 <= self.min_fitness < 1:
            raise InvalidInputError(f"min_fitness must be in [0, 1), got {self.min_fitness}")
        if not self.iterations or any(int(i) < 1 for i in self.iterations):
            raise InvalidInputError(f"iterations must be positive ints, got {self.iterations}")


@dataclass
class FrameTrack:
    """What tracking said about one frame."""

    frame_index: int
    timestamp_s: float
    fitness: float
    inlier_rmse_m: float
    status: str  # "ok", "first", or a loss reason: "low_fitness", "jump", "odometry_failed"


@dataclass
class Reconstruction:
    """The result of :func:`reconstruct`.

    Attributes
    ----------
    trajectory : Trajectory of the tracked (integrated) frames, world = first frame's camera.
    tracks : list of FrameTrack, one per frame given (lost ones included).
    lost_spans : list of (first_frame_index, last_frame_index, reason)
    grid : the Open3D ``t.geometry.VoxelBlockGrid``
    config : the settings used
    seconds : dict of wall time per stage (``tracking``, ``integration``)
    """

    trajectory: Trajectory
    tracks: list[FrameTrack]
    lost_spans: list[tuple[int, int, str]]
    grid: Any
    config: ReconstructionConfig
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def frames_lost(self) -> int:
        """Number of frames that tracking lost (not integrated)."""
        return sum(t.status not in ("ok", "first") for t in self.tracks)


def _o3d() -> Any:
    o3d = open3d()

    return o3d


def _method(o3d: Any, name: str) -> Any:
    m = o3d.t.pipelines.odometry.Method
    return {"hybrid": m.Hybrid, "point-to-plane": m.PointToPlane, "intensity": m.Intensity}[name]


def _colour_f32(frame: RGBDFrame, gain: float = 1.0) -> np.ndarray:
    """Colour as float32 0–1, multiplied by ``gain`` (exposure compensation), clipped."""
    if frame.rgb is None:
        h, w = frame.depth_m.shape
        return np.full((h, w, 3), 0.5, dtype=np.float32)
    rgb = np.ascontiguousarray(frame.rgb, dtype=np.float32) / np.float32(255.0)
    if gain != 1.0:
        rgb = np.clip(rgb * np.float32(gain), 0.0, 1.0)
    return rgb


def _grey_small(frame: RGBDFrame) -> np.ndarray | None:
    if frame.rgb is None:
        return None
    return (
        frame.rgb[::4, ::4].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32) / 255.0
    )


def exposure_ratio(previous: np.ndarray, current: np.ndarray) -> float:
    """Brightness ratio current / previous of two consecutive grey images (0–1).

    The median of the per-pixel ratio over pixels that are flat (small gradient) and
    unsaturated in both: at 30 Hz consecutive frames see nearly the same surfaces at the same
    pixels, so flat regions change by the exposure only, while edges and newly visible
    content — which move with the camera — are left out. 1.0 when too few pixels qualify.
    """
    gy_p, gx_p = np.gradient(previous)
    gy_c, gx_c = np.gradient(current)
    flat = (np.hypot(gx_p, gy_p) < 0.01) & (np.hypot(gx_c, gy_c) < 0.01)
    ok = flat & (previous > 0.05) & (previous < 0.95) & (current > 0.05) & (current < 0.95)
    if np.count_nonzero(ok) < 200:
        return 1.0
    return float(np.median(current[ok] / previous[ok]))


def _lit(frame: RGBDFrame, dark_luma: float) -> bool:
    """The frame has colour bright enough for the intensity term."""
    if frame.rgb is None:
        return False
    luma = frame.rgb[::4, ::4].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    return float(luma.mean()) / 255.0 >= dark_luma


def _rotation_deg(rel: np.ndarray) -> float:
    c = (np.trace(rel[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


class _Integrator:
    """A VoxelBlockGrid wrapped in Open3D's slam.Model (raycasting for frame-to-model)."""

    def __init__(self, o3d: Any, config: ReconstructionConfig, frame: RGBDFrame) -> None:
        self.o3d = o3d
        self.config = config
        self.device = o3d.core.Device("CPU:0")
        k = frame.camera.K
        self.K = o3d.core.Tensor(np.ascontiguousarray(k, dtype=np.float64))
        h, w = frame.depth_m.shape
        self.model = o3d.t.pipelines.slam.Model(
            config.voxel_size_m, 16, config.block_count, o3d.core.Tensor(np.eye(4)), self.device
        )
        self.input = o3d.t.pipelines.slam.Frame(h, w, self.K, self.device)
        self.raycast = o3d.t.pipelines.slam.Frame(h, w, self.K, self.device)
        self.criteria = [
            o3d.t.pipelines.odometry.OdometryConvergenceCriteria(int(i)) for i in config.iterations
        ]

    def set_frame(self, frame: RGBDFrame, gain: float = 1.0) -> None:
        img = self.o3d.t.geometry.Image
        self.input.set_data_from_image("depth", img(frame.depth_m))
        self.input.set_data_from_image("color", img(_colour_f32(frame, gain)))

    def track_to_model(self, method: str) -> Any:
        c = self.config
        return self.model.track_frame_to_model(
            self.input,
            self.raycast,
            1.0,
            c.depth_max_m,
            c.depth_diff_m,
            _method(self.o3d, method),
            self.criteria,
        )

    def integrate(self, index: int, world_from_cam: np.ndarray) -> None:
        c = self.config
        self.model.update_frame_pose(index, self.o3d.core.Tensor(world_from_cam))
        self.model.integrate(self.input, 1.0, c.depth_max_m, c.trunc_voxel_multiplier)

    def synthesize(self) -> None:
        c = self.config
        self.model.synthesize_model_frame(
            self.raycast, 1.0, c.depth_min_m, c.depth_max_m, c.trunc_voxel_multiplier, True
        )


def reconstruct(
    frames: Iterable[RGBDFrame],
    config: ReconstructionConfig | None = None,
    *,
    on_frame: Callable[[FrameTrack], None] | None = None,
) -> Reconstruction:
    """Track RGB-D frames and fuse them into a TSDF.

    Parameters
    ----------
    frames : iterable of RGBDFrame, in time order, all with the same camera
    config : ReconstructionConfig or None (defaults)
    on_frame : called after each frame with its :class:`FrameTrack` (progress bars)

    Returns
    -------
    Reconstruction
        The world frame is the first frame's camera frame (its pose is the identity).

    Raises
    ------
    ThermokitError
        No frame given, or fewer than 2 frames could be tracked.
    """
    config = ReconstructionConfig() if config is None else config
    o3d = _o3d()
    odo = o3d.t.pipelines.odometry
    tracks: list[FrameTrack] = []
    poses: list[np.ndarray] = []
    stamps: list[float] = []
    indices: list[int] = []
    seconds = {"tracking": 0.0, "integration": 0.0}
    integ: _Integrator | None = None
    world_from_last = np.eye(4)
    last_t = 0.0
    prev_rgbd: Any = None
    prev_lit = False
    prev_grey: np.ndarray | None = None
    prev_gain = 1.0
    first_wh = (0, 0)
    for frame in frames:
        if integ is None:
            integ = _Integrator(o3d, config, frame)
            first_wh = frame.camera.resolution_wh
            integ.set_frame(frame)
            t0 = time.perf_counter()
            integ.integrate(0, np.eye(4))
            if config.tracking == "frame-to-model":
                integ.synthesize()
            seconds["integration"] += time.perf_counter() - t0
            track = FrameTrack(frame.frame_index, frame.timestamp_s, 1.0, 0.0, "first")
            poses.append(np.eye(4))
            stamps.append(frame.timestamp_s)
            indices.append(frame.frame_index)
            last_t = frame.timestamp_s
            prev_grey = _grey_small(frame)
            if config.tracking == "frame-to-frame":
                prev_rgbd = _rgbd(o3d, frame)
                prev_lit = _lit(frame, config.dark_luma)
            tracks.append(track)
            if on_frame is not None:
                on_frame(track)
            continue
        if frame.camera.resolution_wh != first_wh:
            raise InvalidInputError(
                f"frame {frame.frame_index} is {frame.camera.resolution_wh}, the first was "
                f"{first_wh}: one reconstruction needs one depth camera"
            )
        lit = _lit(frame, config.dark_luma)
        # Frame-to-frame, the intensity term needs colour in both frames.
        both_lit = lit and (prev_lit or config.tracking == "frame-to-model")
        method = config.method if both_lit else "point-to-plane"
        # Exposure: this frame's brightness relative to the last tracked one, undone.
        grey = _grey_small(frame)
        gain = prev_gain
        if config.exposure_compensation and grey is not None and prev_grey is not None:
            gain = prev_gain / max(exposure_ratio(prev_grey, grey), 1e-3)
        integ.set_frame(frame, gain)
        t0 = time.perf_counter()
        status = "ok"
        try:
            if config.tracking == "frame-to-model":
                result = integ.track_to_model(method)
                world_from_cam = world_from_last @ result.transformation.numpy()
            else:
                cur = _rgbd(o3d, frame, gain)
                result = odo.rgbd_odometry_multi_scale(
                    cur,
                    prev_rgbd,
                    integ.K,
                    o3d.core.Tensor(np.eye(4)),
                    1.0,
                    config.depth_max_m,
                    integ.criteria,
                    _method(o3d, method),
                    odo.OdometryLossParams(config.depth_diff_m),
                )
                world_from_cam = world_from_last @ result.transformation.numpy()
            fitness, rmse = float(result.fitness), float(result.inlier_rmse)
        except RuntimeError:
            fitness, rmse, status = 0.0, float("nan"), "odometry_failed"
            world_from_cam = world_from_last
        seconds["tracking"] += time.perf_counter() - t0
        if status == "ok":
            steps = max(1.0, (frame.timestamp_s - last_t) * 30.0)
            rel = np.linalg.inv(world_from_last) @ world_from_cam
            if not np.all(np.isfinite(world_from_cam)):
                status = "odometry_failed"
            elif fitness < config.min_fitness:
                status = "low_fitness"
            elif (
                np.linalg.norm(rel[:3, 3]) > config.max_step_m * steps
                or _rotation_deg(rel) > config.max_step_deg * steps
            ):
                status = "jump"
        track = FrameTrack(frame.frame_index, frame.timestamp_s, fitness, rmse, status)
        tracks.append(track)
        if status == "ok":
            t0 = time.perf_counter()
            integ.integrate(len(poses), world_from_cam)
            if config.tracking == "frame-to-model":
                integ.synthesize()
            else:
                prev_rgbd = cur
                prev_lit = lit
            if grey is not None:
                prev_grey, prev_gain = grey, gain
            seconds["integration"] += time.perf_counter() - t0
            poses.append(world_from_cam)
            stamps.append(frame.timestamp_s)
            indices.append(frame.frame_index)
            world_from_last = world_from_cam
            last_t = frame.timestamp_s
        if on_frame is not None:
            on_frame(track)
    if integ is None:
        raise ThermokitError("no RGB-D frame to reconstruct: check the input (see skipped frames)")
    if len(poses) < 2:
        raise ThermokitError(
            f"tracking kept only {len(poses)} of {len(tracks)} frames: the odometry diverged "
            "from the start; try tracking='frame-to-frame' (--tracking), a larger depth_max_m "
            "(--depth-max) or min_fitness lower (--min-fitness)"
        )
    return Reconstruction(
        Trajectory(np.array(stamps), np.array(poses), np.array(indices)),
        tracks,
        lost_spans(tracks),
        integ.model.voxel_grid,
        config,
        seconds,
    )


def _rgbd(o3d: Any, frame: RGBDFrame, gain: float = 1.0) -> Any:
    img = o3d.t.geometry.Image
    return o3d.t.geometry.RGBDImage(img(_colour_f32(frame, gain)), img(frame.depth_m))


def lost_spans(tracks: list[FrameTrack]) -> list[tuple[int, int, str]]:
    """Runs of consecutive lost frames: ``(first_frame_index, last_frame_index, reason)``.

    The reason is the first lost frame's status.
    """
    spans: list[tuple[int, int, str]] = []
    start: FrameTrack | None = None
    prev: FrameTrack | None = None
    for track in [*tracks, None]:
        lost = track is not None and track.status not in ("ok", "first")
        if lost and start is None:
            start = track
        elif not lost and start is not None:
            assert prev is not None
            spans.append((start.frame_index, prev.frame_index, start.status))
            start = None
        prev = track
    return spans
