"""Scene objects (a set of parts on a trajectory) and the scene that holds them.

Builders for the usual actors: people, cyclists, cars, buildings, walls, trees, hot-water
buckets. Every builder takes its size and temperatures as arguments (defaults are typical
values) and returns a :class:`SceneObject` in its own frame (x forward, y left, z up,
origin on the ground).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.sim._motion import Stationary, Trajectory
from thermokit.sim._scene import (
    Box,
    Cylinder,
    HeightProfile,
    HotZones,
    Material,
    Part,
    Plane,
    Shape,
    Sky,
    Sphere,
)
from thermokit.vehicle import BELT_HEIGHT_FRACTION, CABIN_INSET_M, DEFAULT_VEHICLE


def _translation(x: float, y: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


#: Axis swap that turns a cylinder's local z axis into the object's y axis (wheels).
_Z_TO_Y = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])


@dataclass(frozen=True, eq=False)
class SceneObject:
    """Parts that move together.

    Parameters
    ----------
    object_id : int, unique in the scene (the id in tracks and MOT boxes).
    class_name : e.g. ``person``, ``cyclist``, ``car``, ``building``, ``board``, ``marker``.
    parts : the shapes, each with its pose in the object frame.
    trajectory : pose over time (``Stationary`` or ``WaypointPath``), world frame; relative to
        the parent object when ``parent`` is set.
    height_m : object height (tracks ground truth).
    active_s : (start, end) seconds during which the object exists in the scene.
    tracked : True for actors whose tracks and 2D boxes are ground truth.
    parent : object this one rides on (a marker on a car's hood).
    """

    object_id: int
    class_name: str
    parts: tuple[Part, ...]
    trajectory: Trajectory = field(default_factory=lambda: Stationary(0.0, 0.0))
    height_m: float = 0.0
    active_s: tuple[float, float] = (-np.inf, np.inf)
    tracked: bool = False
    parent: SceneObject | None = None
    fixed_pose: np.ndarray | None = None

    def world_from_object(self, t_s: float) -> np.ndarray:
        """(4, 4) pose at ``t_s`` (``fixed_pose`` wins over the trajectory)."""
        pose = self.fixed_pose if self.fixed_pose is not None else self.trajectory.pose(t_s)
        if self.parent is not None:
            pose = self.parent.world_from_object(t_s) @ pose
        return pose

    def is_active(self, t_s: float) -> bool:
        return self.active_s[0] <= t_s <= self.active_s[1]


@dataclass(frozen=True)
class PosedPart:
    """A part placed in the world at one instant."""

    shape: Shape
    material: Material
    world_from_local: np.ndarray
    object_index: int


@dataclass(eq=False)
class Scene:
    """Everything a camera can see, plus the sky and the reflected (ambient) temperature.

    ``reflected_c`` is the apparent temperature surfaces with ε < 1 reflect (outdoors: the
    sky seen near 45° elevation; indoors: the room).
    """

    objects: list[SceneObject] = field(default_factory=list)
    sky: Sky = field(default_factory=Sky)
    reflected_c: float = -15.0

    def add(self, obj: SceneObject) -> SceneObject:
        if any(o.object_id == obj.object_id for o in self.objects):
            raise InvalidInputError(f"object id {obj.object_id} is already in the scene")
        self.objects.append(obj)
        return obj

    def next_id(self) -> int:
        return 1 + max((o.object_id for o in self.objects), default=0)

    def posed_parts(self, t_s: float) -> list[PosedPart]:
        """All parts of the active objects at ``t_s``, world frame."""
        out = []
        for index, obj in enumerate(self.objects):
            if not obj.is_active(t_s):
                continue
            world_from_object = obj.world_from_object(t_s)
            for part in obj.parts:
                out.append(
                    PosedPart(
                        part.shape, part.material, world_from_object @ part.object_from_part, index
                    )
                )
        return out


# ----------------------------------------------------------------------------- builders
def ground(texture_material: Material, object_id: int = 0) -> SceneObject:
    """The ground plane z = 0 (world frame)."""
    return SceneObject(object_id, "ground", (Part(Plane(), texture_material),))


def person(
    object_id: int,
    trajectory: Trajectory,
    *,
    height_m: float = 1.75,
    clothing_c: float = 29.0,
    legs_c: float = 27.0,
    face_c: float = 34.0,
    active_s: tuple[float, float] = (-np.inf, np.inf),
    class_name: str = "person",
) -> SceneObject:
    """A standing / walking person: legs, clothed torso (cylinders) and a warm head (sphere).

    Temperatures: legs ``legs_c``, torso ``clothing_c`` warming towards the neck, head
    ``face_c`` (≈ 34 °C).
    """
    if not 1.0 <= height_m <= 2.3:
        raise InvalidInputError(f"person height_m must be within 1.0 … 2.3 m, got {height_m}")
    s = height_m / 1.75
    head_r = 0.11 * s
    hip, shoulder = 0.88 * s, 1.45 * s
    knots = ((0.0, legs_c - 1.0), (hip, legs_c), (hip + 0.05, clothing_c - 1.0),
             (shoulder, clothing_c + 1.0), (shoulder + 0.08, face_c - 1.5))  # fmt: skip
    body = HeightProfile(knots)
    parts = (
        Part(Cylinder(0.14 * s, 0.0, hip), Material(texture=body)),
        Part(Cylinder(0.20 * s, hip, shoulder), Material(texture=body)),
        Part(Cylinder(0.06 * s, shoulder, height_m - 2 * head_r + 0.02), Material(face_c - 1.0)),
        Part(Sphere(head_r), Material(face_c, 0.98), _translation(0, 0, height_m - head_r)),
    )
    return SceneObject(
        object_id, class_name, parts, trajectory, height_m, active_s=active_s, tracked=True
    )


def cyclist(
    object_id: int, trajectory: Trajectory, *, active_s: tuple[float, float] = (-np.inf, np.inf)
) -> SceneObject:
    """A person riding a bicycle (wheels, frame), 1.8 m tall overall."""
    rider = person(0, Stationary(0, 0), height_m=1.75)
    lift = _translation(0.0, 0.0, 0.25)
    parts = [Part(p.shape, p.material, lift @ p.object_from_part) for p in rider.parts[1:]]
    parts.append(Part(Cylinder(0.12, 0.0, 0.9), rider.parts[0].material, lift))  # legs, shorter
    wheel = Material(22.0, 0.95)
    for x in (-0.55, 0.55):
        parts.append(Part(Cylinder(0.34, -0.02, 0.02), wheel, _translation(x, 0, 0.34) @ _Z_TO_Y))
    parts.append(Part(Box((-0.55, -0.03, 0.3), (0.55, 0.03, 0.75)), Material(18.0, 0.3)))
    return SceneObject(
        object_id, "cyclist", tuple(parts), trajectory, 2.0, active_s=active_s, tracked=True
    )


def car(
    object_id: int,
    trajectory: Trajectory,
    *,
    length_m: float = DEFAULT_VEHICLE.length_m,
    width_m: float = DEFAULT_VEHICLE.width_m,
    height_m: float = DEFAULT_VEHICLE.height_m,
    body_c: float = 12.0,
    hood_c: float = 38.0,
    engine_running: bool = True,
    active_s: tuple[float, float] = (-np.inf, np.inf),
    tracked: bool = True,
    cabin_front_m: float | None = None,
) -> SceneObject:
    """A car: lower body with a warm hood and engine front, cabin, four warm tyres, hot exhaust.

    Frame: x forward, origin on the ground at the footprint centre. The default size, the belt
    line and the cabin inset are :mod:`thermokit.vehicle`'s (:data:`DEFAULT_VEHICLE`).
    ``cabin_front_m`` moves the windscreen (default 0.2 m behind the hood).
    """
    for name, v in (("length_m", length_m), ("width_m", width_m), ("height_m", height_m)):
        if not v > 0:
            raise InvalidInputError(f"car {name} must be > 0, got {v}")
    hl, hw = length_m / 2, width_m / 2
    belt = BELT_HEIGHT_FRACTION * height_m
    hood_x0 = hl - 0.3 * length_m
    zones = [((hood_x0, -hw, belt - 0.05), (hl, hw, belt + 0.01), hood_c)]
    if engine_running:
        zones.append(((hl - 0.05, -hw, 0.25), (hl + 0.01, hw, belt - 0.1), hood_c + 8.0))
    body = Material(texture=HotZones(body_c, tuple(zones), emissivity=0.85))
    cabin_x0 = -hl + 0.12 * length_m
    cabin_x1 = hood_x0 - 0.2 if cabin_front_m is None else cabin_front_m
    parts = [
        Part(Box((-hl, -hw, 0.25), (hl, hw, belt)), body),
        Part(
            Box((cabin_x0, -hw + CABIN_INSET_M, belt), (cabin_x1, hw - CABIN_INSET_M, height_m)),
            Material(body_c - 4.0, 0.8),
        ),
    ]
    tyre = Material(30.0 if engine_running else 14.0, 0.95)
    axle = 0.32 * length_m
    for x in (-axle, axle):
        for y in (-hw + 0.12, hw - 0.12):
            parts.append(
                Part(Cylinder(0.31, -0.11, 0.11), tyre, _translation(x, y, 0.31) @ _Z_TO_Y)
            )
    if engine_running:
        exhaust = _translation(-hl - 0.06, hw - 0.4, 0.3) @ np.array(
            [[0.0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]]
        )
        parts.append(Part(Cylinder(0.04, 0.0, 0.12), Material(70.0, 0.9), exhaust))
    return SceneObject(
        object_id, "car", tuple(parts), trajectory, height_m, active_s=active_s, tracked=tracked
    )


def building(
    object_id: int,
    centre_xy: Sequence[float],
    size_xyz: Sequence[float],
    *,
    heading_rad: float = 0.0,
    wall_c: float = 8.0,
    window_rows: int = 0,
) -> SceneObject:
    """A box building (windows: warmer horizontal bands when ``window_rows`` > 0)."""
    sx, sy, sz = (float(v) for v in size_xyz)
    if min(sx, sy, sz) <= 0:
        raise InvalidInputError(f"building size_xyz must be positive, got {size_xyz}")
    zones = tuple(
        ((-sx, -sy, 1.0 + 3.0 * k), (sx, sy, 2.2 + 3.0 * k), wall_c + 6.0)
        for k in range(window_rows)
        if 2.2 + 3.0 * k < sz
    )
    mat = Material(texture=HotZones(wall_c, zones, emissivity=0.92))
    box = Box((-sx / 2, -sy / 2, 0.0), (sx / 2, sy / 2, sz))
    return SceneObject(
        object_id,
        "building",
        (Part(box, mat),),
        Stationary(centre_xy[0], centre_xy[1], heading_rad),
        sz,
    )


def tree(object_id: int, xy: Sequence[float], *, height_m: float = 5.0) -> SceneObject:
    """A trunk and a round crown at near-ambient temperature."""
    crown_r = 0.3 * height_m
    parts = (
        Part(Cylinder(0.15, 0.0, height_m - crown_r), Material(6.0, 0.95)),
        Part(Sphere(crown_r), Material(2.0, 0.97), _translation(0, 0, height_m - crown_r)),
    )
    return SceneObject(object_id, "tree", parts, Stationary(*xy[:2]), height_m)


def bucket(
    object_id: int, xy: Sequence[float], *, water_c: float = 65.0, radius_m: float = 0.15,
    height_m: float = 0.3,
) -> SceneObject:  # fmt: skip
    """A hot-water bucket standing on the ground point ``xy`` (a ground-plane target)."""
    r, h = radius_m, height_m
    water = (((-r, -r, h - 1e-3), (r, r, h + 1e-3), water_c),)  # the open top
    mat = Material(texture=HotZones(water_c - 12.0, water, emissivity=0.95))
    parts = (Part(Cylinder(radius_m, 0.0, height_m), mat),)
    return SceneObject(object_id, "bucket", parts, Stationary(*xy[:2]), height_m)
