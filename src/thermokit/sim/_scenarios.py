"""Scenario machinery: a scene seen by a rig over time → frames + ground truth on disk.

A :class:`Scenario` holds the scene, the rig and its pose over time, one
:class:`~thermokit.sim.ThermalSensor` per camera with its frame schedule, and the targets
whose points are ground truth. :func:`run` renders every frame in capture order, passes it
through the sensor model and (optionally) writes a :class:`thermokit.io.Recording` with the
ground truth: calibration files, tracks, MOTChallenge boxes, target corners, capture times.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera, Rig
from thermokit.geometry import invert_transform
from thermokit.io import Recording, VehicleSignals, write_vehicle_signals
from thermokit.io._recording import MOT_CLASSES
from thermokit.sim._objects import Scene, SceneObject
from thermokit.sim._pool import windowed_results
from thermokit.sim._render import RENDER_MODEL_VERSION, Renderer
from thermokit.sim._sensor import FrameTiming, SensorOutput, ThermalSensor
from thermokit.sim._targets import Target

#: How often tracks are sampled (seconds): the nominal frame period.
TRACK_PERIOD_S = 1.0 / 27.0


@dataclass(eq=False)
class Scenario:
    """Everything :func:`run` needs.

    Attributes
    ----------
    name : scenario name (``calibration``, ``blindspot``, ``parking``)
    scene : the world
    rig : cameras and ``rig_from_cam`` (ground truth)
    world_from_rig : t_s → (4, 4) rig pose
    sensors, schedules : per camera id
    targets : objects whose points are ground truth (boards, markers, buckets)
    duration_s : scenario length
    metadata : scenario description for ``recording.yaml``
    vehicle_from_rig : (4, 4) for vehicle scenarios (registration ground truth)
    world_from_vehicle : t_s → (4, 4) ego pose (vehicle scenarios)
    cam_shake : t_s → (3, 3) ``cam_nominal_from_cam`` rotation (mast in the wind)
    supersample : anti-aliasing of the renders
    tables : extra ground-truth tables (name → columns), e.g. board poses
    """

    name: str
    scene: Scene
    rig: Rig
    world_from_rig: Callable[[float], np.ndarray]
    sensors: dict[str, ThermalSensor]
    schedules: dict[str, list[FrameTiming]]
    targets: list[Target] = field(default_factory=list)
    duration_s: float = 0.0
    metadata: dict[str, Any] = field(default_factory=dict)
    vehicle_from_rig: np.ndarray | None = None
    world_from_vehicle: Callable[[float], np.ndarray] | None = None
    cam_shake: Callable[[float], np.ndarray] | None = None
    supersample: int = 2
    tables: dict[str, dict[str, list[Any]]] = field(default_factory=dict)

    def world_from_cam(self, camera_id: str, t_s: float) -> np.ndarray:
        """(4, 4) true camera pose at ``t_s`` (rig motion and wind shake included)."""
        pose = self.world_from_rig(t_s) @ self.rig.rig_from_cam[camera_id]
        if self.cam_shake is not None:
            pose = pose.copy()
            pose[:3, :3] = pose[:3, :3] @ self.cam_shake(t_s)
        return pose

    def frame_count(self) -> int:
        return sum(not t.dropped for s in self.schedules.values() for t in s)


@dataclass(frozen=True)
class SimFrame:
    """One simulated frame as it leaves the sensor, with its render (for tests / demos)."""

    camera_id: str
    timing: FrameTiming
    output: SensorOutput
    temperature_c: np.ndarray | None  # the noise-free render (None for a frozen NUC frame)


class _Truth:
    """Collects ground-truth rows while the frames are produced."""

    def __init__(self) -> None:
        self.corners: dict[str, list[Any]] = {k: [] for k in (
            "time_s", "camera_id", "frame_index", "target", "point_index", "x_m", "y_m", "z_m",
            "u_px", "v_px", "visible")}  # fmt: skip
        self.boxes: dict[str, dict[str, list[Any]]] = {}
        self.capture: dict[str, list[Any]] = {k: [] for k in (
            "camera_id", "frame_index", "capture_time_s", "timestamp_s", "nuc")}  # fmt: skip
        self.poses: dict[str, list[Any]] = {k: [] for k in (
            "camera_id", "frame_index", "time_s", "rx_rad", "ry_rad", "rz_rad", "x_m", "y_m",
            "z_m")}  # fmt: skip


#: Surface samples per shape (shapes are immutable and hashable: a pure cache).
_SAMPLES: dict[object, np.ndarray] = {}


#: Per object: (centre, radius) of a sphere holding all its surface samples (None: none).
_SPHERES: dict[SceneObject, tuple[np.ndarray, float] | None] = {}


def _object_sphere(obj: SceneObject) -> tuple[np.ndarray, float] | None:
    """A sphere (object frame) that contains every surface sample of the object's parts."""
    if obj in _SPHERES:
        return _SPHERES[obj]
    pts = []
    for part in obj.parts:
        s = part.shape.surface_samples()
        if len(s):
            pose = part.object_from_part
            pts.append(s @ pose[:3, :3].T + pose[:3, 3])
    sphere = None
    if pts:
        allp = np.concatenate(pts)
        centre = allp.mean(axis=0)
        radius = float(np.linalg.norm(allp - centre, axis=1).max())
        sphere = (centre, radius * (1 + 1e-6) + 1e-6)  # margin for rounding
    _SPHERES[obj] = sphere
    return sphere


def _object_box(
    renderer: Renderer, obj: SceneObject, cam_from_world: np.ndarray, t_s: float
) -> np.ndarray | None:
    """(4,) xyxy box of the object's projected surface samples, clipped to the image.

    A conservative search window: it may be larger than the in-image silhouette.
    """
    cam = renderer.camera
    world_from_object = obj.world_from_object(t_s)
    sphere = _object_sphere(obj)
    if sphere is not None:  # all samples behind the camera (z <= 0): none projects
        cam_from_object = cam_from_world @ world_from_object
        centre_z = cam_from_object[2, :3] @ sphere[0] + cam_from_object[2, 3]
        if centre_z + sphere[1] < 0:
            return None
    pts = []
    for part in obj.parts:
        s = _SAMPLES.get(part.shape)
        if s is None:
            s = _SAMPLES.setdefault(part.shape, part.shape.surface_samples())
        if len(s):
            pose = cam_from_world @ world_from_object @ part.object_from_part
            pts.append(s @ pose[:3, :3].T + pose[:3, 3])
    if not pts:
        return None
    uv, valid = cam.project(np.concatenate(pts), return_valid=True)
    if not valid.any():
        return None
    uv = uv[valid]
    w, h = cam.resolution_wh
    x0, y0 = np.maximum(uv.min(0), -0.5)
    x1, y1 = np.minimum(uv.max(0), (w - 0.5, h - 0.5))
    if x1 <= x0 or y1 <= y0:
        return None
    return np.array([x0, y0, x1, y1])


def _silhouette(
    renderer: Renderer, scenario: Scenario, obj_index: int, box: np.ndarray,
    world_from_cam: np.ndarray, object_map: np.ndarray, t_s: float,
) -> tuple[np.ndarray | None, float]:  # fmt: skip
    """The object rendered alone inside its projected box: its tight pixel box and visible fraction.

    The box is xyxy, pixel edges; the visible fraction is pixels in the full render / pixels
    alone.
    """
    c0, r0 = (int(np.ceil(v)) for v in box[:2])
    c1, r1 = (int(np.floor(v)) for v in box[2:])
    if c1 < c0 or r1 < r0:
        return None, 0.0
    grid = renderer._rays
    sl = (slice(r0, r1 + 1), slice(c0, c1 + 1))
    rays = np.stack([grid.x[sl].ravel(), grid.y[sl].ravel(), grid.z[sl].ravel()], 1)
    alone = Scene([scenario.scene.objects[obj_index]])
    depth, _ = renderer.cast(alone, world_from_cam, rays, t_s)
    hit = np.isfinite(depth).reshape(r1 - r0 + 1, c1 - c0 + 1)
    if not hit.any():
        return None, 0.0
    rows, cols = np.flatnonzero(hit.any(1)), np.flatnonzero(hit.any(0))
    tight = np.array([c0 + cols[0] - 0.5, r0 + rows[0] - 0.5, c0 + cols[-1] + 0.5,
                      r0 + rows[-1] + 0.5])  # fmt: skip
    visible = int(np.count_nonzero(object_map[sl][hit] == obj_index))
    return tight, min(1.0, visible / int(np.count_nonzero(hit)))


def _corners(
    scenario: Scenario, renderer: Renderer, camera_id: str, timing: FrameTiming,
    world_from_cam: np.ndarray, truth: _Truth,
) -> None:  # fmt: skip
    t = timing.capture_s
    cam_from_world = invert_transform(world_from_cam)
    for target in scenario.targets:
        if not target.obj.is_active(t):
            continue
        pts_w = target.points_world(t)
        pts_c = pts_w @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        uv, valid = renderer.camera.project(pts_c, return_valid=True)
        inside = valid & renderer.camera.in_image(np.nan_to_num(uv, nan=-1e9))
        visible = inside.copy()
        if inside.any():
            dist = np.linalg.norm(pts_c[inside], axis=1)
            depth, _ = renderer.cast(scenario.scene, world_from_cam,
                                       pts_c[inside] / dist[:, None], t)  # fmt: skip
            visible[inside] = depth >= dist - 0.01  # nothing in front of the point
        for k in range(len(pts_w)):
            c = truth.corners
            c["time_s"].append(t)
            c["camera_id"].append(camera_id)
            c["frame_index"].append(timing.frame_index)
            c["target"].append(target.name)
            c["point_index"].append(k)
            for axis, name in enumerate(("x_m", "y_m", "z_m")):
                c[name].append(float(pts_w[k, axis]))
            c["u_px"].append(float(uv[k, 0]) if valid[k] else np.nan)
            c["v_px"].append(float(uv[k, 1]) if valid[k] else np.nan)
            c["visible"].append(bool(visible[k]))


def _boxes(
    scenario: Scenario, renderer: Renderer, camera_id: str, timing: FrameTiming,
    world_from_cam: np.ndarray, object_map: np.ndarray, truth: _Truth,
) -> None:  # fmt: skip
    t = timing.capture_s
    cam_from_world = invert_transform(world_from_cam)
    rows = truth.boxes.setdefault(camera_id, {k: [] for k in (
        "frame_index", "object_id", "xyxy", "class_id", "visibility")})  # fmt: skip
    for index, obj in enumerate(scenario.scene.objects):
        if not (obj.tracked and obj.is_active(t)):
            continue
        box = _object_box(renderer, obj, cam_from_world, t)
        if box is None:
            continue
        box, vis = _silhouette(renderer, scenario, index, box, world_from_cam, object_map, t)
        if box is None or vis <= 0:
            continue
        rows["frame_index"].append(timing.frame_index)
        rows["object_id"].append(obj.object_id)
        rows["xyxy"].append(box)
        rows["class_id"].append(MOT_CLASSES.get(obj.class_name, -1))
        rows["visibility"].append(vis)


def _render_order(scenario: Scenario) -> list[tuple[str, FrameTiming]]:
    """Every captured frame ``(camera_id, timing)`` in capture-time order (ties: camera order)."""
    order = sorted(
        ((t.capture_s, k, cid, t) for k, (cid, sched) in enumerate(scenario.schedules.items())
         for t in sched if not t.dropped),
        key=lambda e: (e[0], e[1]),
    )  # fmt: skip
    return [(cid, timing) for _, _, cid, timing in order]


@dataclass
class _Rendered:
    """What rendering one frame gives: the rendered image and its ground-truth rows."""

    temperature_c: np.ndarray
    corners: dict[str, list[Any]] | None = None
    boxes: dict[str, list[Any]] | None = None


def _render_one(
    scenario: Scenario, renderer: Renderer, cid: str, timing: FrameTiming, with_truth: bool
) -> _Rendered:
    """Render one frame and, with ``with_truth``, its corner and box rows (a fresh _Truth)."""
    t = timing.capture_s
    world_from_cam = scenario.world_from_cam(cid, t)
    result = renderer.render(scenario.scene, world_from_cam, t)
    if not with_truth:
        return _Rendered(result.temperature_c)
    rows = _Truth()
    _corners(scenario, renderer, cid, timing, world_from_cam, rows)
    _boxes(scenario, renderer, cid, timing, world_from_cam, result.object_index, rows)
    return _Rendered(result.temperature_c, rows.corners, rows.boxes.get(cid))


#: What a render worker process needs (set by :func:`_init_worker`, inherited by fork).
_WORKER: dict[str, Any] = {}


def _init_worker(scenario: Scenario, renderers: dict[str, Renderer], with_truth: bool) -> None:
    _WORKER.update(scenario=scenario, renderers=renderers, with_truth=with_truth,
                   order=_render_order(scenario))  # fmt: skip


def _worker_render(k: int) -> _Rendered:
    w = _WORKER
    cid, timing = w["order"][k]
    return _render_one(w["scenario"], w["renderers"][cid], cid, timing, w["with_truth"])


def _pool_renders(
    scenario: Scenario, renderers: dict[str, Renderer], order: list[tuple[str, FrameTiming]],
    wanted: list[bool], with_truth: bool, workers: int,
) -> Iterator[_Rendered | None]:  # fmt: skip
    """Renders of ``order`` (None where not ``wanted``), in order, from ``workers`` processes.

    At most ``4 · workers`` frames are in flight, so memory stays bounded when the consumer
    is slower than the workers.
    """
    # warm up here, so that every worker inherits the compiled kernels and the ray tables
    # instead of loading / computing them again
    cid, timing = order[0]
    renderers[cid].render(scenario.scene, scenario.world_from_cam(cid, timing.capture_s),
                          timing.capture_s)  # fmt: skip
    for renderer in set(renderers.values()):
        renderer.prepare()
    context = multiprocessing.get_context("fork")  # the scenario holds closures: inherit it
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker,
                             initargs=(scenario, renderers, with_truth)) as pool:  # fmt: skip
        yield from windowed_results(pool, _worker_render, wanted, 4 * workers)


def frames(
    scenario: Scenario,
    *,
    renderers: dict[str, Renderer] | None = None,
    truth: _Truth | None = None,
    workers: int = 1,
) -> Iterator[SimFrame]:
    """Render and capture every frame of the scenario in capture-time order.

    ``workers`` > 1 renders in that many processes (fork; Linux and macOS) while this one
    runs the sensor models: the frames are the same as with one process (rendering is
    deterministic, every random draw happens here, in order).
    """
    workers = check_workers(workers)
    renderers = renderers or make_renderers(scenario)
    order = _render_order(scenario)
    with_truth = truth is not None
    # a frame is rendered unless the sensor will repeat a frozen NUC image: the first frame
    # of a camera always is (the sensor state is only known here, the test is repeated below)
    seen: set[str] = set()
    wanted = []
    for cid, timing in order:
        wanted.append(with_truth or not timing.nuc or cid not in seen)
        seen.add(cid)
    renders: Iterator[_Rendered | None]
    if workers > 1 and len(order) > 1 and _can_fork():
        renders = _pool_renders(scenario, renderers, order, wanted, with_truth, workers)
    else:
        renders = (
            _render_one(scenario, renderers[cid], cid, timing, with_truth) if want else None
            for (cid, timing), want in zip(order, wanted, strict=True)
        )
    for (cid, timing), rendered in zip(order, renders, strict=True):
        sensor = scenario.sensors[cid]
        t = timing.capture_s
        if rendered is None and sensor.needs_render(timing):  # (never: see ``wanted``)
            rendered = _render_one(scenario, renderers[cid], cid, timing, with_truth)
        temp = rendered.temperature_c if rendered is not None else None
        out = sensor.capture(temp if sensor.needs_render(timing) else None, timing)
        if truth is not None and rendered is not None:
            world_from_cam = scenario.world_from_cam(cid, t)
            for key, values in (rendered.corners or {}).items():
                truth.corners[key].extend(values)
            if rendered.boxes is not None:
                rows = truth.boxes.setdefault(cid, {k: [] for k in rendered.boxes})
                for key, values in rendered.boxes.items():
                    rows[key].extend(values)
            cap = truth.capture
            for key, value in (("camera_id", cid), ("frame_index", timing.frame_index),
                               ("capture_time_s", t), ("timestamp_s", timing.timestamp_s),
                               ("nuc", timing.nuc)):  # fmt: skip
                cap[key].append(value)
            if scenario.cam_shake is not None:
                rv = Rotation.from_matrix(scenario.cam_shake(t)).as_rotvec()
                p = truth.poses
                for key, value in (
                    ("camera_id", cid),
                    ("frame_index", timing.frame_index),
                    ("time_s", t),
                    ("rx_rad", rv[0]),
                    ("ry_rad", rv[1]),
                    ("rz_rad", rv[2]),
                    ("x_m", world_from_cam[0, 3]),
                    ("y_m", world_from_cam[1, 3]),
                    ("z_m", world_from_cam[2, 3]),
                ):
                    p[key].append(value)  # fmt: skip
        yield SimFrame(cid, timing, out, temp)


def _can_fork() -> bool:
    return "fork" in multiprocessing.get_all_start_methods()


def check_workers(workers: int) -> int:
    """Validate a render process count (≥ 1)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidInputError(
            f"workers must be an int >= 1 (render processes; 1 = render in this process), "
            f"got {workers!r}"
        )
    return workers


def make_renderers(scenario: Scenario) -> dict[str, Renderer]:
    """One renderer per distinct camera model (cameras with equal intrinsics share it)."""
    out: dict[str, Renderer] = {}
    for cid, cam in scenario.rig.cameras.items():
        if not isinstance(cam, PinholeCamera):
            raise InvalidInputError(f"the renderer needs a PinholeCamera, got {cam!r}")
        shared = next((r for r in out.values() if r.camera == cam), None)
        out[cid] = shared or Renderer(cam, supersample=scenario.supersample)
    return out


def _tracks(scenario: Scenario) -> dict[str, list[Any]]:
    cols: dict[str, list[Any]] = {k: [] for k in (
        "time_s", "object_id", "class", "x_m", "y_m", "z_m", "heading_rad", "speed_mps",
        "height_m")}  # fmt: skip
    world_from_vehicle = scenario.world_from_vehicle
    if world_from_vehicle is not None:
        for k in ("x_vehicle_m", "y_vehicle_m", "z_vehicle_m"):
            cols[k] = []
    n = int(np.floor(scenario.duration_s / TRACK_PERIOD_S)) + 1
    for i in range(n):
        t = i * TRACK_PERIOD_S
        vehicle_from_world = (
            invert_transform(world_from_vehicle(t)) if world_from_vehicle is not None else None
        )
        for obj in scenario.scene.objects:
            if not (obj.tracked and obj.is_active(t)):
                continue
            x, y, heading, speed = obj.trajectory.state(t)
            for key, value in (("time_s", t), ("object_id", obj.object_id),
                               ("class", obj.class_name), ("x_m", x), ("y_m", y), ("z_m", 0.0),
                               ("heading_rad", heading), ("speed_mps", speed),
                               ("height_m", obj.height_m)):  # fmt: skip
                cols[key].append(value)
            if vehicle_from_world is not None:
                p = vehicle_from_world @ np.array([x, y, 0.0, 1.0])
                cols["x_vehicle_m"].append(p[0])
                cols["y_vehicle_m"].append(p[1])
                cols["z_vehicle_m"].append(p[2])
    return cols


def _ego(scenario: Scenario) -> dict[str, list[Any]]:
    world_from_vehicle = scenario.world_from_vehicle
    if world_from_vehicle is None:
        raise InvalidInputError(
            f"scenario {scenario.name!r} has no ego vehicle (world_from_vehicle): no ego table"
        )
    cols: dict[str, list[Any]] = {"time_s": [], "x_m": [], "y_m": [], "heading_rad": []}
    n = int(np.floor(scenario.duration_s / TRACK_PERIOD_S)) + 1
    for i in range(n):
        t = i * TRACK_PERIOD_S
        pose = world_from_vehicle(t)
        cols["time_s"].append(t)
        cols["x_m"].append(pose[0, 3])
        cols["y_m"].append(pose[1, 3])
        cols["heading_rad"].append(float(np.arctan2(pose[1, 0], pose[0, 0])))
    return cols


def _vehicle_signals(scenario: Scenario) -> VehicleSignals:
    """What the ego car's CAN bus would say: yaw rate and speed every 1/27 s.

    Central differences of ``world_from_vehicle`` over ±1 ms.
    """
    pose, dt = scenario.world_from_vehicle, 1e-3
    t = np.arange(int(np.floor(scenario.duration_s / TRACK_PERIOD_S)) + 1) * TRACK_PERIOD_S
    a, b = np.stack([pose(x - dt) for x in t]), np.stack([pose(x + dt) for x in t])  # type: ignore[misc]
    dyaw = np.arctan2(b[:, 1, 0], b[:, 0, 0]) - np.arctan2(a[:, 1, 0], a[:, 0, 0])
    yaw_rate = (np.mod(dyaw + np.pi, 2 * np.pi) - np.pi) / (2 * dt)
    fwd = np.einsum("ni,ni->n", b[:, :3, 3] - a[:, :3, 3], a[:, :3, 0]) / (2 * dt)
    return VehicleSignals(t, yaw_rate, fwd)


def run(
    scenario: Scenario,
    out: str | Path,
    *,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
    on_frame: Callable[[SimFrame], None] | None = None,
    workers: int = 1,
) -> Recording:
    """Simulate ``scenario`` and write it as a recording with ground truth to ``out``.

    ``progress(done, total)`` is called after every frame; ``on_frame`` receives each
    :class:`SimFrame` (e.g. to build a video); ``workers`` render processes (see
    :func:`frames`: the recording does not depend on it). Returns the (closed) recording.
    """
    check_workers(workers)
    cams = dict(scenario.rig.cameras)
    radiometry = {cid: s.radiometry for cid, s in scenario.sensors.items()}
    metadata = {**scenario.metadata, "render_model_version": RENDER_MODEL_VERSION}
    rec = Recording.create(out, cams, radiometry=radiometry, metadata=metadata,
                           overwrite=overwrite)  # fmt: skip
    truth = _Truth()
    total = scenario.frame_count()
    with rec:
        rec.write_calibration_truth(scenario.rig, scenario.vehicle_from_rig)
        for done, frame in enumerate(frames(scenario, truth=truth, workers=workers), start=1):
            rec.append(frame.output.frame)
            if on_frame is not None:
                on_frame(frame)
            if progress is not None:
                progress(done, total)
        rec.write_table("capture_times", truth.capture)
        if scenario.targets:
            rec.write_table("corners", truth.corners)
        if any(o.tracked for o in scenario.scene.objects):
            rec.write_table("tracks", _tracks(scenario))
            for cid in scenario.rig.names:
                b = truth.boxes.get(cid, {k: [] for k in ("frame_index", "object_id", "xyxy",
                                                          "class_id", "visibility")})  # fmt: skip
                rec.write_boxes(cid, b["frame_index"], b["object_id"], b["xyxy"],
                                b["class_id"], b["visibility"])  # fmt: skip
        if scenario.world_from_vehicle is not None:
            rec.write_table("ego", _ego(scenario))
            write_vehicle_signals(Path(out), _vehicle_signals(scenario))
        if scenario.cam_shake is not None:
            rec.write_table("camera_poses", truth.poses)
        for name, cols in scenario.tables.items():
            rec.write_table(name, cols)
    return rec


def check_duration(duration_s: float) -> float:
    d = float(duration_s)
    if not np.isfinite(d) or d <= 0:
        raise InvalidInputError(f"duration must be > 0 seconds, got {duration_s!r}")
    if d > 3600:
        raise InvalidInputError(f"duration must be at most 3600 s, got {d}: split it")
    return d
