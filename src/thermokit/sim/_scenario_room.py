"""The ``room`` scenario: a hand-held RGB-D + thermal rig walking through two heated rooms.

The rig (rig frame = the depth camera's frame):

- ``depth``: 640×480, fx = fy = 575 px (58.2° × 45.3°), 30 Hz, Kinect-like noise
  (:mod:`thermokit.sim._room_depth`); its clock is the reference clock (timestamp = capture
  time);
- ``rgb``: 640×480, fx = fy = 525 px, mild distortion, 2.5 cm beside the depth camera, 30 Hz
  at its own phase, its own clock (constant offset), auto-exposure
  (:mod:`thermokit.sim._visible`);
- ``thermal``: 640×480, 60° HFOV, radial distortion, ~5.5 cm above the depth camera with a
  mounting error of about 1°, 25 Hz; its timestamps are arrival times (capture + a fixed
  offset + a random positive delivery delay) and it freezes during regular NUCs.

Variants: ``walk`` (default: a smooth walk through both rooms with hand shake, looking at the
walls from 0.7 … 4 m), ``timecal`` (the rig held nearly still in front of a heated, glowing
lamp ball moved by hand in random cyclic motion — for ``thermokit calibrate time``); each
with ``dark=True`` (lamps off: the colour camera sees a near-black, noisy image).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera, RadTanDistortion, Rig
from thermokit.geometry import invert_transform, transform_from
from thermokit.sim._motion import Trajectory
from thermokit.sim._objects import SceneObject
from thermokit.sim._room_depth import DepthNoise
from thermokit.sim._room_scene import MeshSpec, RoomScene, ball_part, build_room_scene
from thermokit.sim._scene import Part
from thermokit.sim._sensor import FrameTiming, SensorParams, ThermalSensor
from thermokit.sim._visible import ColorSensorParams

VARIANTS = ("walk", "timecal")
DEFAULT_ROOM_DURATION_S = 20.0
#: the walk's route is laid out over this many seconds; longer runs walk it more slowly,
#: shorter runs stop part-way
ROUTE_DURATION_S = 20.0
DEPTH_RATE_HZ = 30.0
RGB_RATE_HZ = 30.0
THERMAL_RATE_HZ = 25.0
CAMERAS = ("depth", "rgb", "thermal")


# ----------------------------------------------------------------------------- rig
def room_rig(rng: np.random.Generator) -> Rig:
    """Depth, colour and thermal cameras; ``rig_from_cam`` with seeded mounting errors."""
    depth = PinholeCamera(np.array([[575.0, 0, 319.5], [0, 575.0, 239.5], [0, 0, 1]]), (640, 480))
    c = rng.uniform(-3.0, 3.0, 2)
    rgb = PinholeCamera(
        np.array([[525.0, 0, 319.5 + c[0]], [0, 525.0, 239.5 + c[1]], [0, 0, 1]]),
        (640, 480),
        RadTanDistortion((0.03, -0.06, 0.0, 0.0, 0.0)),
    )
    thermal = PinholeCamera.from_hfov(
        (640, 480), 60.0, RadTanDistortion((-0.12, 0.05, 0.0, 0.0, 0.0))
    )

    def mount(nominal_m: tuple[float, float, float], rot_deg: float, trans_m: float) -> np.ndarray:
        rot = Rotation.from_rotvec(np.deg2rad(rot_deg) * rng.standard_normal(3)).as_matrix()
        return transform_from(rot, np.asarray(nominal_m) + trans_m * rng.standard_normal(3))

    poses = {
        "depth": np.eye(4),
        "rgb": mount((-0.025, 0.0, 0.0), 0.3, 0.001),
        "thermal": mount((0.0, -0.055, 0.01), 1.0, 0.003),
    }
    return Rig({"depth": depth, "rgb": rgb, "thermal": thermal}, poses)


def _look_at(position: np.ndarray, target: np.ndarray, roll_rad: float) -> np.ndarray:
    """(3, 3) ``site_from_cam`` of an OpenCV camera at ``position`` looking at ``target``."""
    f = target - position
    f = f / np.linalg.norm(f)
    x = np.cross(f, (0.0, 0.0, 1.0))
    x /= np.linalg.norm(x)
    y = np.cross(f, x)
    rot = np.stack([x, y, f], 1)
    return rot @ Rotation.from_rotvec((0.0, 0.0, roll_rad)).as_matrix()


# ----------------------------------------------------------------------------- motion
@dataclass(frozen=True, eq=False)
class HandHeld:
    """A hand-held camera: smooth path and gaze through keyframes, plus hand shake and bob.

    Position and gaze target are C² cubic splines through the keyframes (zero velocity at
    both ends); the camera looks at the target with a slow roll. Hand shake: per rotation
    axis three sinusoids of 0.8 … 6 Hz (``shake_rad`` RMS); translation: a walking bob of
    ``bob_m`` at the step frequency plus 1 mm tremor. ``time_scale``: route seconds per
    scenario second.
    """

    times_s: np.ndarray
    positions: np.ndarray  # (K, 3) site frame
    targets: np.ndarray  # (K, 3) site frame
    seed: int
    shake_rad: float = np.deg2rad(0.25)
    bob_m: float = 0.006
    time_scale: float = 1.0
    _terms: np.ndarray = field(init=False, repr=False)
    _pos: CubicSpline = field(init=False, repr=False)
    _tgt: CubicSpline = field(init=False, repr=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng([self.seed, 7])
        terms = np.stack([rng.uniform(0.8, 6.0, (7, 3)), rng.uniform(0, 2 * np.pi, (7, 3))], -1)
        object.__setattr__(self, "_terms", terms)
        object.__setattr__(
            self, "_pos", CubicSpline(self.times_s, self.positions, bc_type="clamped")
        )
        object.__setattr__(self, "_tgt", CubicSpline(self.times_s, self.targets, bc_type="clamped"))

    def site_from_cam(self, t_s: float) -> np.ndarray:
        """(4, 4) pose at scenario time ``t_s``."""
        tr = float(np.clip(t_s * self.time_scale, self.times_s[0], self.times_s[-1]))
        pos = np.asarray(self._pos(tr), np.float64)
        tgt = np.asarray(self._tgt(tr), np.float64)
        freq, phase = self._terms[..., 0], self._terms[..., 1]
        waves = np.sin(2 * np.pi * freq * t_s + phase)  # (7, 3)
        roll = np.deg2rad(2.0) * np.sin(2 * np.pi * 0.07 * t_s + phase[6, 0])
        rot = _look_at(pos, tgt, roll)
        shake = self.shake_rad * np.sqrt(2.0 / 3.0) * waves[:3].sum(axis=0)
        rot = rot @ Rotation.from_rotvec(shake).as_matrix()
        step = np.sin(2 * np.pi * 1.8 * t_s + phase[3, 0])
        tremor = 0.001 * waves[4:7].sum(axis=0) / np.sqrt(1.5)
        pos = pos + np.array([0.0, 0.0, self.bob_m * step]) + tremor
        return transform_from(rot, pos)


def walk_path(seed: int, duration_s: float) -> HandHeld:
    """The route through rooms A and B (keyframes jittered by the seed)."""
    rng = np.random.default_rng([seed, 3])
    keys = [  # route time, position, gaze target (site frame)
        (0.0, (3.0, 1.1, 1.5), (2.0, 3.6, 1.0)),  # the window wall, radiator, pipes
        (3.0, (2.4, 1.5, 1.45), (1.8, 3.6, 0.6)),
        (6.0, (1.6, 1.7, 1.4), (0.2, 3.4, 1.1)),  # the riser pipe in the NW corner
        (9.0, (1.7, 1.6, 1.5), (0.0, 1.4, 1.0)),  # the west wall and the cabinet
        (12.0, (2.6, 1.6, 1.5), (3.4, 0.1, 0.9)),  # desk and monitor
        (15.0, (3.7, 1.75, 1.5), (5.8, 1.5, 0.5)),  # through the door: floor, box, sofa of B
        (17.5, (5.1, 1.75, 1.5), (8.4, 1.9, 0.8)),  # room B: the radiator on the east wall
        (20.0, (6.0, 1.6, 1.45), (8.3, 3.4, 1.2)),  # the cold NE corner
    ]
    times = np.array([k[0] for k in keys])
    pos = np.array([k[1] for k in keys]) + rng.uniform(-0.12, 0.12, (len(keys), 3)) * (1, 1, 0.4)
    tgt = np.array([k[2] for k in keys]) + rng.uniform(-0.2, 0.2, (len(keys), 3))
    scale = ROUTE_DURATION_S / duration_s if duration_s > ROUTE_DURATION_S else 1.0
    return HandHeld(times, pos, tgt, seed, time_scale=scale)


def hold_still_path(seed: int, duration_s: float) -> HandHeld:
    """The rig held in front of the west wall of room A, drifting by a few cm."""
    rng = np.random.default_rng([seed, 4])
    n = max(2, int(np.ceil(duration_s / 5.0)) + 1)
    times = np.linspace(0.0, max(duration_s, 1e-3), n)
    pos = np.array([2.7, 1.8, 1.3]) + rng.uniform(-0.03, 0.03, (n, 3))
    tgt = np.array([0.0, 1.8, 1.15]) + rng.uniform(-0.08, 0.08, (n, 3))
    return HandHeld(times, pos, tgt, seed, shake_rad=np.deg2rad(0.15), bob_m=0.0)


@dataclass(frozen=True, eq=False)
class BallMotion:
    """A ball moved by hand in random cyclic motion about ``centre`` (site frame).

    Per axis two sinusoids of random frequency (0.25 … 1.3 Hz) and phase;
    ``amplitude_m`` (3,) is each axis's peak (the two terms share it 60 : 40).
    """

    centre: tuple[float, float, float]
    amplitude_m: tuple[float, float, float]
    seed: int
    _terms: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng([self.seed, 5])
        terms = np.stack([rng.uniform(0.25, 1.3, (2, 3)), rng.uniform(0, 2 * np.pi, (2, 3))], -1)
        object.__setattr__(self, "_terms", terms)

    def position(self, t_s: float | np.ndarray) -> np.ndarray:
        """(3,) or (N, 3) ball centre at ``t_s``, site frame."""
        t = np.asarray(t_s, float)[..., None]
        f, ph = self._terms[..., 0], self._terms[..., 1]
        a = np.asarray(self.amplitude_m)
        wave = 0.6 * np.sin(2 * np.pi * f[0] * t + ph[0]) + 0.4 * np.sin(
            2 * np.pi * f[1] * t + ph[1]
        )
        return np.asarray(self.centre) + a * wave

    def pose(self, t_s: float) -> np.ndarray:
        return transform_from(np.eye(3), self.position(t_s))

    def state(self, t_s: float) -> tuple[float, float, float, float]:
        p = self.position(t_s)
        return float(p[0]), float(p[1]), 0.0, 0.0


# ----------------------------------------------------------------------------- timing
@dataclass(frozen=True)
class ThermalTiming:
    """How the thermal camera's timestamps and NUCs relate to the depth (reference) clock.

    ``timestamp = capture + offset_s + delay``, delay ≥ 0: exponential of mean
    ``delay_mean_s`` plus, with probability ``spike_probability``, a uniform extra of
    ``spike_s``; capped at ``delay_max_s`` (below the frame period: arrival order = capture
    order). NUC: the image freezes for ``nuc_duration_s`` every ``nuc_interval_s`` (± 10 %).
    """

    offset_s: float
    delay_mean_s: float = 0.004
    spike_probability: float = 0.05
    spike_s: tuple[float, float] = (0.005, 0.02)
    delay_max_s: float = 0.035
    nuc_interval_s: float = 7.0
    nuc_duration_s: float = 0.4
    nuc_first_s: float = 3.0


@dataclass(eq=False)
class RoomScenario:
    """Everything :func:`~thermokit.sim._room_run.run_room` needs (see the module docstring).

    Attributes
    ----------
    room : the scene with looks and mesh specs
    rig : depth, rgb, thermal with ``rig_from_cam`` (rig = depth camera)
    path : the rig's motion (``site_from_cam`` of the depth camera)
    schedules : per camera, the frames (capture time on the depth clock, reported timestamp)
    nuc_windows_s : (start, end) of every NUC, depth clock
    rgb_offset_s : ``timestamp_rgb = capture + rgb_offset_s``
    thermal_timing : the thermal camera's timestamp model
    ball : the time-calibration target's motion (``timecal`` only)
    """

    seed: int
    duration_s: float
    variant: str
    dark: bool
    room: RoomScene
    rig: Rig
    path: HandHeld
    schedules: dict[str, list[FrameTiming]]
    nuc_windows_s: list[tuple[float, float]]
    rgb_offset_s: float
    thermal_timing: ThermalTiming
    thermal_sensor: ThermalSensor
    color_params: ColorSensorParams
    depth_noise: DepthNoise
    ball: BallMotion | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def site_from_cam(self, camera_id: str, t_s: float) -> np.ndarray:
        """(4, 4) true pose of a camera at capture time ``t_s`` (site frame)."""
        return self.path.site_from_cam(t_s) @ self.rig.rig_from_cam[camera_id]

    @property
    def world_from_site(self) -> np.ndarray:
        """The truth frame: the first depth frame's camera (``trajectory.txt`` starts at I)."""
        return invert_transform(self.site_from_cam("depth", self.schedules["depth"][0].capture_s))

    def frame_count(self) -> int:
        return sum(len(s) for s in self.schedules.values())


def _schedule(rate_hz: float, phase_s: float, duration_s: float) -> np.ndarray:
    n = int(np.floor((duration_s - phase_s) * rate_hz + 1e-9)) + 1
    return phase_s + np.arange(max(n, 0)) / rate_hz


def build_room_scenario(
    seed: int = 0,
    duration_s: float | None = None,
    *,
    variant: str = "walk",
    dark: bool = False,
) -> RoomScenario:
    """Build the ``room`` scenario (see the module docstring).

    Parameters
    ----------
    seed : everything random derives from it (same seed → identical recording)
    duration_s : seconds (default :data:`DEFAULT_ROOM_DURATION_S`)
    variant : ``walk`` or ``timecal``
    dark : lamps off (the colour camera sees almost nothing)

    Raises
    ------
    InvalidInputError
        A negative or non-finite duration, an unknown variant, a bad seed.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidInputError(f"seed must be an int >= 0, got {seed!r}")
    if variant not in VARIANTS:
        raise InvalidInputError(
            f"unknown room variant {variant!r}: choose one of {', '.join(VARIANTS)} "
            "(--variant walk | timecal)"
        )
    duration = DEFAULT_ROOM_DURATION_S if duration_s is None else float(duration_s)
    if not np.isfinite(duration) or duration <= 0:
        raise InvalidInputError(f"duration must be > 0 seconds, got {duration_s!r}")
    if duration > 600:
        raise InvalidInputError(
            f"duration must be at most 600 s for the room scenario, got {duration}"
        )
    rng = np.random.default_rng([seed, 1])
    room = build_room_scene(seed, dark=dark)
    rig = room_rig(rng)
    ball = None
    if variant == "timecal":
        path = hold_still_path(seed, duration)
        ball = BallMotion((1.5, 1.8, 1.25), (0.1, 0.3, 0.2), seed)
        shape, material, look = ball_part()
        room.scene.add(
            SceneObject(
                room.scene.next_id(), "lamp_ball", (Part(shape, material),), cast(Trajectory, ball)
            )
        )
        room.looks.append(look)
        room.meshing.append(MeshSpec(0.01, static=False))
        room.class_names[room.scene.objects[-1].object_id] = "lamp_ball"
    else:
        path = walk_path(seed, duration)
    # clocks: depth = reference (capture at 0, 1/30, …); rgb and thermal at their own phase
    rgb_offset = float(rng.uniform(-0.03, 0.03))
    thermal = ThermalTiming(
        offset_s=float(rng.uniform(0.04, 0.09)), nuc_first_s=float(rng.uniform(2.0, 4.0))
    )
    cap = {
        "depth": _schedule(DEPTH_RATE_HZ, 0.0, duration),
        "rgb": _schedule(RGB_RATE_HZ, float(rng.uniform(0, 1 / RGB_RATE_HZ)), duration),
        "thermal": _schedule(THERMAL_RATE_HZ, float(rng.uniform(0, 1 / THERMAL_RATE_HZ)), duration),
    }
    nuc_windows = []
    t = thermal.nuc_first_s
    while t < duration:
        nuc_windows.append((t, t + thermal.nuc_duration_s))
        t += thermal.nuc_interval_s * float(rng.uniform(0.9, 1.1))
    n_th = len(cap["thermal"])
    delay = rng.exponential(thermal.delay_mean_s, n_th)
    spike = rng.random(n_th) < thermal.spike_probability
    delay += spike * rng.uniform(*thermal.spike_s, n_th)
    delay = np.minimum(delay, thermal.delay_max_s)
    schedules = {}
    for cid in CAMERAS:
        times = cap[cid]
        if cid == "depth":
            stamps = times.copy()
        elif cid == "rgb":
            stamps = times + rgb_offset
        else:
            stamps = times + thermal.offset_s + delay
        nuc = np.zeros(len(times), bool)
        if cid == "thermal":
            for a, b in nuc_windows:
                nuc |= (times >= a) & (times < b)
        schedules[cid] = [
            FrameTiming(i, float(times[i]), float(stamps[i]), bool(nuc[i]), False)
            for i in range(len(times))
        ]
    params = SensorParams(
        netd_c=0.05,
        column_fpn_c=0.03,
        row_fpn_c=0.02,
        vignetting=0.0,
        frame_rate_hz=THERMAL_RATE_HZ,
        timestamp_offset_s=0.0,
        jitter_s=0.0,
        nuc_interval_s=None,
    )
    sensor = ThermalSensor(
        "thermal", rig.cameras["thermal"].resolution_wh, np.random.default_rng([seed, 2]), params
    )
    metadata = {
        "scenario": "room",
        "seed": seed,
        "duration_s": duration,
        "variant": variant,
        "dark": dark,
        "frame_rates_hz": {"depth": DEPTH_RATE_HZ, "rgb": RGB_RATE_HZ, "thermal": THERMAL_RATE_HZ},
        "reference_clock": "depth",
        "world_frame": "the first depth frame's camera frame (OpenCV axes)",
        "reflected_temperature_c": room.scene.reflected_c,
        "object_classes": {int(k): v for k, v in room.class_names.items()},
    }
    return RoomScenario(
        seed,
        duration,
        variant,
        dark,
        room,
        rig,
        path,
        schedules,
        nuc_windows,
        rgb_offset,
        thermal,
        sensor,
        ColorSensorParams(),
        DepthNoise(),
        ball,
        metadata,
    )
