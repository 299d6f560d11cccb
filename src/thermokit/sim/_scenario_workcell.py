"""The ``workcell`` scenario: thermal camera, depth camera (+ colour) and projector on tripods.

The devices (each at its own fixed pose) look at a work table with a steel workpiece being
ground (a hot spot that moves and leaves a cooling trail), a tool motor that heats up, the
5 × 6 heated-bulb board and a printed chessboard (see :mod:`._workcell_scene`).

- thermal camera 382 × 288, 62° × 49°, radial–tangential lens, ~27 Hz, through
  :class:`ThermalSensor` (noise, NUC);
- depth camera 640 × 480, 58° × 45°, 30 Hz: z along its axis, noise ``σ = 1.2 mm · z²``
  (z in metres), 0.2 % dropouts, quantised to 1 mm; its timestamps are ``LATENCY_S`` late;
- colour camera next to it (1280 × 1024 at ``rgb_scale`` 1), same instants as the depth;
- projector 1920 × 1200: an inverse pinhole with a mild radial lens.

**World frame = the depth camera's frame** (OpenCV axes): ``groundtruth/rig.yaml`` holds
every device's ``rig_from_cam`` with the depth camera's the identity; the truth tables are
in that frame too. ``groundtruth/cell.yaml`` holds ``cell_from_depth`` (the cell frame: z
up, origin at the centre of the table top).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera, RadTanDistortion, Rig, save_transform
from thermokit.geometry import invert_transform
from thermokit.io import Recording
from thermokit.sim._render import RENDER_MODEL_VERSION, Renderer
from thermokit.sim._scenarios import check_duration
from thermokit.sim._sensor import SensorParams, ThermalSensor
from thermokit.sim._workcell_calibration import (
    DEFAULT_PROJECTOR_POSES,
    SESSION_FOLDER,
    gray_code_sequence,
    write_projector_calibration,
)
from thermokit.sim._workcell_scene import (
    SPOT_PEAK_C,
    TINTS,
    bulb_c,
    bulb_points_cell,
    chess_corners_cell,
    motor_c,
    spot_centre_cell,
    workcell_albedo_scene,
    workcell_scene,
)

DEPTH_RATE_HZ = 30.0
#: How much later the depth camera stamps an instant than the thermal camera's clock does
#: (before the thermal camera's own small offset), seconds.
DEPTH_LATENCY_S = 0.045
DEPTH_NOISE_PER_M2 = 0.0012
DEPTH_DROPOUT = 0.002
DEPTH_SCALE = 1000.0  # PNG units per metre
DEFAULT_DURATION_S = 4.0
THERMAL_DISTORTION = (-0.22, 0.07, 0.0006, -0.0004, -0.01)
PROJECTOR_DISTORTION = (0.03, -0.01, 0.0, 0.0, 0.0)
#: Share of the colour camera's light that is ambient when the projector shows a pattern.
PATTERN_AMBIENT = 0.25


def _look_at(position: object, target: object) -> np.ndarray:
    """(4, 4) ``cell_from_cam`` of a camera at ``position`` looking at ``target`` (z up)."""
    pos, tgt = np.asarray(position, float), np.asarray(target, float)
    z = tgt - pos
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], 1)
    pose[:3, 3] = pos
    return pose


def workcell_cameras(rgb_scale: float = 1.0) -> dict[str, PinholeCamera]:
    """The four devices' models (``thermal``, ``depth``, ``rgb``, ``projector``)."""
    if not (np.isfinite(rgb_scale) and 0.05 <= rgb_scale <= 1.0):
        raise InvalidInputError(f"rgb_scale must be in [0.05, 1], got {rgb_scale!r}")
    rgb_wh = (max(16, round(1280 * rgb_scale)), max(16, round(1024 * rgb_scale)))
    thermal = PinholeCamera.from_hfov((382, 288), 62.0, RadTanDistortion(THERMAL_DISTORTION))
    return {
        "thermal": thermal,
        "depth": PinholeCamera.from_hfov((640, 480), 58.0),
        "rgb": PinholeCamera.from_hfov(rgb_wh, 62.0, RadTanDistortion([0.05, -0.02, 0, 0, 0])),
        "projector": PinholeCamera.from_hfov((1920, 1200), 50.0,
                                             RadTanDistortion(PROJECTOR_DISTORTION)),
    }  # fmt: skip


def workcell_cell_from_cam() -> dict[str, np.ndarray]:
    """Each device's (4, 4) ``cell_from_cam`` pose (tripods).

    The colour camera stands 25 mm right of the depth camera, parallel to it.
    """
    depth = _look_at((0.0, -1.25, 0.95), (0.0, 0.05, 0.02))
    rgb = depth.copy()
    rgb[:3, 3] += depth[:3, 0] * 0.025
    return {
        "thermal": _look_at((-0.24, -1.2, 0.98), (0.02, 0.05, 0.05)),
        "depth": depth,
        "rgb": rgb,
        "projector": _look_at((0.14, -1.05, 1.35), (0.0, 0.08, 0.0)),
    }


class Workcell:
    """The workcell with ground truth, rendered on demand (what :func:`simulate_workcell` writes).

    Parameters
    ----------
    seed : all noise derives from it.
    rgb_scale : colour camera resolution as a fraction of 1280 × 1024.
    """

    def __init__(self, seed: int = 0, rgb_scale: float = 1.0) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InvalidInputError(f"seed must be an int >= 0, got {seed!r}")
        self.seed = seed
        self.cameras = workcell_cameras(rgb_scale)
        self.cell_from_cam = workcell_cell_from_cam()
        depth_from_cell = invert_transform(self.cell_from_cam["depth"])
        self.cell_from_depth = self.cell_from_cam["depth"]
        self.depth_from_cell = depth_from_cell
        self.rig = Rig(
            self.cameras, {k: depth_from_cell @ v for k, v in self.cell_from_cam.items()}
        )
        seeds = np.random.SeedSequence(seed).spawn(3)
        self.thermal_sensor = ThermalSensor(
            "thermal",
            self.cameras["thermal"].resolution_wh,
            np.random.default_rng(seeds[0]),
            SensorParams(netd_c=0.08, nuc_interval_s=(3.0, 6.0)),
        )
        self.depth_rng = np.random.default_rng(seeds[1])
        self.rgb_rng = np.random.default_rng(seeds[2])
        self.depth_phase_s = float(self.depth_rng.uniform(0, 1 / DEPTH_RATE_HZ))
        #: true latency: depth timestamp − thermal timestamp of the same instant, seconds
        self.latency_s = DEPTH_LATENCY_S - self.thermal_sensor.timestamp_offset_s
        depth = self.cameras["depth"]
        self._depth_rays = depth.unproject(depth.pixel_grid())
        self._renderers: dict[str, Renderer] = {}
        self._rgb_rays: np.ndarray | None = None
        self._albedo = workcell_albedo_scene()

    def renderer(self, name: str) -> Renderer:
        if name not in self._renderers:
            if name == "thermal":
                r = Renderer(self.cameras[name], supersample=2, psf_sigma_px=0.5)
            elif name in ("depth", "projector"):  # for Renderer.cast only
                r = Renderer(self.cameras[name], supersample=1, psf_sigma_px=0)
            else:
                r = Renderer(self.cameras[name], supersample=1, psf_sigma_px=0.5)
            self._renderers[name] = r
        return self._renderers[name]

    # -- rendering ------------------------------------------------------------------------
    def thermal_c(self, t_s: float) -> np.ndarray:
        """(288, 382) float32 noise-free apparent temperature seen at ``t_s``."""
        return self.renderer("thermal").render(workcell_scene(t_s), self.cell_from_cam["thermal"],
                                               t_s).temperature_c  # fmt: skip

    def true_depth_m(self, t_s: float) -> np.ndarray:
        """(480, 640) float32 exact z (metres, NaN where nothing is hit) at ``t_s``."""
        dist, _ = self.renderer("depth").cast(workcell_scene(t_s), self.cell_from_depth,
                                              self._depth_rays, t_s)  # fmt: skip
        z = dist.astype(np.float64) * self._depth_rays[:, 2]
        z[~np.isfinite(z)] = np.nan
        w, h = self.cameras["depth"].resolution_wh
        return z.reshape(h, w).astype(np.float32)

    def depth_m(self, t_s: float) -> np.ndarray:
        """The depth camera's measurement: noise, dropouts, 1 mm steps (NaN = no data)."""
        return self.measure_depth(self.true_depth_m(t_s), self.depth_rng)

    @staticmethod
    def measure_depth(z_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """True z (metres, NaN = nothing) → the depth camera's float32 measurement."""
        z = np.asarray(z_m, np.float64)
        z = z + rng.normal(0.0, 1.0, z.shape) * DEPTH_NOISE_PER_M2 * np.nan_to_num(z) ** 2
        z[rng.random(z.shape) < DEPTH_DROPOUT] = np.nan
        return (np.round(z * DEPTH_SCALE) / DEPTH_SCALE).astype(np.float32)

    def rgb(
        self,
        t_s: float,
        pattern: np.ndarray | None = None,
        *,
        ambient: float = PATTERN_AMBIENT,
    ) -> np.ndarray:
        """(H, W, 3) uint8 colour picture at ``t_s`` (the scene's albedo × light, plus noise).

        Without ``pattern``: ambient light only. With ``pattern`` ((1200, 1920) uint8, what
        the projector shows): each surface point is lit by ``ambient`` plus the projector
        pixel it lies on (nearest pixel, × (1 − ambient)) when the projector sees it (points
        in the projector's shadow get the ambient light only) — the captures of a Gray-code
        or chessboard projector calibration.
        """
        res = self.renderer("rgb").render(self._albedo, self.cell_from_cam["rgb"], t_s)
        tint = np.zeros((max(TINTS) + 2, 3))
        for k, v in TINTS.items():
            tint[k] = v
        ids = np.array([o.object_id for o in self._albedo.objects] + [0])
        obj = ids[res.object_index]
        light = np.ones(res.depth_m.shape)
        if pattern is not None:
            light = self._projector_light(res.depth_m, pattern, ambient, t_s)
        img = res.temperature_c[..., None] / 100.0 * tint[obj] * 255.0 * light[..., None]
        img += self.rgb_rng.normal(0.0, 2.0, img.shape)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def _projector_light(
        self, depth_m: np.ndarray, pattern: np.ndarray, ambient: float, t_s: float
    ) -> np.ndarray:
        """(H, W) light factor of the colour camera's pixels under a projected pattern."""
        proj = self.cameras["projector"]
        pw, ph = proj.resolution_wh
        pat = np.asarray(pattern)
        if pat.shape != (ph, pw) or pat.dtype != np.uint8:
            raise InvalidInputError(
                f"the projector pattern must be ({ph}, {pw}) uint8 (the projector's pixels), "
                f"got {pat.shape} {pat.dtype}"
            )
        if not 0.0 <= ambient <= 1.0:
            raise InvalidInputError(f"ambient must be in [0, 1], got {ambient!r}")
        cam = self.cameras["rgb"]
        if self._rgb_rays is None:
            self._rgb_rays = cam.unproject(cam.pixel_grid())
        hit = np.isfinite(depth_m.ravel())
        pose = self.cell_from_cam["rgb"]
        pts = pose[:3, 3] + (self._rgb_rays[hit] @ pose[:3, :3].T) * depth_m.ravel()[hit, None]
        proj_from_cell = invert_transform(self.cell_from_cam["projector"])
        p_p = pts @ proj_from_cell[:3, :3].T + proj_from_cell[:3, 3]
        uv, ok = proj.project(p_p, return_valid=True)
        ok &= proj.in_image(np.nan_to_num(uv, nan=-1e9))
        dist = np.linalg.norm(p_p, axis=1)
        # in the projector's shadow when something lies between it and the point
        first = np.full(len(p_p), np.inf, np.float32)
        if ok.any():
            first[ok], _ = self.renderer("projector").cast(
                workcell_scene(t_s), self.cell_from_cam["projector"], p_p[ok] / dist[ok, None],
                t_s,
            )  # fmt: skip
        lit = ok & (first >= dist - 0.002)
        value = np.zeros(len(p_p))
        iu = np.clip(np.rint(uv[lit, 0]).astype(np.int64), 0, pw - 1)
        iv = np.clip(np.rint(uv[lit, 1]).astype(np.int64), 0, ph - 1)
        value[lit] = pat[iv, iu] / 255.0
        light = np.full(depth_m.size, ambient)
        light[hit] = ambient + (1.0 - ambient) * value
        return light.reshape(depth_m.shape)

    # -- truth ----------------------------------------------------------------------------
    def to_depth(self, points_cell: np.ndarray) -> np.ndarray:
        """(N, 3) cell-frame points → depth camera frame."""
        m = self.depth_from_cell
        return np.asarray(points_cell) @ m[:3, :3].T + m[:3, 3]

    def bulb_points_depth(self) -> np.ndarray:
        """(30, 3) bulb centres, depth camera frame (metres)."""
        return self.to_depth(bulb_points_cell())

    def chess_corners_depth(self) -> np.ndarray:
        return self.to_depth(chess_corners_cell())

    def spot_depth(self, t_s: float) -> np.ndarray:
        return self.to_depth(spot_centre_cell(t_s)[None])[0]

    def depth_times(self, duration_s: float) -> np.ndarray:
        """Capture times of the depth / colour frames in ``[0, duration_s)``."""
        n = int(np.floor((duration_s - self.depth_phase_s) * DEPTH_RATE_HZ)) + 1
        return self.depth_phase_s + np.arange(max(n, 0)) / DEPTH_RATE_HZ


def gray_code_patterns(projector: PinholeCamera) -> list[tuple[str, np.ndarray]]:
    """The Gray-code sequence of OpenCV's ``structured_light`` for ``projector``.

    Returns ``(name, (H, W) uint8)`` pairs: ``gray00`` … (pattern and inverse pairs, the
    order ``GrayCodePattern.generate`` gives), then ``white`` and ``black`` (shadow masks).
    """
    return gray_code_sequence(projector.resolution_wh)


def simulate_workcell(
    out: str | Path,
    *,
    seed: int = 0,
    duration_s: float | None = None,
    rgb_scale: float = 1.0,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
    gray_code: bool = False,
    projector_poses: int = DEFAULT_PROJECTOR_POSES,
) -> Recording:
    """Simulate the workcell and write it (cameras ``thermal``, ``depth``, ``rgb``) to ``out``.

    With ``gray_code`` the colour camera also captures the projector's Gray-code sequence
    (:func:`gray_code_patterns`) as camera ``rgb_gray`` (kind color, frame index = pattern
    index; table ``gray_code`` names each frame's pattern) for the scene's one board pose.

    With ``projector_poses`` > 0 (default 8) ``out/projector_calibration/`` holds the projector
    calibration session: a chessboard at that many poses, each under the full Gray-code
    sequence plus white and black, captured by the colour camera, and one depth frame per
    pose (:func:`~thermokit.sim._workcell_calibration.write_projector_calibration`; layout in
    ``docs/sar.md``). ``progress`` counts the session's frames too.

    Ground truth in ``out/groundtruth``: ``cameras/{thermal,depth,rgb,projector}.yaml``,
    ``rig.yaml`` (world = depth camera frame), ``cell.yaml`` (``cell_from_depth``), and the
    tables ``capture_times``, ``bulbs`` (centre and physical peak temperature of each bulb
    per depth frame), ``hotspot`` (grinding spot centre and peak), ``motor`` and
    ``chessboard`` (corners). ``recording.yaml`` metadata carries the true ``latency_s``.
    """
    duration = check_duration(DEFAULT_DURATION_S if duration_s is None else duration_s)
    if (
        not isinstance(projector_poses, int)
        or isinstance(projector_poses, bool)
        or (projector_poses < 0)
    ):
        raise InvalidInputError(
            f"projector_poses must be an int >= 0 (0: no projector-calibration session; a "
            f"calibration needs >= 6 board poses), got {projector_poses!r}"
        )
    cell = Workcell(seed, rgb_scale)
    sensor = cell.thermal_sensor
    thermal_sched = [t for t in sensor.schedule(0.0, duration) if not t.dropped]
    depth_t = cell.depth_times(duration)
    events: list[tuple[float, int, Any]] = [(t.capture_s, 0, t) for t in thermal_sched]
    events += [(float(t), 1, k) for k, t in enumerate(depth_t)]
    events.sort(key=lambda e: (e[0], e[1]))
    metadata = {
        "scenario": "workcell", "seed": seed, "duration_s": duration, "rgb_scale": rgb_scale,
        "world_frame": "depth camera (OpenCV axes); groundtruth/cell.yaml: cell_from_depth",
        "latency_s": cell.latency_s, "depth_rate_hz": DEPTH_RATE_HZ,
        "depth_noise_m_at_1m": DEPTH_NOISE_PER_M2, "depth_dropout": DEPTH_DROPOUT,
        "render_model_version": RENDER_MODEL_VERSION,
    }  # fmt: skip
    cams = {k: cell.cameras[k] for k in ("thermal", "depth", "rgb")}
    kinds = {"depth": "depth", "rgb": "color"}
    if gray_code:
        cams["rgb_gray"] = cell.cameras["rgb"]
        kinds["rgb_gray"] = "color"
    rec = Recording.create(out, cams, kinds=kinds,
                           radiometry={"thermal": sensor.radiometry}, depth_scale=DEPTH_SCALE,
                           metadata=metadata, overwrite=overwrite)  # fmt: skip
    cap: dict[str, list[Any]] = {k: [] for k in ("camera_id", "frame_index", "capture_time_s",
                                                 "timestamp_s", "nuc")}  # fmt: skip
    bulbs: dict[str, list[Any]] = {k: [] for k in ("time_s", "frame_index", "bulb", "x_m", "y_m",
                                                   "z_m", "temperature_c")}  # fmt: skip
    spot: dict[str, list[Any]] = {k: [] for k in ("time_s", "frame_index", "x_m", "y_m", "z_m",
                                                  "temperature_c")}  # fmt: skip
    motor: dict[str, list[Any]] = {"time_s": [], "frame_index": [], "temperature_c": []}
    bulb_pts = cell.bulb_points_depth()
    n_session = projector_poses * len(gray_code_patterns(cell.cameras["projector"]))

    with rec:
        rec.write_calibration_truth(cell.rig)
        save_transform(Path(out) / "groundtruth" / "cell.yaml", "cell_from_depth",
                       cell.cell_from_depth)  # fmt: skip
        for done, (t, kind, item) in enumerate(events, start=1):
            if kind == 0:
                temp = cell.thermal_c(t) if sensor.needs_render(item) else None
                frame = sensor.capture(temp, item).frame
                rec.append(frame)
                row = ("thermal", item.frame_index, t, item.timestamp_s, item.nuc)
            else:
                stamp = t + DEPTH_LATENCY_S
                rec.append_image("depth", item, stamp, cell.depth_m(t))
                rec.append_image("rgb", item, stamp, cell.rgb(t))
                for cid in ("depth", "rgb"):
                    for key, value in zip(cap, (cid, item, t, stamp, False), strict=True):
                        cap[key].append(value)
                for b, p in enumerate(bulb_pts):
                    for key, value in zip(bulbs, (t, item, b, *p, bulb_c(t)), strict=True):
                        bulbs[key].append(value)
                for key, value in zip(spot, (t, item, *cell.spot_depth(t), SPOT_PEAK_C),
                                      strict=True):  # fmt: skip
                    spot[key].append(value)
                for key, value in zip(motor, (t, item, motor_c(t)), strict=True):
                    motor[key].append(value)
                row = None
            if row is not None:
                for key, value in zip(cap, row, strict=True):
                    cap[key].append(value)
            if progress is not None:
                progress(done, len(events) + n_session)
        if gray_code:
            names = []
            for k, (name, pattern) in enumerate(gray_code_patterns(cell.cameras["projector"])):
                rec.append_image(
                    "rgb_gray", k, duration + k / DEPTH_RATE_HZ, cell.rgb(0.0, pattern)
                )
                names.append(name)
            rec.write_table("gray_code", {"frame_index": list(range(len(names))),
                                          "pattern": names})  # fmt: skip
        rec.write_table("capture_times", cap)
        rec.write_table("bulbs", bulbs)
        rec.write_table("hotspot", spot)
        rec.write_table("motor", motor)
        corners = cell.chess_corners_depth()
        rec.write_table("chessboard", {"point_index": list(range(len(corners))),
                                       "x_m": corners[:, 0], "y_m": corners[:, 1],
                                       "z_m": corners[:, 2]})  # fmt: skip
    if projector_poses:
        offset = len(events)

        def session_progress(done: int, total: int) -> None:
            if progress is not None:
                progress(offset + done, offset + total)

        write_projector_calibration(cell, Path(out) / SESSION_FOLDER, projector_poses,
                                    progress=session_progress)  # fmt: skip
    return rec
