"""The ``parking`` test bed's world: a mast head with three cameras over a lot of three planes.

Site frame = local east-north-up at :data:`SITE_ANCHOR` (x east, y north, z up, metres); the
mast stands at the origin and its head looks east, tilted down.

Ground planes (:data:`PLANES`): ``lot`` (z = 0, the infinite ground), ``pavement`` (a
kerb-raised walkway along the lot's south side, a box whose top is at z = 0.15 m) and
``ramp`` (a tilted slab: the drive-in from the road, rising from the lot's east edge at
z = 0 to the road 1 m higher, 10 m further east). Every plane carries the lot's thermal
grain (:class:`~thermokit.sim.GroundTexture`, the stabiliser tracks it) and a visible-band
albedo texture. Objects on the ground follow the plane they stand on
(:class:`OnGround`): their z is the plane height at their footprint, cars pitch on the ramp.

The head (:func:`parking_rig`): ``thermal`` (640×480, the trigger master), ``hdr`` (1280×800)
and ``color`` (3072×2048 × ``color_scale``), all looking the same way, 22.5 cm apart along
the head's x axis; the wind shakes the head rigidly (one rotation about the thermal camera's
centre, in its frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera, RadTanDistortion
from thermokit.geometry import transform_from
from thermokit.sim._motion import Stationary, WaypointPath, WindShake
from thermokit.sim._objects import (
    Scene,
    SceneObject,
    bucket,
    building,
    car,
    ground,
    person,
)
from thermokit.sim._rigs import look_rotation
from thermokit.sim._scene import Box, Cylinder, GroundTexture, Material, Part, Sky, Sphere
from thermokit.sim._visible import Look, Uniform, value_noise

# ----------------------------------------------------------------------------- constants
#: WGS84 anchor of the site frame (a parking lot near Munich; the mast's foot).
SITE_ANCHOR = {"lat_deg": 48.137154, "lon_deg": 11.576124, "alt_m": 519.0}
MAST_HEIGHT_M = 10.0
PITCH_DOWN_DEG = 26.0
#: Camera spacing on the head (along the head's x axis = the cameras' x axis): the
#: hdr camera 22.5 cm to the thermal's left, the colour camera 22.5 cm to its right, so the
#: outer two are 45 cm apart.
HEAD_OFFSET_M = {"thermal": 0.0, "hdr": -0.225, "color": 0.225}
CAMERAS = ("thermal", "hdr", "color")
THERMAL_WH = (640, 480)
HDR_WH = (1280, 800)
COLOR_WH = (3072, 2048)
HFOV_DEG = {"thermal": 50.0, "hdr": 56.0, "color": 54.0}
DISTORTION = {
    "thermal": (-0.12, 0.03, 0.0, 0.0, 0.0),
    "hdr": (-0.08, 0.012, 0.0003, -0.0002, 0.0),
    "color": (-0.05, 0.006, 0.0, 0.0, 0.0),
}
#: The colour lens's transversal chromatic aberration: per-channel radial scale about the
#: principal point (a point imaged at ``u`` in green is at ``c + s · (u − c)`` in that channel).
TCA_SCALE = {"r": 1.0015, "g": 1.0, "b": 0.9985}
FRAME_RATE_HZ = 10.0
WIND_SHAKE_RMS_DEG = 0.15
LIGHTINGS = ("sun", "shade", "night")
DEFAULT_COLOR_SCALE = 0.5

# the layout (site metres)
LOT_XY = (10.0, -8.0, 34.0, 8.0)  # x0, y0, x1, y1
PAVEMENT_XY = (8.0, -11.0, 42.0, -8.0)
PAVEMENT_Z_M = 0.15
RAMP_X = (34.0, 44.0)
RAMP_HALF_WIDTH_M = 3.5
RAMP_RISE_M = 1.0
ROAD_XY = (44.0, -40.0, 90.0, 40.0)
PLANES = ("lot", "ramp", "pavement")
#: Zones of the arrive / leave events (site metres, counter-clockwise polygons).
ZONES: dict[str, list[list[float]]] = {
    "lot": [[10.0, -8.0], [34.0, -8.0], [34.0, 8.0], [10.0, 8.0]],
    "pavement": [[8.0, -11.0], [42.0, -11.0], [42.0, -8.0], [8.0, -8.0]],
}
LAMP_POSTS_XY = ((14.0, -9.5), (26.0, -9.5), (38.0, -9.5), (20.0, 9.5), (32.0, 9.5))
LAMP_HEIGHT_M = 6.0


def ground_height(x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
    """Height (m) of the walkable surface at site ``(x, y)``: lot 0, pavement, ramp, road."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    z = np.zeros(np.broadcast(x, y).shape)
    px0, py0, px1, py1 = PAVEMENT_XY
    z = np.where((x >= px0) & (x <= px1) & (y >= py0) & (y <= py1), PAVEMENT_Z_M, z)
    on_ramp = (x >= RAMP_X[0]) & (x <= RAMP_X[1]) & (np.abs(y) <= RAMP_HALF_WIDTH_M)
    z = np.where(on_ramp, RAMP_RISE_M * (x - RAMP_X[0]) / (RAMP_X[1] - RAMP_X[0]), z)
    rx0, ry0, rx1, ry1 = ROAD_XY
    return np.where((x > rx0) & (x <= rx1) & (y >= ry0) & (y <= ry1), RAMP_RISE_M, z)


def plane_of(x: float, y: float) -> str:
    """The survey plane under site ``(x, y)`` (``lot`` also outside the lot's zone)."""
    px0, py0, px1, py1 = PAVEMENT_XY
    if px0 <= x <= px1 and py0 <= y <= py1:
        return "pavement"
    if RAMP_X[0] <= x <= RAMP_X[1] and abs(y) <= RAMP_HALF_WIDTH_M:
        return "ramp"
    return "lot"


def ramp_from_local() -> np.ndarray:
    """(4, 4) site_from_ramp: the ramp frame (x east up the slope, z normal) at its foot."""
    slope = np.arctan2(RAMP_RISE_M, RAMP_X[1] - RAMP_X[0])
    c, s = np.cos(slope), np.sin(slope)
    rot = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])  # x tilted up by ``slope``
    return transform_from(rot, (RAMP_X[0], 0.0, 0.0))


def plane_outlines() -> dict[str, np.ndarray]:
    """Per plane its outline in site metres, (K, 3) counter-clockwise seen from above."""
    lx0, ly0, lx1, ly1 = LOT_XY
    px0, py0, px1, py1 = PAVEMENT_XY
    r0, r1, hw = RAMP_X[0], RAMP_X[1], RAMP_HALF_WIDTH_M
    return {
        "lot": np.array([[lx0, ly0, 0.0], [lx1, ly0, 0.0], [lx1, ly1, 0.0], [lx0, ly1, 0.0]]),
        "ramp": np.array(
            [[r0, -hw, 0.0], [r1, -hw, RAMP_RISE_M], [r1, hw, RAMP_RISE_M], [r0, hw, 0.0]]
        ),
        "pavement": np.array(
            [
                [px0, py0, PAVEMENT_Z_M],
                [px1, py0, PAVEMENT_Z_M],
                [px1, py1, PAVEMENT_Z_M],
                [px0, py1, PAVEMENT_Z_M],
            ]
        ),
    }


# ----------------------------------------------------------------------------- the head
def check_color_scale(color_scale: float) -> float:
    """Validate ``--color-scale`` (0 < s ≤ 1: the colour camera's resolution factor)."""
    if isinstance(color_scale, bool):
        raise InvalidInputError(f"color scale must be a number in (0, 1], got {color_scale!r}")
    s = float(color_scale)
    if not np.isfinite(s) or not 0.0 < s <= 1.0:
        raise InvalidInputError(
            f"color scale must be in (0, 1] (1 = the full 3072x2048 6 MP camera; tests use "
            f"0.125), got {color_scale!r}: pass e.g. --color-scale 0.5"
        )
    w, h = round(COLOR_WH[0] * s), round(COLOR_WH[1] * s)
    if min(w, h) < 64:
        raise InvalidInputError(
            f"color scale {s} gives a {w}x{h} colour camera: use --color-scale >= "
            f"{64 / COLOR_WH[1]:.3f}"
        )
    return s


def head_cameras(color_scale: float = DEFAULT_COLOR_SCALE) -> dict[str, PinholeCamera]:
    """The three cameras' models (the true ones = the lab calibration)."""
    s = check_color_scale(color_scale)
    wh = {"thermal": THERMAL_WH, "hdr": HDR_WH,
          "color": (round(COLOR_WH[0] * s), round(COLOR_WH[1] * s))}  # fmt: skip
    return {
        cid: PinholeCamera.from_hfov(wh[cid], HFOV_DEG[cid], RadTanDistortion(DISTORTION[cid]))
        for cid in CAMERAS
    }


def world_from_head_nominal() -> np.ndarray:
    """(4, 4) the head's (= the thermal camera's) nominal pose: 10 m up, looking east, tilted."""
    return transform_from(look_rotation(0.0, np.deg2rad(PITCH_DOWN_DEG)), (0, 0, MAST_HEIGHT_M))


def head_from_cam(camera_id: str) -> np.ndarray:
    """(4, 4) the camera's pose in the head (thermal camera) frame: a shift along x."""
    return transform_from(np.eye(3), (HEAD_OFFSET_M[camera_id], 0.0, 0.0))


# ----------------------------------------------------------------------------- motion
@dataclass(frozen=True)
class OnGround:
    """A ground trajectory whose z follows :func:`ground_height`; cars also pitch on slopes."""

    path: WaypointPath | Stationary
    pitch: bool = False

    def state(self, t_s: float) -> tuple[float, float, float, float]:
        return self.path.state(t_s)

    def z(self, t_s: float) -> float:
        x, y, _, _ = self.path.state(t_s)
        return float(ground_height(x, y))

    def pose(self, t_s: float) -> np.ndarray:
        x, y, heading, _ = self.path.state(t_s)
        c, s = np.cos(heading), np.sin(heading)
        out = np.eye(4)
        out[:3, 3] = (x, y, float(ground_height(x, y)))
        yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        if self.pitch:
            step = 0.8  # half a wheelbase-ish: the slope under the car
            ahead = float(ground_height(x + step * c, y + step * s))
            behind = float(ground_height(x - step * c, y - step * s))
            a = np.arctan2(ahead - behind, 2 * step)  # nose up for a positive slope
            ca, sa = np.cos(a), np.sin(a)
            yaw = yaw @ np.array([[ca, 0.0, -sa], [0.0, 1.0, 0.0], [sa, 0.0, ca]])
        out[:3, :3] = yaw
        return out


def _path(points: Sequence[tuple[float, float]], speed: float, **kw: Any) -> WaypointPath:
    return WaypointPath(np.array(points, float), speed, **kw)


# ----------------------------------------------------------------------------- world
@dataclass(eq=False)
class ParkingWorld:
    """The scene and what the visible renderer and the ground truth need besides it.

    Attributes
    ----------
    scene : objects (index order = ``scene.objects``)
    looks : per object, one :class:`Look` per part (visible band)
    shake : the head's wind shake
    survey_points : survey only: rows ``(point_id, kind, plane, x, y, z)``
    marks_site : survey only: (M, 3) painted mark centres, site metres
    headlights : object ids of the cars whose headlights are on (while they move)
    """

    scene: Scene
    looks: list[tuple[Look, ...]]
    shake: WindShake
    duration_s: float
    survey_points: list[tuple[str, str, str, float, float, float]] = field(default_factory=list)
    marks_site: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def looks_for(self, t_s: float) -> list[Look]:
        """One look per posed part of ``scene.posed_parts(t_s)`` (same order)."""
        out: list[Look] = []
        for obj, looks in zip(self.scene.objects, self.looks, strict=True):
            if obj.is_active(t_s):
                out.extend(looks)
        return out


#: the visible ground grain: a seeded tile of 1024² texels of 3 cm (repeats every 30.7 m)
_TILE_TEXELS = 1024
_TILE_M = 0.03


class GroundAlbedo:
    """Visible albedo of a ground surface: base colour × grain, painted lines and marks.

    Coordinates are the part's local frame (the lot and the pavement: site metres; the ramp:
    its own frame). ``lines``: ``(x0, y0, x1, y1)`` white paint; ``marks``: (M, 2) centres of
    survey marks (white disc r 0.12 m in a black disc r 0.16 m).
    """

    def __init__(
        self, rgb: tuple[float, float, float], seed: int, *, grain: float = 0.18,
        lines: Sequence[tuple[float, float, float, float]] = (),
        marks: np.ndarray | None = None, patches: Sequence[tuple[tuple[float, ...],
                                                                 tuple[float, ...]]] = (),
    ) -> None:  # fmt: skip
        self.rgb = np.asarray(rgb, np.float32)
        self.seed = int(seed)
        self.grain = float(grain)
        self.lines = tuple(lines)
        self.marks = np.zeros((0, 2)) if marks is None else np.asarray(marks, float)[:, :2]
        self.patches = tuple(patches)
        self._tile: np.ndarray | None = None
        b = np.array(self.lines).reshape(-1, 4)
        self._lines_box = (
            (b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()) if len(b) else (0, 0, 0, 0)
        )

    def _tone(self) -> np.ndarray:
        if self._tile is None:  # built on first use (not pickled into every worker twice)
            rng = np.random.default_rng(self.seed)
            n = _TILE_TEXELS
            tile = value_noise(rng, (n, n), 0.25 / _TILE_M) + 0.6 * value_noise(rng, (n, n), 2.5)
            self._tile = (1.0 + self.grain * tile / 1.17).astype(np.float32)
        return self._tile

    def __call__(self, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        x, y = p[0], p[1]
        tile = self._tone()
        size = tile.shape[0]
        col = (np.floor(x * np.float32(1.0 / _TILE_M)).astype(np.int64)) % size
        row = (np.floor(y * np.float32(1.0 / _TILE_M)).astype(np.int64)) % size
        tone = tile[row, col]
        out = self.rgb[None, :] * tone[:, None]
        for (x0, y0, x1, y1), rgb in self.patches:
            inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
            out[inside] = np.asarray(rgb, np.float32) * tone[inside, None]
        if self.lines:
            bx0, by0, bx1, by1 = self._lines_box
            cand = np.flatnonzero((x >= bx0) & (x <= bx1) & (y >= by0) & (y <= by1))
            xc, yc = x[cand], y[cand]
            for x0, y0, x1, y1 in self.lines:
                out[cand[(xc >= x0) & (xc <= x1) & (yc >= y0) & (yc <= y1)]] = (0.75, 0.75, 0.72)
        for mx, my in self.marks:
            sel = np.flatnonzero((np.abs(x - mx) < 0.17) & (np.abs(y - my) < 0.17))
            if len(sel):
                r = np.hypot(x[sel] - mx, y[sel] - my)
                out[sel[r <= 0.16]] = (0.02, 0.02, 0.02)
                out[sel[r <= 0.12]] = (0.85, 0.85, 0.85)
        return np.clip(out, 0.0, 1.0).astype(np.float32)


@dataclass(frozen=True)
class Headlights:
    """Car body albedo; emission: headlights on the front face (and tail lights)."""

    length_m: float
    width_m: float
    radiance: float = 2.0

    def __call__(self, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        out = np.zeros((p.shape[1], 3), np.float32)
        hl, hw = self.length_m / 2, self.width_m / 2
        lamp = (
            (p[2] > 0.55) & (p[2] < 0.72) & (np.abs(p[1]) > hw - 0.45) & (np.abs(p[1]) < hw - 0.1)
        )
        out[lamp & (p[0] > hl - 0.01)] = (self.radiance, self.radiance, 0.9 * self.radiance)
        out[lamp & (p[0] < -hl + 0.01)] = (0.15 * self.radiance, 0.0, 0.0)
        return out


_CAR_COLOURS = ((0.80, 0.80, 0.80), (0.04, 0.04, 0.045), (0.55, 0.05, 0.04), (0.05, 0.12, 0.45),
                (0.45, 0.46, 0.48), (0.6, 0.55, 0.35))  # fmt: skip


def _car_looks(obj: SceneObject, rgb: tuple[float, float, float], lights: bool) -> tuple[Look, ...]:
    body = Look(Uniform(rgb), Headlights(4.5, 1.8) if lights else None)
    looks = [body, Look(Uniform((0.03, 0.035, 0.04)))]  # body, cabin (tinted glass)
    looks += [Look(Uniform((0.03, 0.03, 0.03)))] * (len(obj.parts) - 2)  # tyres, exhaust
    return tuple(looks)


def _person_looks(rng: np.random.Generator) -> tuple[Look, ...]:
    trousers = tuple(float(v) for v in rng.uniform(0.03, 0.35, 3))
    top = tuple(float(v) for v in rng.uniform(0.03, 0.7, 3))
    skin = (0.45, 0.32, 0.25)
    return (Look(Uniform(trousers)), Look(Uniform(top)), Look(Uniform(skin)),  # type: ignore[arg-type]
            Look(Uniform(skin)))  # fmt: skip


def _lamp_post(object_id: int, xy: tuple[float, float]) -> SceneObject:
    z0 = float(ground_height(*xy))
    parts = (
        Part(Cylinder(0.07, 0.0, LAMP_HEIGHT_M), Material(6.0, 0.3)),
        Part(Sphere(0.22), Material(25.0, 0.9), _translate(0.0, 0.0, LAMP_HEIGHT_M + 0.1)),
    )
    return SceneObject(object_id, "lamp_post", parts, Stationary(xy[0], xy[1], 0.0, z0),
                       LAMP_HEIGHT_M)  # fmt: skip


def _translate(x: float, y: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def _ground_objects(
    scene: Scene, looks: list[tuple[Look, ...]], rng: np.random.Generator,
    marks: dict[str, np.ndarray],
) -> None:  # fmt: skip
    """Lot (infinite ground with grass around), pavement box, ramp slab, road box."""
    # thermal: the lot's grain (0.4 K RMS, what the stabiliser tracks) on every plane
    lines = [(x - 0.06, y0, x + 0.06, y1) for x in np.arange(12.0, 32.1, 2.5)
             for y0, y1 in ((3.8, 8.0), (-8.0, -3.8))]  # bay lines  # fmt: skip
    patches_t = [((x0, y0, x1, y1), 10.0, 0.9) for x0, y0, x1, y1 in lines]
    grass = [((-40.0, 11.0, 44.0, 60.0), 8.0, 0.98), ((-40.0, -60.0, 44.0, -11.0), 8.0, 0.98)]
    tex = GroundTexture(14.0, 0.95, tuple(grass + patches_t), 0.5, int(rng.integers(1 << 31)),
                        grain_c=0.4)  # fmt: skip
    grass_v = (((-40.0, 11.0, 44.0, 60.0), (0.06, 0.12, 0.04)),
               ((-40.0, -60.0, 44.0, -11.0), (0.06, 0.12, 0.04)))  # fmt: skip
    scene.add(ground(Material(texture=tex), object_id=scene.next_id()))
    albedo = GroundAlbedo((0.09, 0.09, 0.095), int(rng.integers(1 << 30)), lines=lines,
                          marks=marks["lot"], patches=grass_v)  # fmt: skip
    looks.append((Look(albedo),))
    # pavement: a kerb-raised slab (concrete, a little warmer in the thermal)
    px0, py0, px1, py1 = PAVEMENT_XY
    tex_p = GroundTexture(15.0, 0.94, (), 0.4, int(rng.integers(1 << 31)), grain_c=0.4)
    pav = Part(Box((px0, py0, -0.2), (px1, py1, PAVEMENT_Z_M)), Material(texture=tex_p))
    scene.add(SceneObject(scene.next_id(), "pavement", (pav,)))
    looks.append((Look(GroundAlbedo((0.32, 0.31, 0.29), int(rng.integers(1 << 30)),
                                    marks=marks["pavement"])),))  # fmt: skip
    # ramp: a tilted slab whose top face (local z = 0) is the drive-in
    length = float(np.hypot(RAMP_X[1] - RAMP_X[0], RAMP_RISE_M))
    tex_r = GroundTexture(13.0, 0.95, (), 0.4, int(rng.integers(1 << 31)), grain_c=0.4)
    slab = Part(Box((0.0, -RAMP_HALF_WIDTH_M, -1.5), (length, RAMP_HALF_WIDTH_M, 0.0)),
                Material(texture=tex_r), ramp_from_local())  # fmt: skip
    scene.add(SceneObject(scene.next_id(), "ramp", (slab,)))
    looks.append((Look(GroundAlbedo((0.22, 0.22, 0.21), int(rng.integers(1 << 30)),
                                    marks=marks["ramp"])),))  # fmt: skip
    # the road the ramp comes up from
    rx0, ry0, rx1, ry1 = ROAD_XY
    tex_road = GroundTexture(13.5, 0.95, (), 0.4, int(rng.integers(1 << 31)), grain_c=0.4)
    road = Part(Box((rx0, ry0, -0.2), (rx1, ry1, RAMP_RISE_M)), Material(texture=tex_road))
    scene.add(SceneObject(scene.next_id(), "road", (road,)))
    looks.append((Look(GroundAlbedo((0.08, 0.08, 0.085), int(rng.integers(1 << 30)))),))


def build_world(
    seed: int, duration_s: float, *, survey: bool = False, with_marks: bool = True
) -> ParkingWorld:
    """The lot over ``duration_s`` (actors scale with it), or the empty lot of the survey.

    ``survey``: no actors; hot-water buckets and painted marks at the surveyed points
    (≥ 6 of each per plane, spread over it).
    """
    seeds = np.random.SeedSequence(seed).spawn(4)
    rng = np.random.default_rng(seeds[0])
    shake = WindShake(np.deg2rad(WIND_SHAKE_RMS_DEG), int(rng.integers(1 << 31)))
    scene = Scene(sky=Sky(-35.0, -5.0), reflected_c=-15.0)
    looks: list[tuple[Look, ...]] = []
    points = survey_layout() if survey else []
    marks: dict[str, np.ndarray] = {p: np.zeros((0, 3)) for p in PLANES}
    if survey and with_marks:
        site_from_ramp = ramp_from_local()
        for plane in PLANES:
            pts = np.array(
                [[x, y, z] for _, k, pl, x, y, z in points if k == "mark" and pl == plane]
            )
            if plane == "ramp":  # marks are drawn in the ramp's own frame
                inv = np.linalg.inv(site_from_ramp)
                pts = pts @ inv[:3, :3].T + inv[:3, 3]
            marks[plane] = pts
    _ground_objects(scene, looks, rng, marks)
    bld = scene.add(building(scene.next_id(), (27.0, 17.0), (26.0, 6.0, 7.0), window_rows=2))
    looks.append((Look(Uniform((0.42, 0.38, 0.33))),))
    del bld
    for xy in LAMP_POSTS_XY:
        scene.add(_lamp_post(scene.next_id(), xy))
        looks.append((Look(Uniform((0.3, 0.3, 0.3))),
                      Look(Uniform((0.8, 0.8, 0.75)), Uniform((6.0, 5.0, 3.5)))))  # fmt: skip
    world = ParkingWorld(scene, looks, shake, float(duration_s))
    if survey:
        for _, kind, _, x, y, z in points:
            if kind == "bucket":
                b = bucket(scene.next_id(), (x, y), water_c=60.0)
                scene.objects.append(SceneObject(b.object_id, b.class_name, b.parts,
                                                 Stationary(x, y, 0.0, z), b.height_m))  # fmt: skip
                looks.append((Look(Uniform((0.1, 0.25, 0.6))),))
        world.survey_points = points
        return world
    _actors(scene, looks, rng, float(duration_s))
    return world


def _actors(
    scene: Scene, looks: list[tuple[Look, ...]], rng: np.random.Generator, d: float
) -> None:
    """Parked cars, arriving / leaving cars (via the ramp), people walking, getting in / out."""
    colours = list(_CAR_COLOURS)
    rng.shuffle(colours)

    def add_car(traj: OnGround, *, running: bool, active: tuple[float, float] = (-np.inf, np.inf),
                hood_c: float | None = None) -> SceneObject:  # fmt: skip
        colour = colours[(len(scene.objects)) % len(colours)]
        hood = 9.5 if not running else (38.0 if hood_c is None else hood_c)
        obj = scene.add(car(scene.next_id(), traj, engine_running=running, active_s=active,  # type: ignore[arg-type]
                            body_c=9.0 if not running else 12.0, hood_c=hood))  # fmt: skip
        looks.append(_car_looks(obj, colour, lights=running))
        return obj

    def add_person(traj: OnGround, active: tuple[float, float] = (-np.inf, np.inf)) -> None:
        scene.add(person(scene.next_id(), traj, height_m=float(rng.uniform(1.6, 1.9)),  # type: ignore[arg-type]
                         clothing_c=float(rng.uniform(26.0, 31.0)), active_s=active))  # fmt: skip
        looks.append(_person_looks(rng))

    north, south = 5.6, -5.6  # bay centre lines (cars parked nose in, facing away from the aisle)
    # parked all along (engine off): present at t = 0 → no events
    for x, y, h in ((14.25, north, np.pi / 2), (24.25, north, np.pi / 2),
                    (16.75, south, -np.pi / 2), (31.75, south, -np.pi / 2)):  # fmt: skip
        add_car(OnGround(Stationary(x, y, h)), running=False)
    # car A arrives over the ramp and parks in the north row; its driver gets out
    arrive_a = _path([(52.0, 1.5), (19.25, 1.5), (19.25, north)], 4.5, dwell_s=(0.04 * d, 0, 0))
    add_car(OnGround(arrive_a, pitch=True), running=True, hood_c=42.0)
    out_s = arrive_a.end_s + 1.0
    add_person(OnGround(_path([(20.6, 5.0), (20.6, 1.0), (24.0, -3.0), (24.0, -9.5),
                               (40.0, -9.5)], 1.3, start_s=out_s)), (out_s, np.inf))  # fmt: skip
    # car B is parked in the south row; a person walks to it from the pavement, gets in, it
    # leaves over the ramp
    leave_s = 0.5 * d
    walk_b = _path([(8.5, -9.5), (20.4, -9.5), (20.4, -5.0)], 1.4,
                   start_s=max(0.0, leave_s - 15.0))  # fmt: skip
    add_person(OnGround(walk_b), (-np.inf, min(walk_b.end_s, leave_s - 0.5)))
    depart_b = _path([(21.75, south), (21.75, -1.5), (55.0, -1.5)], 4.0,
                     dwell_s=(max(leave_s, walk_b.end_s + 1.0), 0, 0))  # fmt: skip
    add_car(OnGround(depart_b, pitch=True), running=True, hood_c=30.0)
    # car C arrives later and parks in the south row
    arrive_c = _path([(52.0, 1.5), (27.0, 1.5), (26.75, south)], 4.0, dwell_s=(0.55 * d, 0, 0))
    add_car(OnGround(arrive_c, pitch=True), running=True, hood_c=40.0)
    # people walking: across the lot between the cars, along the pavement, in from the road
    add_person(OnGround(_path([(12.0, 9.0), (12.0, 3.0), (28.6, 3.0), (28.6, -9.5)], 1.2)))
    add_person(OnGround(_path([(40.0, -10.0), (4.0, -10.0)], 1.5)))
    add_person(OnGround(_path([(46.0, -3.2), (33.0, -3.2), (23.0, 2.5), (11.5, 2.5)], 1.3,
                              start_s=0.6 * d)))  # fmt: skip
    add_person(OnGround(_path([(31.0, 6.0), (31.0, 4.5)], 0.8, dwell_s=(0.0, 0.8 * d))))


def survey_layout() -> list[tuple[str, str, str, float, float, float]]:
    """Surveyed points: per plane 7 buckets and 7 marks, spread over it (site metres)."""
    out: list[tuple[str, str, str, float, float, float]] = []
    lot_b = [(12.0, -4.0), (13.0, 3.5), (19.0, -6.5), (20.0, 6.5), (27.0, 0.0), (31.5, -6.0),
             (31.0, 6.5)]  # fmt: skip
    lot_m = [(12.0, 0.0), (16.5, -2.5), (17.0, 4.0), (23.5, -5.0), (24.0, 4.5), (30.0, -2.5),
             (32.5, 2.5)]  # fmt: skip
    pav_b = [(19.0, -9.0), (22.0, -10.4), (26.0, -8.6), (30.5, -10.3), (34.0, -8.7),
             (38.0, -10.2), (41.0, -8.8)]  # fmt: skip
    pav_m = [(20.5, -10.3), (24.0, -8.7), (28.0, -10.4), (32.0, -8.7), (36.0, -10.3),
             (39.5, -8.6), (41.3, -10.4)]  # fmt: skip
    ramp_b = [(35.0, -2.8), (35.2, 2.6), (38.0, 0.0), (40.5, -2.6), (40.6, 2.8), (43.2, -1.2),
              (43.0, 1.8)]  # fmt: skip
    ramp_m = [(34.8, 0.0), (36.6, -1.4), (36.8, 1.6), (39.2, -2.9), (39.3, 2.9), (42.0, 0.2),
              (43.4, -2.9)]  # fmt: skip
    for plane, kind, pts in (("lot", "bucket", lot_b), ("lot", "mark", lot_m),
                             ("pavement", "bucket", pav_b), ("pavement", "mark", pav_m),
                             ("ramp", "bucket", ramp_b), ("ramp", "mark", ramp_m)):  # fmt: skip
        for k, (x, y) in enumerate(pts):
            pid = f"{plane[0].upper()}{kind[0].upper()}{k + 1}"
            out.append((pid, kind, plane, x, y, float(ground_height(x, y))))
    return out


def check_lighting(lighting: str) -> str:
    if lighting not in LIGHTINGS:
        raise InvalidInputError(
            f"unknown lighting {lighting!r}: choose one of {', '.join(LIGHTINGS)} "
            "(--lighting sun | shade | night)"
        )
    return lighting
