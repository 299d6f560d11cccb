"""Render the ``room`` scenario and write it as one recording (depth, rgb, thermal) + truth.

Frames are produced in capture-time order. Rendering a frame (ray tracing, depth noise,
visible shading, thermal shading) depends only on the scenario and the frame (each depth
frame draws its noise from its own seeded generator), so it can run in worker processes;
the stateful sensor parts — the colour camera's auto-exposure and noise, the thermal
camera's fixed-pattern noise and NUC freeze — run here, in order. The recording is the same
for any number of workers.

Ground truth (``groundtruth/``): ``cameras/*.yaml``, ``rig.yaml``, ``trajectory.txt`` (TUM:
``world_from_depth`` at the depth frames' times), ``trajectory_rgb.txt`` and
``trajectory_thermal.txt`` (each camera's pose at its true capture times, depth clock),
``capture_times.csv``, ``rgb_exposure.csv``, ``time.yaml``, ``scene.ply`` and, for the
``timecal`` variant, ``target_track.csv`` (the ball's centre at every capture).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from thermokit.geometry import quaternion_from_transform
from thermokit.io import Recording, write_ply
from thermokit.sim._objects import PosedPart
from thermokit.sim._pool import windowed_results
from thermokit.sim._render import RENDER_MODEL_VERSION, Renderer
from thermokit.sim._room_depth import kinect_depth
from thermokit.sim._room_kernels import trace_tight
from thermokit.sim._room_mesh import scene_mesh
from thermokit.sim._scenario_room import CAMERAS, RoomScenario
from thermokit.sim._scenarios import check_workers
from thermokit.sim._sensor import FrameTiming
from thermokit.sim._visible import ColorSensor, radiance, surface_hits
from thermokit.thermal import ThermalFrame

_CAMERA_CODE = {"depth": 1, "rgb": 2, "thermal": 3}
#: thermal renders: no sub-pixel anti-aliasing (cost), a 0.7 px optical blur
THERMAL_PSF_PX = 0.7


@dataclass(frozen=True)
class RoomFrame:
    """One frame as written: camera, timing and the image (depth m / RGB u8 / counts)."""

    camera_id: str
    timing: FrameTiming
    image: np.ndarray
    exposure: float | None = None
    thermal: ThermalFrame | None = None


def make_room_renderers(scenario: RoomScenario) -> dict[str, Renderer]:
    """One renderer per camera (thermal with its optical blur, the others point-sampled)."""
    cams = scenario.rig.cameras
    return {
        "depth": Renderer(cams["depth"], supersample=1, psf_sigma_px=0.0),  # type: ignore[arg-type]
        "rgb": Renderer(cams["rgb"], supersample=1, psf_sigma_px=0.0),  # type: ignore[arg-type]
        "thermal": Renderer(cams["thermal"], supersample=1, psf_sigma_px=THERMAL_PSF_PX),  # type: ignore[arg-type]
    }


def _trace(
    renderer: Renderer, scenario: RoomScenario, pose: np.ndarray, t_s: float
) -> tuple[np.ndarray, np.ndarray, list[PosedPart]]:
    """:meth:`Renderer.trace` with the room's tight culling (same result, faster)."""
    parts = scenario.room.scene.posed_parts(t_s)
    depth, index = trace_tight(renderer, parts, pose)
    return depth, index, parts


def _rays(renderer: Renderer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = renderer._rays
    return r.x.ravel(), r.y.ravel(), r.z.ravel()


def render_depth(scenario: RoomScenario, renderer: Renderer, timing: FrameTiming) -> np.ndarray:
    """(H, W) float32 noisy depth (z, metres, 0 = none) of one depth frame."""
    t = timing.capture_s
    pose = scenario.site_from_cam("depth", t)
    dist, index, parts = _trace(renderer, scenario, pose, t)
    hits = surface_hits(
        parts, scenario.room.looks, _rays(renderer), pose, dist.ravel(), index.ravel()
    )
    h, w = dist.shape
    z = dist * renderer._rays.z
    rng = np.random.default_rng([scenario.seed, _CAMERA_CODE["depth"], timing.frame_index])
    return kinect_depth(
        z,
        hits.cos_incidence.reshape(h, w),
        hits.dropout.reshape(h, w),
        renderer.camera.fx,
        rng,
        scenario.depth_noise,
    )


def render_rgb(scenario: RoomScenario, renderer: Renderer, timing: FrameTiming) -> np.ndarray:
    """(H, W, 3) float32 linear radiance seen by the colour camera (before the sensor)."""
    t = timing.capture_s
    pose = scenario.site_from_cam("rgb", t)
    dist, index, parts = _trace(renderer, scenario, pose, t)
    room = scenario.room
    lighting = room.lighting_dark if scenario.dark else room.lighting
    rays = _rays(renderer)
    hits = surface_hits(
        parts, room.looks, rays, pose, dist.ravel(), index.ravel(), lighting=lighting
    )
    h, w = dist.shape
    return radiance(hits, rays, pose, lighting).reshape(h, w, 3)


def render_thermal(scenario: RoomScenario, renderer: Renderer, timing: FrameTiming) -> np.ndarray:
    """(H, W) float32 apparent temperature, °C, of one thermal frame."""
    t = timing.capture_s
    return renderer.render(
        scenario.room.scene, scenario.site_from_cam("thermal", t), t
    ).temperature_c


_RENDER = {"depth": render_depth, "rgb": render_rgb, "thermal": render_thermal}


def _order(scenario: RoomScenario) -> list[tuple[str, FrameTiming]]:
    jobs = [
        (t.capture_s, k, cid, t) for k, cid in enumerate(CAMERAS) for t in scenario.schedules[cid]
    ]
    jobs.sort(key=lambda e: (e[0], e[1]))
    return [(cid, t) for _, _, cid, t in jobs]


def _wanted(order: list[tuple[str, FrameTiming]]) -> list[bool]:
    """Frames to render: all but thermal NUC frames after the camera's first frame (frozen)."""
    seen = False
    out = []
    for cid, timing in order:
        if cid == "thermal":
            out.append(not timing.nuc or not seen)
            seen = True
        else:
            out.append(True)
    return out


_WORKER: dict[str, Any] = {}


def _init_worker(scenario: RoomScenario, renderers: dict[str, Renderer]) -> None:
    _WORKER.update(scenario=scenario, renderers=renderers, order=_order(scenario))


def _worker_render(k: int) -> np.ndarray:
    cid, timing = _WORKER["order"][k]
    return _RENDER[cid](_WORKER["scenario"], _WORKER["renderers"][cid], timing)


def _renders(
    scenario: RoomScenario,
    renderers: dict[str, Renderer],
    order: list[tuple[str, FrameTiming]],
    wanted: list[bool],
    workers: int,
) -> Iterator[np.ndarray | None]:
    if workers == 1 or len(order) < 2 or "fork" not in multiprocessing.get_all_start_methods():
        for (cid, timing), want in zip(order, wanted, strict=True):
            yield _RENDER[cid](scenario, renderers[cid], timing) if want else None
        return
    for cid in CAMERAS:  # compile and warm up here: the workers inherit it
        sched = scenario.schedules[cid]
        if sched:
            _RENDER[cid](scenario, renderers[cid], sched[0])
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(
        workers, mp_context=context, initializer=_init_worker, initargs=(scenario, renderers)
    ) as pool:
        yield from windowed_results(pool, _worker_render, wanted, 3 * workers)


def room_frames(scenario: RoomScenario, *, workers: int = 1) -> Iterator[RoomFrame]:
    """Every frame of the scenario, in capture-time order, as it leaves its sensor."""
    workers = check_workers(workers)
    renderers = make_room_renderers(scenario)
    order = _order(scenario)
    wanted = _wanted(order)
    color = ColorSensor(np.random.default_rng([scenario.seed, 6]), scenario.color_params)
    thermal = scenario.thermal_sensor
    for (cid, timing), img in zip(
        order, _renders(scenario, renderers, order, wanted, workers), strict=True
    ):
        if cid == "depth":
            assert img is not None
            yield RoomFrame(cid, timing, img)
        elif cid == "rgb":
            assert img is not None
            u8, exposure = color.capture(img)
            yield RoomFrame(cid, timing, u8, exposure)
        else:
            out = thermal.capture(img if thermal.needs_render(timing) else None, timing)
            yield RoomFrame(cid, timing, out.frame.image, thermal=out.frame)


def _tum(path: Path, times: list[float], poses: list[np.ndarray]) -> None:
    lines = ["# timestamp tx ty tz qx qy qz qw (world_from_camera, world = first depth frame)"]
    for t, pose in zip(times, poses, strict=True):
        q, p = quaternion_from_transform(pose)
        lines.append(f"{t:.6f} " + " ".join(f"{v:.9f}" for v in (*p, *q)))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _time_yaml(scenario: RoomScenario) -> dict[str, Any]:
    th = scenario.thermal_timing
    rgb0 = scenario.schedules["rgb"][0].capture_s if scenario.schedules["rgb"] else 0.0
    th0 = scenario.schedules["thermal"][0].capture_s if scenario.schedules["thermal"] else 0.0
    return {
        "schema_version": 1,
        "reference_clock": "depth",
        "definition": "timestamp_s = capture_time_s + offset_s + delay_s (delay_s >= 0, thermal "
        "only); capture times are on the depth clock",
        "depth": {"frame_rate_hz": 30.0, "first_capture_s": 0.0, "offset_s": 0.0},
        "rgb": {
            "frame_rate_hz": 30.0,
            "first_capture_s": rgb0,
            "offset_s": scenario.rgb_offset_s,
            "delay": {"model": "none"},
        },
        "thermal": {
            "frame_rate_hz": 25.0,
            "first_capture_s": th0,
            "offset_s": th.offset_s,
            "delay": {
                "model": "exponential_plus_spikes",
                "mean_s": th.delay_mean_s,
                "spike_probability": th.spike_probability,
                "spike_s": list(th.spike_s),
                "max_s": th.delay_max_s,
            },
            "nuc": {
                "interval_s": th.nuc_interval_s,
                "interval_jitter": 0.1,
                "duration_s": th.nuc_duration_s,
                "windows_s": [[a, b] for a, b in scenario.nuc_windows_s],
            },
        },
        "rgb_minus_depth_offset_s": scenario.rgb_offset_s,
        "thermal_minus_depth_offset_s": th.offset_s,
    }


def run_room(
    scenario: RoomScenario,
    out: str | Path,
    *,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
    on_frame: Callable[[RoomFrame], None] | None = None,
    workers: int = 1,
) -> Recording:
    """Simulate the room scenario into the recording folder ``out`` (see the module doc)."""
    check_workers(workers)
    cams = scenario.rig.cameras
    metadata = {**scenario.metadata, "render_model_version": RENDER_MODEL_VERSION}
    rec = Recording.create(
        out,
        cams,
        kinds={"depth": "depth", "rgb": "color"},
        radiometry={"thermal": scenario.thermal_sensor.radiometry},
        depth_scale=1000.0,
        metadata=metadata,
        overwrite=overwrite,
    )
    capture: dict[str, list[Any]] = {
        k: [] for k in ("camera_id", "frame_index", "capture_time_s", "timestamp_s", "nuc")
    }
    exposure: dict[str, list[Any]] = {"frame_index": [], "capture_time_s": [], "exposure": []}
    total = scenario.frame_count()
    with rec:
        rec.write_calibration_truth(scenario.rig)
        for done, frame in enumerate(room_frames(scenario, workers=workers), start=1):
            t = frame.timing
            if frame.thermal is not None:
                rec.append(frame.thermal)
            else:
                rec.append_image(frame.camera_id, t.frame_index, t.timestamp_s, frame.image)
            if frame.exposure is not None:
                exposure["frame_index"].append(t.frame_index)
                exposure["capture_time_s"].append(t.capture_s)
                exposure["exposure"].append(frame.exposure)
            for key, value in (
                ("camera_id", frame.camera_id),
                ("frame_index", t.frame_index),
                ("capture_time_s", t.capture_s),
                ("timestamp_s", t.timestamp_s),
                ("nuc", t.nuc),
            ):
                capture[key].append(value)
            if on_frame is not None:
                on_frame(frame)
            if progress is not None:
                progress(done, total)
        rec.write_table("capture_times", capture)
        rec.write_table("rgb_exposure", exposure)
        write_truth(scenario, rec.folder / "groundtruth")
        if scenario.ball is not None:
            rec.write_table("target_track", _target_track(scenario))
    return rec


def write_truth(scenario: RoomScenario, gt: Path) -> None:
    """Trajectories, ``time.yaml`` and ``scene.ply`` into the folder ``gt``."""
    gt.mkdir(parents=True, exist_ok=True)
    world_from_site = scenario.world_from_site
    for cid, name in (
        ("depth", "trajectory.txt"),
        ("rgb", "trajectory_rgb.txt"),
        ("thermal", "trajectory_thermal.txt"),
    ):
        sched = scenario.schedules[cid]
        times = [t.capture_s for t in sched]
        poses = [world_from_site @ scenario.site_from_cam(cid, t) for t in times]
        _tum(gt / name, times, poses)
    (gt / "time.yaml").write_text(
        yaml.safe_dump(_time_yaml(scenario), sort_keys=False), encoding="utf-8"
    )
    vertices, faces, props = scene_mesh(
        scenario.room.scene, scenario.room.meshing, world_from_site, 0.0
    )
    write_ply(
        gt / "scene.ply",
        vertices,
        faces,
        props,
        comment="thermokit sim room: world = first depth frame camera frame, temperatures in degC",
    )


def _target_track(scenario: RoomScenario) -> dict[str, list[Any]]:
    assert scenario.ball is not None
    world_from_site = scenario.world_from_site
    cols: dict[str, list[Any]] = {
        k: [] for k in ("camera_id", "frame_index", "capture_time_s", "x_m", "y_m", "z_m")
    }
    for cid in CAMERAS:
        for t in scenario.schedules[cid]:
            p = (
                world_from_site[:3, :3] @ scenario.ball.position(t.capture_s)
                + world_from_site[:3, 3]
            )
            for key, value in (
                ("camera_id", cid),
                ("frame_index", t.frame_index),
                ("capture_time_s", t.capture_s),
                ("x_m", p[0]),
                ("y_m", p[1]),
                ("z_m", p[2]),
            ):
                cols[key].append(value)
    return cols
