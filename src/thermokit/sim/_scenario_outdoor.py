"""Outdoor scenarios: ``blindspot`` (PanoTherm rig on a car) and ``parking`` (mast camera).

World frame: x, y on the ground (z up), origin where the ego car's footprint centre starts
(blindspot) or at the mast's foot (parking).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypedDict, Unpack

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import Rig
from thermokit.sim._motion import Stationary, WaypointPath, _pose
from thermokit.sim._objects import Scene, building, car, cyclist, ground, person, tree
from thermokit.sim._rigs import (
    CAR_LENGTH_M,
    CAR_WIDTH_M,
    panotherm_rig,
    panotherm_vehicle_from_rig,
)
from thermokit.sim._scenarios import Scenario, check_duration
from thermokit.sim._scene import GroundTexture, Material, Sky
from thermokit.sim._sensor import SensorParams, ThermalSensor
from thermokit.sim._targets import marker_target
from thermokit.vehicle import DEFAULT_HOOD_MARKER, DEFAULT_VEHICLE

#: The ego car and its hood marker (black-border side, centre in the vehicle frame, height
#: of the plate) are :mod:`thermokit.vehicle`'s; these names are kept as aliases.
HOOD_MARKER_SIZE_M = DEFAULT_HOOD_MARKER.size_m
HOOD_MARKER_CENTRE_M = DEFAULT_HOOD_MARKER.centre_xy_m
EGO_HEIGHT_M = DEFAULT_VEHICLE.height_m
HOOD_MARKER_HEIGHT_M = DEFAULT_HOOD_MARKER.height_m
#: Where the rendered ego car's windscreen starts (x, metres). The vehicle description's
#: cabin ends at 0.07 · length = 0.315 m (what PanoTherm masks); the simulated body has
#: always been drawn 1.5 cm shorter, and stays so, so that renders do not change.
_EGO_CABIN_FRONT_M = 0.3
_DEFAULT_SENSOR = SensorParams(drop_probability=0.002)
#: The ego car's drives in the blindspot scenario (``blindspot_scenario(drive=…)``).
DRIVES = ("straight", "turns")
#: The ``turns`` drive: parked this long, then this speed through a left and a right 90° turn.
TURNS_START_S = 3.0
TURNS_SPEED_MPS = 2.5
TURNS_RADIUS_M = 6.0


@dataclass(frozen=True)
class ArcDrive:
    """Drive along straight lines and circular arcs at one speed, after standing still.

    Parameters
    ----------
    segments : ((length_m, curvature_per_m), …): curvature 0 = straight, > 0 = turning left
        (radius ``1 / curvature``), < 0 = right.
    speed_mps : speed while driving, m/s (> 0).
    start_s : time the drive starts; before it the car stands at the start, after the last
        segment it stands at the end.
    x_m, y_m, heading_rad : start pose, world frame.

    The heading is continuous (the yaw rate steps between 0 and ``speed · curvature`` where
    an arc begins or ends), unlike :class:`~thermokit.sim.WaypointPath`'s corners.
    """

    segments: tuple[tuple[float, float], ...]
    speed_mps: float
    start_s: float = 0.0
    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0
    z_m: float = 0.0
    _starts: tuple[tuple[float, float, float, float], ...] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if not self.segments or any(length <= 0 for length, _ in self.segments):
            raise InvalidInputError("ArcDrive needs segments of positive length")
        if not self.speed_mps > 0:
            raise InvalidInputError(f"speed_mps must be > 0, got {self.speed_mps}")
        starts, s = [], 0.0
        x, y, h = self.x_m, self.y_m, self.heading_rad
        for length, k in self.segments:
            starts.append((s, x, y, h))
            x, y, h = self._advance(x, y, h, k, length)
            s += length
        starts.append((s, x, y, h))
        object.__setattr__(self, "_starts", tuple(starts))

    @staticmethod
    def _advance(x: float, y: float, h: float, k: float, ds: float) -> tuple[float, float, float]:
        if abs(k) < 1e-12:
            return x + ds * np.cos(h), y + ds * np.sin(h), h
        h1 = h + k * ds
        return x + (np.sin(h1) - np.sin(h)) / k, y - (np.cos(h1) - np.cos(h)) / k, h1

    @property
    def end_s(self) -> float:
        return self.start_s + self._starts[-1][0] / self.speed_mps

    def state(self, t_s: float) -> tuple[float, float, float, float]:
        total = self._starts[-1][0]
        s = float(np.clip((t_s - self.start_s) * self.speed_mps, 0.0, total))
        moving = self.start_s < t_s < self.end_s
        i = 0
        while i + 1 < len(self.segments) and self._starts[i + 1][0] <= s:
            i += 1
        s0, x, y, h = self._starts[i]
        x, y, h = self._advance(x, y, h, self.segments[i][1], s - s0)
        return float(x), float(y), float(h), self.speed_mps if moving else 0.0

    def pose(self, t_s: float) -> np.ndarray:
        x, y, heading, _ = self.state(t_s)
        return _pose(x, y, self.z_m, heading)


def turns_drive() -> ArcDrive:
    """The ``turns`` drive: 10 m straight, 90° left, 6 m, 90° right, then straight on."""
    k, quarter = 1.0 / TURNS_RADIUS_M, 0.5 * np.pi * TURNS_RADIUS_M
    segments = ((10.0, 0.0), (quarter, k), (6.0, 0.0), (quarter, -k), (200.0, 0.0))
    return ArcDrive(segments, TURNS_SPEED_MPS, start_s=TURNS_START_S)


def _sensors(rig: Rig, seed_seq: np.random.SeedSequence, params: SensorParams, duration_s: float):
    sensors, schedules = {}, {}
    for cid, child in zip(rig.names, seed_seq.spawn(len(rig)), strict=True):
        sensor = ThermalSensor(cid, rig[cid].resolution_wh, np.random.default_rng(child), params)
        sensors[cid] = sensor
        schedules[cid] = sensor.schedule(0.0, duration_s)
    return sensors, schedules


class _PathKw(TypedDict, total=False):
    """Optional keyword arguments of :class:`WaypointPath` used by :func:`_path`."""

    dwell_s: float | tuple[float, ...]
    start_s: float


def _path(points: list[tuple[float, float]], speed: float, **kw: Unpack[_PathKw]) -> WaypointPath:
    return WaypointPath(np.array(points, float), speed, **kw)


def blindspot_scenario(
    seed: int,
    duration_s: float = 20.0,
    *,
    sensor_params: SensorParams | None = None,
    drive: str = "straight",
) -> Scenario:
    """The rig on a car among pedestrians.

    ``drive="straight"``: parked for the first 40 % of the time, then driving at 1.5 m/s.
    ``drive="turns"``: parked for :data:`TURNS_START_S`, then at 2.5 m/s 10 m straight on, a
    90° left turn (radius 6 m, 0.42 rad/s), 6 m, a 90° right turn and straight on, with two
    more people at the junction (one standing at its outer corner, one walking inside it).
    Pedestrians at 2–15 m through the blind spots and across the wrap seam behind the car,
    people crossing each other, a standing person, a cyclist, another car, the hood marker.
    """
    duration_s = check_duration(duration_s)
    if drive not in DRIVES:
        raise InvalidInputError(f"unknown drive {drive!r}: choose one of {', '.join(DRIVES)}")
    seeds = np.random.SeedSequence(seed).spawn(4)
    rng = np.random.default_rng(seeds[0])
    rig = panotherm_rig(rng)
    vehicle_from_rig = panotherm_vehicle_from_rig()
    scene = Scene(sky=Sky(-35.0, -5.0), reflected_c=-15.0)
    patches = [((-60.0, 7.0, 60.0, 40.0), 8.0, 0.98), ((-60.0, -40.0, 60.0, -9.0), 9.0, 0.98)]
    for x in np.arange(-40.0, 60.0, 6.0):  # dashed centre line of the next lane
        patches.append(((x, -4.55, x + 3.0, -4.45), 11.0, 0.9))
    patches.append(((-40.0, 2.35, 60.0, 2.5), 11.5, 0.9))  # edge line
    tex = GroundTexture(16.0, 0.95, tuple(patches), 0.6, int(rng.integers(1 << 31)))
    scene.add(ground(Material(texture=tex)))
    ego_path = (
        _path([(0.0, 0.0), (200.0, 0.0)], 1.5, dwell_s=(0.4 * duration_s, 0.0))
        if drive == "straight"
        else turns_drive()
    )
    ego = scene.add(car(scene.next_id(), ego_path,  # type: ignore[arg-type]  # ArcDrive: state + pose
                        length_m=DEFAULT_VEHICLE.length_m,
                        width_m=DEFAULT_VEHICLE.width_m, height_m=EGO_HEIGHT_M, tracked=False,
                        cabin_front_m=_EGO_CABIN_FRONT_M))  # fmt: skip
    world_from_vehicle = ego.world_from_object
    cx, cy = HOOD_MARKER_CENTRE_M
    s = HOOD_MARKER_SIZE_M
    vehicle_from_marker = DEFAULT_HOOD_MARKER.vehicle_from_marker()
    marker = marker_target(
        scene.next_id(), s, ego, vehicle_from_marker, marker_id=DEFAULT_HOOD_MARKER.marker_id
    )
    scene.add(marker.obj)
    scene.add(building(scene.next_id(), (40.0, 0.0), (8.0, 30.0, 9.0), window_rows=2))
    scene.add(building(scene.next_id(), (-5.0, 22.0), (30.0, 6.0, 6.0), wall_c=6.0))
    for xy in ((12.0, 9.0), (-14.0, -11.0), (25.0, -12.0)):
        scene.add(tree(scene.next_id(), xy))
    scene.add(car(scene.next_id(), Stationary(3.0, 5.0, 0.0), engine_running=False,
                  body_c=9.0, hood_c=9.5, tracked=True))  # fmt: skip
    walkers: list[tuple[list[tuple[float, float]], float, _PathKw]] = [
        ([(-6.0, 9.0), (-6.0, -9.0)], 1.3, {}),  # behind the car, across the seam
        ([(5.0, -2.2), (-5.0, -2.2)], 1.0, {"start_s": 0.5}),  # right blind spot
        ([(9.0, 7.0), (-3.0, 3.2)], 1.6, {}),  # diagonal on the left
        ([(11.0, -5.0), (11.0, 5.0)], 1.2, {}),  # these two cross in front
        ([(11.0, 5.0), (11.0, -5.0)], 1.5, {}),
        ([(-3.0, -6.0), (2.0, -4.0), (6.0, -7.0)], 0.6, {"dwell_s": (0.0, 2.0, 0.0)}),
    ]
    if drive == "turns":  # at the junction: outside the left turn, inside the right one
        walkers.append(([(18.0, -1.0), (18.5, -1.0)], 0.3, {"dwell_s": (0.0, 30.0)}))
        walkers.append(([(20.0, 5.0), (20.0, 15.0)], 1.1, {"start_s": 4.0}))
    for points, speed, kw in walkers:
        height = float(rng.uniform(1.55, 1.95))
        clothing = float(rng.uniform(26.0, 32.0))
        scene.add(person(scene.next_id(), _path(points, speed, **kw), height_m=height,
                         clothing_c=clothing))  # fmt: skip
    scene.add(person(scene.next_id(), Stationary(-10.0, -4.0, 0.5), height_m=1.7,
                     class_name="static_person"))  # fmt: skip
    scene.add(cyclist(scene.next_id(), _path([(-18.0, 3.8), (40.0, 3.8)], 4.5, start_s=1.0)))
    scene.add(car(scene.next_id(), _path([(45.0, -6.0), (-45.0, -6.0)], 6.0), hood_c=45.0))
    params = sensor_params or _DEFAULT_SENSOR
    sensors, schedules = _sensors(rig, seeds[1], params, duration_s)
    metadata = {
        "scenario": "blindspot",
        "seed": int(seed),
        "duration_s": duration_s,
        "world_frame": "ground, origin at the ego car's start (x forward, y left, z up)",
        "car_length_m": CAR_LENGTH_M,
        "car_width_m": CAR_WIDTH_M,
        "car_height_m": EGO_HEIGHT_M,
        "drive": drive,
        "ego_motion": "parked until 40 % of the duration, then 1.5 m/s forward"
        if drive == "straight"
        else f"parked {TURNS_START_S:g} s, then {TURNS_SPEED_MPS:g} m/s: 10 m, 90° left "
        f"(radius {TURNS_RADIUS_M:g} m), 6 m, 90° right, straight on",
        "vehicle_signals": "vehicle.csv (yaw rate and speed, as from the CAN bus)",
        "hood_marker": {
            "dictionary": DEFAULT_HOOD_MARKER.dictionary,
            "id": DEFAULT_HOOD_MARKER.marker_id,
            "size_m": s,
            "height_m": HOOD_MARKER_HEIGHT_M,
            "centre_vehicle_m": [cx, cy],
            "corners": "groundtruth/corners.csv (target hood_marker)",
        },
        "ego": "groundtruth/ego.csv (world_from_vehicle over time)",
    }
    return Scenario(
        "blindspot", scene, rig, lambda t: world_from_vehicle(t) @ vehicle_from_rig, sensors,
        schedules, [marker], duration_s, metadata, vehicle_from_rig=vehicle_from_rig,
        world_from_vehicle=world_from_vehicle, supersample=4,
    )  # fmt: skip


def parking_scenario(
    seed: int, duration_s: float = 30.0, *, sensor_params: SensorParams | None = None
) -> Scenario:
    """The parking test bed seen by its thermal camera alone (``thermal``, 640×480, 10 Hz).

    The mast head 10 m up, 26° down, looking east over a lot of three planes (lot, ramp,
    pavement) with parked cars, cars arriving over the ramp and leaving, people walking,
    getting out of and into cars; the mast shakes in the wind (``cam_shake``). The whole
    test bed (three cameras, survey, events) is :func:`thermokit.sim.simulate` ``("parking")``;
    this is its thermal part, for stabilisation and rendering work.
    """
    from thermokit.sim._parking_run import thermal_scenario
    from thermokit.sim._parking_scene import build_world, head_cameras

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidInputError(f"seed must be an int >= 0, got {seed!r}")
    duration_s = check_duration(duration_s)
    world = build_world(seed, duration_s)
    camera = head_cameras(0.125)["thermal"]
    return thermal_scenario(world, camera, seed, duration_s, sensor_params)
