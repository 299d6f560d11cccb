"""Render the ``parking`` test bed and write the sensor node's recording (node_contract layout).

``R/recording.yaml`` + frames (``thermal`` 640×480 thermal, ``hdr`` 1280×800 16-bit linear
grey, ``color`` 3072×2048 × scale RGB, all triggered by the thermal frame clock),
``R/calibration/<cam>.yaml`` (the lab calibration = the true models; ``color`` also carries
``tca_scale``), ``R/survey/`` (the empty lot with buckets and marks, ``points.csv``,
``planes.yaml``) and ``R/groundtruth/`` (tracks with z and plane, boxes per camera, camera
poses, capture times, exposures, ``zones.yaml``, ``events.csv``).

Rendering a trigger (all three cameras at one instant) depends only on the scenario and the
instant, so it runs in worker processes; the sensors (thermal FPN / NUC / AGC, the visible
cameras' auto-exposure and noise) run here, in order: the recording is the same for any
number of workers.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera, Rig, save
from thermokit.geometry import invert_transform
from thermokit.io import Recording
from thermokit.sim._parking_light import (
    HdrSensor,
    OutdoorLight,
    SunShadow,
    grey,
    outdoor_light,
    sky_radiance,
    sun_and_sky,
    tca_remap,
)
from thermokit.sim._parking_scene import (
    CAMERAS,
    DEFAULT_COLOR_SCALE,
    FRAME_RATE_HZ,
    LAMP_HEIGHT_M,
    LAMP_POSTS_XY,
    PLANES,
    SITE_ANCHOR,
    TCA_SCALE,
    WIND_SHAKE_RMS_DEG,
    ZONES,
    ParkingWorld,
    build_world,
    check_color_scale,
    check_lighting,
    ground_height,
    head_cameras,
    head_from_cam,
    plane_of,
    plane_outlines,
    world_from_head_nominal,
)
from thermokit.sim._pool import windowed_results
from thermokit.sim._render import RENDER_MODEL_VERSION, Renderer
from thermokit.sim._scenarios import (
    Scenario,
    _boxes,
    _render_one,
    _Truth,
    check_duration,
    check_workers,
)
from thermokit.sim._sensor import FrameTiming, SensorParams, ThermalSensor
from thermokit.sim._visible import ColorSensor, ColorSensorParams, radiance, surface_hits

_DEFAULT_SENSOR = SensorParams(drop_probability=0.002, frame_rate_hz=FRAME_RATE_HZ)
#: the visible cameras' timestamps: the trigger instant on the thermal clock ± this (s)
TRIGGER_JITTER_S = 0.0003
#: object classes whose tracks, boxes and events are ground truth
TRACKED = ("person", "car")


@dataclass(eq=False)
class ParkingScenario:
    """The test bed: the world, the head's cameras and poses, the sensors' set-up."""

    seed: int
    duration_s: float
    lighting: str
    color_scale: float
    world: ParkingWorld
    cameras: dict[str, PinholeCamera]
    thermal: Scenario  # the thermal camera alone (renders, boxes, shake)
    light: OutdoorLight
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def schedule(self) -> list[FrameTiming]:
        return self.thermal.schedules["thermal"]

    def world_from_cam(self, camera_id: str, t_s: float) -> np.ndarray:
        """(4, 4) true pose: the shaken head (= thermal camera) times the camera's mount."""
        return self.thermal.world_from_cam("thermal", t_s) @ head_from_cam(camera_id)

    def rig(self) -> Rig:
        return Rig(dict(self.cameras), {c: head_from_cam(c) for c in CAMERAS})


def thermal_scenario(
    world: ParkingWorld, camera: PinholeCamera, seed: int, duration_s: float,
    sensor_params: SensorParams | None = None,
) -> Scenario:  # fmt: skip
    """The world seen by the thermal camera alone, as a :class:`Scenario` (stabiliser, bench)."""
    seeds = np.random.SeedSequence(seed).spawn(4)
    rig = Rig({"thermal": camera}, {"thermal": np.eye(4)})
    params = sensor_params or _DEFAULT_SENSOR
    sensor = ThermalSensor("thermal", camera.resolution_wh, np.random.default_rng(seeds[1]),
                           params)  # fmt: skip
    nominal = world_from_head_nominal()
    metadata = {
        "scenario": "parking",
        "seed": int(seed),
        "duration_s": float(duration_s),
        "world_frame": "site: local east-north-up at metadata.site_anchor (x east, y north, "
        "z up), mast foot at the origin",
        "mast_height_m": float(nominal[2, 3]),
        "wind_shake_rms_deg": WIND_SHAKE_RMS_DEG,
    }
    return Scenario(
        "parking", world.scene, rig, lambda t: nominal, {"thermal": sensor},
        {"thermal": sensor.schedule(0.0, duration_s)}, [], duration_s, metadata,
        cam_shake=world.shake.rotation, supersample=2,
    )  # fmt: skip


def build_parking(
    seed: int = 0, duration_s: float = 30.0, *, lighting: str = "sun",
    color_scale: float = DEFAULT_COLOR_SCALE, sensor_params: SensorParams | None = None,
) -> ParkingScenario:  # fmt: skip
    """Build the test bed (see :func:`~thermokit.sim.simulate`, scenario ``parking``)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidInputError(f"seed must be an int >= 0, got {seed!r}")
    duration_s = check_duration(duration_s)
    check_lighting(lighting)
    scale = check_color_scale(color_scale)
    world = build_world(seed, duration_s)
    cams = head_cameras(scale)
    thermal = thermal_scenario(world, cams["thermal"], seed, duration_s, sensor_params)
    lamps = [(x, y, float(ground_height(x, y)) + LAMP_HEIGHT_M + 0.1) for x, y in LAMP_POSTS_XY]
    light = outdoor_light(lighting, lamps)
    metadata = {
        **thermal.metadata,
        "site_anchor": dict(SITE_ANCHOR),
        "lighting": lighting,
        "color_scale": scale,
        "frame_rate_hz": FRAME_RATE_HZ,
        "trigger": "thermal (hardware trigger: hdr and color expose at the thermal frame "
        "clock, same frame_index, timestamps within 1 ms)",
        "planes": list(PLANES),
        "camera_poses": "groundtruth/camera_poses.csv (head shake rotation vector per frame, "
        "thermal camera frame = head frame: world_from_cam = world_from_cam_nominal @ "
        "R(rotvec), every camera parallel to the thermal one)",
    }
    return ParkingScenario(seed, duration_s, lighting, scale, world, cams, thermal, light,
                           metadata)  # fmt: skip


# ----------------------------------------------------------------------------- rendering
#: renderers by camera model (their per-pixel ray tables take seconds at 1–6 MP)
_RENDERERS: dict[tuple[Any, ...], Renderer] = {}


def make_parking_renderers(cameras: dict[str, PinholeCamera]) -> dict[str, Renderer]:
    """Thermal: anti-aliased with its optical blur; visible cameras point-sampled (cached)."""
    out = {}
    for cid, cam in cameras.items():
        key = (cid, tuple(cam.resolution_wh), tuple(np.asarray(cam.K, float).ravel()),
               tuple(cam.distortion.coefficients))  # fmt: skip
        if key not in _RENDERERS:
            if len(_RENDERERS) > 8:
                _RENDERERS.clear()
            _RENDERERS[key] = (
                Renderer(cam, supersample=2)
                if cid == "thermal"
                else Renderer(cam, supersample=1, psf_sigma_px=0.0)
            )
        out[cid] = _RENDERERS[key]
    return out


def _rays(renderer: Renderer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = renderer._rays
    return r.x.ravel(), r.y.ravel(), r.z.ravel()


def render_visible(
    sc: ParkingScenario, renderer: Renderer, camera_id: str, t_s: float,
    shadow: SunShadow | None, shadow_depth: np.ndarray | None, world: ParkingWorld | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """((H, W, 3) float32 linear radiance, (H, W) int32 object index) of a visible camera."""
    world = world or sc.world
    scene = world.scene
    pose = sc.world_from_cam(camera_id, t_s)
    depth, index, parts = renderer.trace(scene, pose, t_s)
    rays = _rays(renderer)
    d, i = depth.ravel(), index.ravel()
    hits = surface_hits(parts, world.looks_for(t_s), rays, pose, d, i,
                        lighting=sc.light.lighting())  # fmt: skip
    rad = radiance(hits, rays, pose, sc.light.lighting())
    dist = np.where(i >= 0, d, np.float32(0.0))
    rot = pose[:3, :3].astype(np.float32)
    points = rot @ np.stack([rays[0] * dist, rays[1] * dist, rays[2] * dist])
    points += pose[:3, 3:4].astype(np.float32)
    e = sun_and_sky(hits, points, pose, sc.light, scene, t_s, shadow, shadow_depth)
    assert hits.albedo is not None
    rad = rad + hits.albedo * e[:, None]
    sky = i < 0
    if sky.any():
        r32 = pose[2, :3].astype(np.float32)
        up = r32[0] * rays[0][sky] + r32[1] * rays[1][sky] + r32[2] * rays[2][sky]
        rad[sky] = sky_radiance(up, sc.light)[:, None] * np.array([0.75, 0.85, 1.0], np.float32)
    h, w = depth.shape
    objects = np.array([p.object_index for p in parts] + [-1], np.int32)
    return rad.reshape(h, w, 3).astype(np.float32), objects[index]


@dataclass
class _Trigger:
    """One trigger's renders and their box rows (per camera)."""

    thermal_c: np.ndarray
    hdr: np.ndarray  # (H, W) float32 linear grey radiance
    color: np.ndarray  # (H, W, 3) float32 linear radiance, TCA applied
    boxes: dict[str, dict[str, list[Any]]]


def _render_trigger(
    sc: ParkingScenario, renderers: dict[str, Renderer], shadow: SunShadow | None,
    timing: FrameTiming,
) -> _Trigger:  # fmt: skip
    t = timing.capture_s
    th = _render_one(sc.thermal, renderers["thermal"], "thermal", timing, True)
    boxes = {"thermal": th.boxes or {}}
    shadow_depth = shadow.depth(sc.world.scene, t) if shadow is not None else None
    out: dict[str, np.ndarray] = {}
    for cid in ("hdr", "color"):
        rad, object_map = render_visible(sc, renderers[cid], cid, t, shadow, shadow_depth)
        rows = _Truth()
        _boxes(sc.thermal, renderers[cid], cid, timing, sc.world_from_cam(cid, t), object_map,
               rows)  # fmt: skip
        boxes[cid] = rows.boxes.get(cid, {})
        if cid == "hdr":
            out[cid] = grey(rad)
        else:
            k = sc.cameras["color"].K
            out[cid] = tca_remap(rad, (float(k[0, 2]), float(k[1, 2])), TCA_SCALE)
    return _Trigger(th.temperature_c, out["hdr"], out["color"], boxes)


_WORKER: dict[str, Any] = {}


def _init_worker(sc: ParkingScenario, renderers: dict[str, Renderer], shadow: Any) -> None:
    _WORKER.update(sc=sc, renderers=renderers, shadow=shadow)


def _worker_render(k: int) -> _Trigger:
    w = _WORKER
    return _render_trigger(w["sc"], w["renderers"], w["shadow"], w["sc"].schedule[k])


_SHADOWS: dict[tuple[float, ...], SunShadow] = {}


def _make_shadow(sc: ParkingScenario) -> SunShadow | None:
    if sc.light.sun_irradiance <= 0:
        return None
    key = tuple(float(v) for v in sc.light.sun_dir)
    if key not in _SHADOWS:
        _SHADOWS[key] = SunShadow(sc.light.sun_dir)
    return _SHADOWS[key]


def _triggers(sc: ParkingScenario, workers: int) -> Iterator[_Trigger]:
    renderers = make_parking_renderers(sc.cameras)
    shadow = _make_shadow(sc)
    sched = sc.schedule
    if workers == 1 or len(sched) < 2 or "fork" not in multiprocessing.get_all_start_methods():
        for timing in sched:
            yield _render_trigger(sc, renderers, shadow, timing)
        return
    yield _render_trigger(sc, renderers, shadow, sched[0])  # compile + warm up: inherited
    for renderer in renderers.values():
        renderer.prepare()
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker,
                             initargs=(sc, renderers, shadow)) as pool:  # fmt: skip
        wanted = [False] + [True] * (len(sched) - 1)
        for r in windowed_results(pool, _worker_render, wanted, 2 * workers):
            if r is not None:
                yield r


@dataclass(frozen=True)
class ParkingFrame:
    """One trigger as it leaves the sensors (for tests and demos)."""

    timing: FrameTiming
    thermal: Any  # SensorOutput, None when the thermal frame was dropped
    hdr: np.ndarray
    color: np.ndarray
    hdr_exposure: float
    color_exposure: float
    hdr_timestamp_s: float
    color_timestamp_s: float
    render: _Trigger


def parking_frames(sc: ParkingScenario, *, workers: int = 1) -> Iterator[ParkingFrame]:
    """Every trigger of the scenario, in order, through the three sensors."""
    workers = check_workers(workers)
    seeds = np.random.SeedSequence([sc.seed, 19]).spawn(3)
    hdr = HdrSensor(np.random.default_rng(seeds[0]))
    color = ColorSensor(np.random.default_rng(seeds[1]), ColorSensorParams(blur_px=0.7))
    jitter = np.random.default_rng(seeds[2])
    thermal = sc.thermal.sensors["thermal"]
    for timing, trig in zip(sc.schedule, _triggers(sc, workers), strict=True):
        out = None
        if not timing.dropped:
            out = thermal.capture(trig.thermal_c if thermal.needs_render(timing) else None,
                                  timing)  # fmt: skip
        h16, h_exp = hdr.capture(trig.hdr)
        rgb, c_exp = color.capture(trig.color)
        stamps = timing.timestamp_s + jitter.uniform(-TRIGGER_JITTER_S, TRIGGER_JITTER_S, 2)
        yield ParkingFrame(timing, out, h16, rgb, h_exp, c_exp, float(stamps[0]),
                           float(stamps[1]), trig)  # fmt: skip


# ----------------------------------------------------------------------------- truth
def tracks_table(sc: ParkingScenario) -> dict[str, list[Any]]:
    """Per trigger (also dropped thermal frames) and tracked object: site xyz, plane, class."""
    cols: dict[str, list[Any]] = {k: [] for k in (
        "frame_index", "time_s", "object_id", "class", "x_m", "y_m", "z_m", "plane",
        "heading_rad", "speed_mps", "height_m")}  # fmt: skip
    for timing in sc.schedule:
        t = timing.capture_s
        for obj in sc.world.scene.objects:
            if obj.class_name not in TRACKED or not obj.is_active(t):
                continue
            x, y, heading, speed = obj.trajectory.state(t)
            for key, value in (("frame_index", timing.frame_index), ("time_s", t),
                               ("object_id", obj.object_id), ("class", obj.class_name),
                               ("x_m", x), ("y_m", y), ("z_m", float(ground_height(x, y))),
                               ("plane", plane_of(x, y)), ("heading_rad", heading),
                               ("speed_mps", speed), ("height_m", obj.height_m)):  # fmt: skip
                cols[key].append(value)
    return cols


def inside_polygon(xy: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(N,) bool: points (N, 2) inside the polygon (K, 2) (even-odd rule, edges count in)."""
    x, y = xy[:, 0], xy[:, 1]
    inside = np.zeros(len(xy), bool)
    px, py = polygon[:, 0], polygon[:, 1]
    for k in range(len(polygon)):
        x0, y0, x1, y1 = px[k], py[k], px[k - 1], py[k - 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0) + x0)
        inside ^= cross
    on_edge = np.zeros(len(xy), bool)
    for k in range(len(polygon)):
        a, b = polygon[k - 1], polygon[k]
        ab = b - a
        f = np.clip(((xy - a) @ ab) / max(float(ab @ ab), 1e-12), 0, 1)
        on_edge |= np.linalg.norm(a + f[:, None] * ab - xy, axis=1) < 1e-9
    return inside | on_edge


def events_from_tracks(
    tracks: dict[str, Any], zones: dict[str, Any], times_s: np.ndarray, duration_s: float
) -> dict[str, list[Any]]:
    """Arrive / leave events of a perfect node (node_contract.md) from true tracks and zones.

    Per object and zone, over the sample times ``times_s`` (sorted): **arrive** at the first
    sample inside after a sample outside, or at its first sample when it appears inside
    after t = 0 (objects present at the first sample produce none); **leave** at the first
    sample outside after one inside, or at the last sample inside when it disappears before
    the end (a person getting into a car).
    """
    ev: dict[str, list[Any]] = {k: [] for k in ("time_s", "type", "class", "zone", "object_id")}
    times_s = np.asarray(times_s, float)
    ids = np.asarray(tracks["object_id"]).astype(int)
    t_all = np.asarray(tracks["time_s"], float)
    xy_all = np.c_[np.asarray(tracks["x_m"], float), np.asarray(tracks["y_m"], float)]
    cls_all = np.asarray(tracks["class"]).astype(str)
    first_t, last_t = float(times_s[0]), float(times_s[-1])
    rows = []
    for oid in np.unique(ids):
        sel = np.flatnonzero(ids == oid)
        order = sel[np.argsort(t_all[sel])]
        t, xy, cls = t_all[order], xy_all[order], str(cls_all[order[0]])
        for zone, poly in zones.items():
            inside = inside_polygon(xy, np.asarray(poly, float))
            if inside[0] and t[0] > first_t + 1e-9:
                rows.append((t[0], "arrive", cls, zone, int(oid)))
            for k in range(1, len(t)):
                if inside[k] and not inside[k - 1]:
                    rows.append((t[k], "arrive", cls, zone, int(oid)))
                elif inside[k - 1] and not inside[k]:
                    rows.append((t[k], "leave", cls, zone, int(oid)))
            if inside[-1] and t[-1] < last_t - 1e-9:
                rows.append((t[-1], "leave", cls, zone, int(oid)))
    for row in sorted(rows, key=lambda r: (r[0], r[4], r[3], r[1])):
        for key, value in zip(ev, row, strict=True):
            ev[key].append(value)
    return ev


def parking_events(sc: ParkingScenario) -> dict[str, list[Any]]:
    """``groundtruth/events.csv`` of the scenario (samples: every trigger)."""
    times = np.array([t.capture_s for t in sc.schedule])
    return events_from_tracks(tracks_table(sc), ZONES, times, sc.duration_s)


def _project_undistorted(cam: PinholeCamera, world_from_cam: np.ndarray,
                         pts: np.ndarray) -> np.ndarray:  # fmt: skip
    cam_from_world = invert_transform(world_from_cam)
    p = pts @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    uvw = p @ np.asarray(cam.K, float).T
    return uvw[:, :2] / uvw[:, 2:]


def _clip_polygon(poly: np.ndarray, w: int, h: int) -> np.ndarray:
    """Sutherland–Hodgman: the part of a convex polygon (K, 2) inside [0, w−1] × [0, h−1]."""

    def clip(pts: list[np.ndarray], axis: int, bound: float, keep_less: bool) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for k in range(len(pts)):
            a, b = pts[k - 1], pts[k]
            ina = a[axis] <= bound if keep_less else a[axis] >= bound
            inb = b[axis] <= bound if keep_less else b[axis] >= bound
            if inb:
                if not ina:
                    f = (bound - a[axis]) / (b[axis] - a[axis])
                    out.append(a + f * (b - a))
                out.append(b)
            elif ina:
                f = (bound - a[axis]) / (b[axis] - a[axis])
                out.append(a + f * (b - a))
        return out

    pts = list(poly)
    for axis, bound, less in ((0, 0.0, False), (0, w - 1.0, True), (1, 0.0, False),
                              (1, h - 1.0, True)):  # fmt: skip
        if not pts:
            break
        pts = clip(pts, axis, bound, less)
    return np.array(pts) if pts else np.zeros((0, 2))


def planes_yaml(cameras: dict[str, PinholeCamera], poses: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per camera, per plane: the outline as a polygon in the camera's undistorted image."""
    out: dict[str, Any] = {}
    for cid, cam in cameras.items():
        w, h = cam.resolution_wh
        per: dict[str, Any] = {}
        for plane, outline in plane_outlines().items():
            uv = _project_undistorted(cam, poses[cid], outline)
            poly = _clip_polygon(uv, w, h)
            if len(poly) >= 3:
                per[plane] = [[round(float(u), 2), round(float(v), 2)] for u, v in poly]
        out[cid] = per
    return out


def _geodetic(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import pymap3d

    a = SITE_ANCHOR
    lat, lon, _ = pymap3d.enu2geodetic(points[:, 0], points[:, 1], points[:, 2], a["lat_deg"],
                                       a["lon_deg"], a["alt_m"])  # fmt: skip
    return np.asarray(lat, float), np.asarray(lon, float)


# ----------------------------------------------------------------------------- writing
def _kinds() -> dict[str, str]:
    return {"hdr": "hdr", "color": "color"}


def _save_calibration(folder: Path, cameras: dict[str, PinholeCamera]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for cid, cam in cameras.items():
        p = save(cam, folder / f"{cid}.yaml", camera_id=cid,
                 metadata={"source": "lab calibration (simulated: the true model)"})  # fmt: skip
        if cid == "color":
            with p.open("a", encoding="utf-8") as f:
                f.write("tca_scale:\n" + "".join(f"   {k}: {v!r}\n" for k, v in TCA_SCALE.items()))


def write_survey(sc: ParkingScenario, folder: Path) -> None:
    """``R/survey/``: one frame per camera of the empty lot with buckets and marks (calm air)."""
    world = build_world(sc.seed, sc.duration_s, survey=True)
    survey = ParkingScenario(sc.seed, 0.1, "sun", sc.color_scale, world, sc.cameras,
                             thermal_scenario(world, sc.cameras["thermal"], sc.seed + 1, 0.1,
                                              SensorParams(frame_rate_hz=FRAME_RATE_HZ,
                                                           nuc_interval_s=None)),
                             outdoor_light("sun", []), {})  # fmt: skip
    survey.thermal.cam_shake = None  # calm: the nominal head pose
    renderers = make_parking_renderers(sc.cameras)
    shadow = _make_shadow(survey)
    t = 0.0
    timing = FrameTiming(0, t, t, False, False)
    temp = renderers["thermal"].render(world.scene, survey.world_from_cam("thermal", t), t)
    sensor = survey.thermal.sensors["thermal"]
    rec = Recording.create(folder, dict(sc.cameras), kinds=_kinds(),
                           radiometry={"thermal": sensor.radiometry},
                           metadata={"scenario": "parking survey", "seed": sc.seed,
                                     "site_anchor": dict(SITE_ANCHOR),
                                     "wind": "calm: every camera at its nominal pose",
                                     "points": "points.csv", "planes": "planes.yaml"})  # fmt: skip
    seeds = np.random.SeedSequence([sc.seed, 23]).spawn(2)
    with rec:
        rec.append(sensor.capture(temp.temperature_c, timing).frame)
        depth = shadow.depth(world.scene, t) if shadow is not None else None
        for k, cid in enumerate(("hdr", "color")):
            rad, _ = render_visible(survey, renderers[cid], cid, t, shadow, depth, world)
            if cid == "hdr":
                img, _ = HdrSensor(np.random.default_rng(seeds[k])).capture(grey(rad))
            else:
                kk = sc.cameras["color"].K
                rad = tca_remap(rad, (float(kk[0, 2]), float(kk[1, 2])), TCA_SCALE)
                color = ColorSensor(np.random.default_rng(seeds[k]), ColorSensorParams(blur_px=0.7))
                color.capture(rad)  # the auto-exposure settles on the still scene
                color.capture(rad)
                img, _ = color.capture(rad)
            rec.append_image(cid, 0, t + 1e-4 * (k + 1), img)
    pts = np.array([[x, y, z] for _, _, _, x, y, z in world.survey_points])
    lat, lon = _geodetic(pts)
    lines = ["point_id,kind,plane,x_m,y_m,z_m,lat_deg,lon_deg"]
    for (pid, kind, plane, x, y, z), la, lo in zip(world.survey_points, lat, lon, strict=True):
        lines.append(f"{pid},{kind},{plane},{x:.3f},{y:.3f},{z:.3f},{la:.9f},{lo:.9f}")
    (folder / "points.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    poses = {cid: survey.world_from_cam(cid, 0.0) for cid in CAMERAS}
    doc = {"schema_version": 1,
           "image": "undistorted (the camera matrix of calibration/<camera>.yaml, same size)",
           "cameras": planes_yaml(sc.cameras, poses)}  # fmt: skip
    (folder / "planes.yaml").write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")


def run_parking(
    sc: ParkingScenario, out: str | Path, *, overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
    on_frame: Callable[[ParkingFrame], None] | None = None, workers: int = 1,
) -> Recording:  # fmt: skip
    """Simulate the test bed into ``out`` (layout: see the module doc / node_contract.md)."""
    check_workers(workers)
    folder = Path(out)
    metadata = {**sc.metadata, "render_model_version": RENDER_MODEL_VERSION,
                "calibration": "calibration/<camera>.yaml", "survey": "survey/"}  # fmt: skip
    rec = Recording.create(folder, dict(sc.cameras), kinds=_kinds(),
                           radiometry={"thermal": sc.thermal.sensors["thermal"].radiometry},
                           metadata=metadata, overwrite=overwrite,
                           calibration={c: f"calibration/{c}.yaml" for c in CAMERAS})  # fmt: skip
    cap_cols = ("camera_id", "frame_index", "capture_time_s", "timestamp_s", "nuc")
    capture: dict[str, list[Any]] = {k: [] for k in cap_cols}
    exposure: dict[str, list[Any]] = {"camera_id": [], "frame_index": [], "exposure": []}
    poses: dict[str, list[Any]] = {k: [] for k in ("camera_id", "frame_index", "time_s",
                                                    "rx_rad", "ry_rad", "rz_rad", "x_m", "y_m",
                                                    "z_m")}  # fmt: skip
    boxes: dict[str, dict[str, list[Any]]] = {
        c: {k: [] for k in ("frame_index", "object_id", "xyxy", "class_id", "visibility")}
        for c in CAMERAS
    }
    total = len(sc.schedule)
    with rec:
        rec.write_calibration_truth(sc.rig())
        for done, f in enumerate(parking_frames(sc, workers=workers), start=1):
            tm = f.timing
            if f.thermal is not None:
                rec.append(f.thermal.frame)
            rec.append_image("hdr", tm.frame_index, f.hdr_timestamp_s, f.hdr)
            rec.append_image("color", tm.frame_index, f.color_timestamp_s, f.color)
            rv = Rotation.from_matrix(sc.world.shake.rotation(tm.capture_s)).as_rotvec()
            for cid, stamp, exp in (("thermal", tm.timestamp_s, None),
                                    ("hdr", f.hdr_timestamp_s, f.hdr_exposure),
                                    ("color", f.color_timestamp_s, f.color_exposure)):  # fmt: skip
                if cid == "thermal" and f.thermal is None:
                    pass
                else:
                    for key, value in (("camera_id", cid), ("frame_index", tm.frame_index),
                                       ("capture_time_s", tm.capture_s), ("timestamp_s", stamp),
                                       ("nuc", tm.nuc and cid == "thermal")):  # fmt: skip
                        capture[key].append(value)
                if exp is not None:
                    exposure["camera_id"].append(cid)
                    exposure["frame_index"].append(tm.frame_index)
                    exposure["exposure"].append(exp)
                pose = sc.world_from_cam(cid, tm.capture_s)
                for key, value in (("camera_id", cid), ("frame_index", tm.frame_index),
                                   ("time_s", tm.capture_s), ("rx_rad", rv[0]), ("ry_rad", rv[1]),
                                   ("rz_rad", rv[2]), ("x_m", pose[0, 3]), ("y_m", pose[1, 3]),
                                   ("z_m", pose[2, 3])):  # fmt: skip
                    poses[key].append(value)
                for key, values in f.render.boxes.get(cid, {}).items():
                    boxes[cid][key].extend(values)
            if on_frame is not None:
                on_frame(f)
            if progress is not None:
                progress(done, total)
        rec.write_table("capture_times", capture)
        rec.write_table("exposure", exposure)
        rec.write_table("camera_poses", poses)
        rec.write_table("tracks", tracks_table(sc))
        for cid in CAMERAS:
            b = boxes[cid]
            rec.write_boxes(cid, b["frame_index"], b["object_id"], b["xyxy"], b["class_id"],
                            b["visibility"])  # fmt: skip
        rec.write_table("events", parking_events(sc))
        gt = folder / "groundtruth"
        zones = {
            "schema_version": 1,
            "frame": "site metres (x east, y north)",
            "definition": "arrive: an object's true footprint enters the zone or first "
            "appears inside it (not at the first frame); leave: it exits the zone or "
            "disappears inside it",
            "zones": ZONES,
        }
        (gt / "zones.yaml").write_text(yaml.safe_dump(zones, sort_keys=False), encoding="utf-8")
        _save_calibration(folder / "calibration", sc.cameras)
        write_survey(sc, folder / "survey")
    return rec
