"""The ``room`` scene: two heated rooms for 3D thermal mapping, thermal and visible band.

Site frame (the scene's own frame, metres): x east, y north, z up, floor at z = 0.
Room A (x 0 … 4.5, y 0 … 3.6) and room B (x 4.62 … 8.4) share a 12 cm wall with a door
opening; both are 2.6 m high. Room A has a cold window in its outer north wall with a
radiator under it, the flow / return pipes along the wall and a hot riser pipe in the
north-west corner, a desk with a monitor and a PC, a cabinet; room B has a radiator on its
east wall, a shelf, a sofa and boxes. Outer walls are cooler and have thermal bridges at the
window corners and along the ceiling / floor edges; warm air rises above the radiators.

Every part carries a thermal :class:`~thermokit.sim.Material` (true surface temperature
and emissivity, textures for gradients) and a visible-band :class:`Look` (procedural
paint, wood, tiles, posters), plus how finely the ground-truth mesh samples it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from thermokit.sim._motion import Stationary
from thermokit.sim._objects import Scene, SceneObject
from thermokit.sim._scene import Box, Cylinder, Material, Part, Rect, Shape, Sky, Sphere
from thermokit.sim._visible import (
    Decals,
    Lighting,
    Look,
    Tiled,
    Uniform,
    paint_texture,
    poster_image,
    screen_image,
    tile_texture,
    value_noise,
    wood_texture,
)

ROOM_HEIGHT_M = 2.6
ROOM_A_X = (0.0, 4.5)
ROOM_B_X = (4.62, 8.4)
ROOM_Y = (0.0, 3.6)
DOOR_Y = (1.3, 2.2)
DOOR_HEIGHT_M = 2.05
WINDOW_X = (1.2, 2.6)
WINDOW_Z = (0.9, 2.2)
WINDOW_REVEAL_M = 0.1
AIR_C = 21.0
#: Reflected apparent temperature indoors (the room's walls): what ε < 1 surfaces mirror.
REFLECTED_C = 20.5


# ----------------------------------------------------------------------------- thermal
@dataclass(frozen=True)
class WallThermal:
    """Wall / floor / ceiling temperature over its local (x, y) plane.

    ``spots``: Gaussian spots ``(x, y, σx, σy, ΔT)`` (thermal bridges at window corners,
    warm patches next to a pipe); ``edges``: exponential ramps ``(axis, coordinate, decay_m,
    ΔT)`` towards a line (axis 0: x = coordinate, 1: y = coordinate: wall–ceiling / wall–
    floor edges, outer corners); ``plumes``: warm air above a radiator ``(x0, x1, y0, y1,
    ΔT)`` — full ΔT at the bottom ``y0`` fading to 0 at ``y1``, smooth across x.
    """

    base_c: float
    emissivity: float = 0.93
    spots: tuple[tuple[float, float, float, float, float], ...] = ()
    edges: tuple[tuple[int, float, float, float], ...] = ()
    plumes: tuple[tuple[float, float, float, float, float], ...] = ()

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
        t = np.full(x.shape, self.base_c, np.float32)
        for sx, sy, gx, gy, dt in self.spots:
            t += np.float32(dt) * np.exp(-0.5 * (((x - sx) / gx) ** 2 + ((y - sy) / gy) ** 2))
        for axis, coord, decay, dt in self.edges:
            d = np.abs((x if axis == 0 else y) - np.float32(coord))
            t += np.float32(dt) * np.exp(-d / np.float32(decay))
        for x0, x1, y0, y1, dt in self.plumes:
            across = 0.5 * (np.tanh((x - x0) / 0.08) - np.tanh((x - x1) / 0.08))
            along = np.clip((y1 - y) / (y1 - y0), 0.0, 1.0) * (y >= y0 - 0.02)
            t += np.float32(dt) * (across * along**1.5).astype(np.float32)
        return t, self.emissivity


@dataclass(frozen=True)
class RadiatorThermal:
    """A panel radiator: hottest at the top on the inlet side, cooler towards the bottom.

    Local box coordinates: x along the radiator (inlet at ``inlet_x``), z up from ``z0`` to
    ``z1``.
    """

    top_c: float
    bottom_c: float
    z0: float
    z1: float
    inlet_x: float
    length_m: float
    side_drop_c: float = 4.0
    emissivity: float = 0.95

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
        f = np.clip((z - self.z0) / (self.z1 - self.z0), 0.0, 1.0)
        side = np.clip(np.abs(x - self.inlet_x) / self.length_m, 0.0, 1.0)
        t = self.bottom_c + (self.top_c - self.bottom_c) * f - self.side_drop_c * side * f
        return t.astype(np.float32), self.emissivity


@dataclass(frozen=True)
class PipeThermal:
    """A pipe cooling linearly along its local z axis from ``start_c`` (z0) to ``end_c`` (z1)."""

    start_c: float
    end_c: float
    z0: float
    z1: float
    emissivity: float = 0.9

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
        f = np.clip((z - self.z0) / (self.z1 - self.z0), 0.0, 1.0)
        return (self.start_c + (self.end_c - self.start_c) * f).astype(np.float32), self.emissivity


@dataclass(frozen=True)
class ZoneThermal:
    """Uniform base with box zones in the local frame (a monitor's vents, a PC's fan)."""

    base_c: float
    zones: tuple[tuple[tuple[float, float, float], tuple[float, float, float], float], ...]
    emissivity: float = 0.92

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
        t = np.full(x.shape, self.base_c, np.float32)
        for lo, hi, temp_c in self.zones:
            inside = (
                (x >= lo[0])
                & (x <= hi[0])
                & (y >= lo[1])
                & (y <= hi[1])
                & (z >= lo[2])
                & (z <= hi[2])
            )
            t[inside] = temp_c
        return t, self.emissivity


@dataclass(frozen=True)
class GlassThermal:
    """Window glass: colder at the bottom (cold air falls), warmer at the top."""

    bottom_c: float
    top_c: float
    height_m: float
    emissivity: float = 0.9

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
        f = np.clip(y / self.height_m, 0.0, 1.0)
        return (self.bottom_c + (self.top_c - self.bottom_c) * f).astype(
            np.float32
        ), self.emissivity


# ----------------------------------------------------------------------------- scene
@dataclass(frozen=True)
class MeshSpec:
    """How the ground-truth mesh samples a part: edge length, faces left out (hidden)."""

    resolution_m: float = 0.03
    skip_faces: tuple[str, ...] = ()  # Box faces "-x" "+x" "-y" "+y" "-z" "+z"; "caps"
    static: bool = True  # False: a moving object, not part of the static scene mesh


@dataclass(eq=False)
class RoomScene:
    """The scene with, per posed part (scene order), its visible look and mesh sampling."""

    scene: Scene
    looks: list[Look]
    meshing: list[MeshSpec]
    lighting: Lighting
    lighting_dark: Lighting
    class_names: dict[int, str] = field(default_factory=dict)


class _Builder:
    def __init__(self) -> None:
        self.scene = Scene(sky=Sky(zenith_c=-5.0, horizon_c=0.0), reflected_c=REFLECTED_C)
        self.looks: list[Look] = []
        self.meshing: list[MeshSpec] = []
        self._parts: list[Part] = []
        self._names: dict[int, str] = {}

    def part(
        self,
        shape: Shape,
        material: Material,
        look: Look,
        pose: np.ndarray | None = None,
        mesh: MeshSpec | None = None,
    ) -> None:
        self._parts.append(Part(shape, material, np.eye(4) if pose is None else pose))
        self.looks.append(look)
        self.meshing.append(mesh or MeshSpec())

    def finish(self, class_name: str) -> None:
        oid = self.scene.next_id()
        self.scene.add(SceneObject(oid, class_name, tuple(self._parts), Stationary(0.0, 0.0)))
        self._names[oid] = class_name
        self._parts = []


def _frame(
    origin: tuple[float, float, float], u: tuple[float, float, float], v: tuple[float, float, float]
) -> np.ndarray:
    """``site_from_local`` with local x along ``u``, y along ``v``, z = u × v."""
    ux, vy = np.asarray(u, float), np.asarray(v, float)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2] = ux, vy, np.cross(ux, vy)
    out[:3, 3] = origin
    return out


def _translate(x: float, y: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def _wall_cells(
    width: float, height: float, holes: list[tuple[float, float, float, float]]
) -> list[Rect]:
    """Rectangles covering ``[0, width] × [0, height]`` minus the ``holes`` (x0, y0, x1, y1)."""
    xs = sorted({0.0, width, *(h[0] for h in holes), *(h[2] for h in holes)})
    ys = sorted({0.0, height, *(h[1] for h in holes), *(h[3] for h in holes)})
    out = []
    for y0, y1 in itertools.pairwise(ys):
        run: list[float] | None = None
        for x0, x1 in itertools.pairwise(xs):
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            hole = any(h[0] < cx < h[2] and h[1] < cy < h[3] for h in holes)
            if not hole:
                run = [run[0], x1] if run is not None else [x0, x1]
            elif run is not None:
                out.append(Rect(run[0], y0, run[1], y1))
                run = None
        if run is not None:
            out.append(Rect(run[0], y0, run[1], y1))
    return out


def build_room_scene(seed: int, *, dark: bool = False) -> RoomScene:
    """The two rooms (see the module docstring); ``dark``: the lamps are off (and cold).

    ``seed`` draws the posters, textures and screen contents; the geometry and the
    temperatures are fixed.
    """
    rng = np.random.default_rng([seed, 21])
    b = _Builder()
    h = ROOM_HEIGHT_M
    ax0, ax1 = ROOM_A_X
    bx0, bx1 = ROOM_B_X
    y0, y1 = ROOM_Y

    def poster_decals(
        width: float,
        count: int,
        height_band: tuple[float, float] = (0.9, 2.1),
        avoid: tuple[tuple[float, float], ...] = (),
    ) -> tuple:
        """Posters and framed pictures: at least ``count``, about one per 0.8 m of wall."""
        out = []
        n = max(count, int(width / 0.8))
        slots = np.linspace(0.35, width - 0.35, n + 2)[1:-1]
        for s in slots:
            pw, ph = rng.uniform(0.3, 0.75), rng.uniform(0.35, 0.9)
            x0 = float(np.clip(s - pw / 2 + rng.uniform(-0.1, 0.1), 0.1, width - pw - 0.1))
            if any(a - pw < x0 < bb for a, bb in avoid):
                continue
            yb = float(rng.uniform(height_band[0], height_band[1] - ph))
            img = poster_image(rng, (int(pw * 300), int(ph * 300)))
            out.append((x0, yb, x0 + pw, yb + ph, img))
        return tuple(out)

    white = paint_texture(rng, (0.78, 0.76, 0.72))
    green = paint_texture(rng, (0.45, 0.58, 0.48))
    ceiling = paint_texture(rng, (0.85, 0.85, 0.85))
    oak = wood_texture(rng, (0.55, 0.38, 0.22))
    birch = wood_texture(rng, (0.72, 0.6, 0.42))
    dark_wood = wood_texture(rng, (0.3, 0.2, 0.13))
    tiles = tile_texture(rng, (0.6, 0.62, 0.64))
    px = 0.004  # metres per texel of the paint / wood / tile images

    def wall(
        origin: tuple[float, float, float],
        u: tuple[float, float, float],
        width: float,
        thermal: WallThermal,
        paint: np.ndarray,
        holes: list | None = None,
        decals: tuple = (),
        height: float = h,
        v: tuple[float, float, float] = (0.0, 0.0, 1.0),
    ) -> None:
        pose = _frame(origin, u, v)
        look = Look(Decals(Tiled(paint, px, (float(origin[0]), float(origin[1]))), decals))
        for cell in _wall_cells(width, height, holes or []):
            b.part(cell, Material(texture=thermal), look, pose, MeshSpec(0.025))

    # ---- room A: north (outer) wall with the window, seen from inside (normal −y)
    win = (WINDOW_X[0] - ax0, WINDOW_Z[0], WINDOW_X[1] - ax0, WINDOW_Z[1])
    north_a = WallThermal(
        18.5,
        spots=(
            *tuple(
                (cx, cy, 0.12, 0.12, -3.5) for cx in (win[0], win[2]) for cy in (win[1], win[3])
            ),
            (0.06, 1.3, 0.07, 2.0, 1.8),
        ),  # warm strip next to the riser pipe
        edges=((1, h, 0.25, -2.0), (1, 0.0, 0.2, -1.2), (0, 0.0, 0.3, -1.0)),
        plumes=((win[0] + 0.1, win[2] - 0.1, 0.75, 1.9, 6.0),),
    )
    wall(
        (ax0, y1, 0.0),
        (1.0, 0.0, 0.0),
        ax1 - ax0,
        north_a,
        white,
        [win],
        poster_decals(ax1 - ax0, 2, avoid=((win[0] - 0.2, win[2] + 0.2),)),
    )
    # west (outer) wall of A: seen from inside (normal +x); local x runs north → south
    west_a = WallThermal(19.0, edges=((1, h, 0.25, -1.5), (0, 0.0, 0.3, -1.8)))
    wall((ax0, y1, 0.0), (0.0, -1.0, 0.0), y1 - y0, west_a, green, None, poster_decals(y1 - y0, 3))
    # south (inner) wall of A
    wall(
        (ax1, y0, 0.0),
        (-1.0, 0.0, 0.0),
        ax1 - ax0,
        WallThermal(21.0),
        white,
        None,
        poster_decals(ax1 - ax0, 3),
    )
    # the shared wall, A side (x = 4.5, normal −x), with the door
    wall(
        (ax1, y0, 0.0),
        (0.0, 1.0, 0.0),
        y1 - y0,
        WallThermal(21.2),
        white,
        [(DOOR_Y[0], 0.0, DOOR_Y[1], DOOR_HEIGHT_M)],
        poster_decals(y1 - y0, 1, avoid=((DOOR_Y[0] - 0.2, DOOR_Y[1] + 0.2),)),
    )
    # ---- room B walls
    wall(
        (bx0, y1, 0.0),
        (1.0, 0.0, 0.0),
        bx1 - bx0,
        WallThermal(
            18.8,
            edges=((1, h, 0.25, -1.8), (0, bx1 - bx0, 0.3, -2.0)),
            spots=((bx1 - bx0 - 0.05, h - 0.05, 0.3, 0.3, -2.5),),
        ),
        green,
        None,
        poster_decals(bx1 - bx0, 2),
    )
    rad_b_y = (1.2, 2.4)
    wall(
        (bx1, y1, 0.0),
        (0.0, -1.0, 0.0),
        y1 - y0,
        WallThermal(
            18.6,
            edges=((1, h, 0.25, -1.6), (0, 0.0, 0.3, -2.0)),
            plumes=((y1 - rad_b_y[1] + 0.1, y1 - rad_b_y[0] - 0.1, 0.7, 1.8, 5.0),),
        ),
        white,
        None,
        poster_decals(y1 - y0, 1, avoid=((0.9, 2.6),)),
    )
    wall(
        (bx1, y0, 0.0),
        (-1.0, 0.0, 0.0),
        bx1 - bx0,
        WallThermal(21.0),
        white,
        None,
        poster_decals(bx1 - bx0, 2),
    )
    wall(
        (bx0, y1, 0.0),
        (0.0, -1.0, 0.0),
        y1 - y0,
        WallThermal(21.3),
        green,
        [(y1 - DOOR_Y[1], 0.0, y1 - DOOR_Y[0], DOOR_HEIGHT_M)],
        poster_decals(y1 - y0, 1, avoid=((y1 - DOOR_Y[1] - 0.2, y1 - DOOR_Y[0] + 0.2),)),
    )
    # door reveal (jambs and lintel inside the 12 cm wall)
    t_wall = bx0 - ax1
    for yy in DOOR_Y:
        wall(
            (ax1, yy, 0.0), (1.0, 0.0, 0.0), t_wall, WallThermal(21.1), white, height=DOOR_HEIGHT_M
        )
    wall(
        (ax1, DOOR_Y[0], DOOR_HEIGHT_M),
        (1.0, 0.0, 0.0),
        t_wall,
        WallThermal(21.3),
        white,
        height=DOOR_Y[1] - DOOR_Y[0],
        v=(0.0, 1.0, 0.0),
    )
    b.finish("wall")
    # ---- floors and ceilings (floor local x east, y north; ceiling seen from below)
    for (x0, x1), floor_tex, cold in (((ax0, ax1), oak, True), ((bx0, bx1), tiles, False)):
        pose = _frame((x0, y0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        th = WallThermal(
            19.5 if cold else 20.0,
            edges=((1, y1 - y0, 0.3, -1.5),) if cold else ((0, x1 - x0, 0.3, -1.2),),
        )
        b.part(
            Rect(0.0, 0.0, x1 - x0, y1 - y0),
            Material(texture=th),
            Look(Tiled(floor_tex, px, (x0, 0.0))),
            pose,
            MeshSpec(0.03),
        )
    b.part(
        Rect(0.0, DOOR_Y[0], t_wall, DOOR_Y[1]),
        Material(20.0, 0.93),
        Look(Tiled(oak, px)),
        _frame((ax1, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
        MeshSpec(0.03),
    )
    b.finish("floor")
    for x0, x1 in ((ax0, ax1), (bx0, bx1)):
        pose = _frame((x0, y0, h), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        th = WallThermal(22.5, edges=((1, y1 - y0, 0.3, -2.0),))
        b.part(
            Rect(0.0, 0.0, x1 - x0, y1 - y0),
            Material(texture=th),
            Look(Tiled(ceiling, px)),
            pose,
            MeshSpec(0.04),
        )
    b.finish("ceiling")
    # ---- window (room A north wall): glass set back in a reveal
    gw, gh = WINDOW_X[1] - WINDOW_X[0], WINDOW_Z[1] - WINDOW_Z[0]
    daylight = Uniform((1.6, 1.7, 1.9))
    b.part(
        Rect(0.0, 0.0, gw, gh),
        Material(texture=GlassThermal(9.0, 13.0, gh)),
        Look(Uniform((0.05, 0.05, 0.06)), emission=daylight, depth_dropout=0.35),
        _frame((WINDOW_X[0], y1 + WINDOW_REVEAL_M, WINDOW_Z[0]), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
        MeshSpec(0.02),
    )
    reveal = WallThermal(16.0, emissivity=0.93)
    frame_look = Look(Uniform((0.85, 0.85, 0.85)))
    for zz in WINDOW_Z:  # sill and head: local x east, y north
        b.part(
            Rect(0.0, 0.0, gw, WINDOW_REVEAL_M),
            Material(texture=reveal),
            frame_look,
            _frame((WINDOW_X[0], y1, zz), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
            MeshSpec(0.02),
        )
    for xx in WINDOW_X:  # jambs: local x north, y up
        b.part(
            Rect(0.0, 0.0, WINDOW_REVEAL_M, gh),
            Material(texture=reveal),
            frame_look,
            _frame((xx, y1, WINDOW_Z[0]), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            MeshSpec(0.02),
        )
    b.finish("window")
    # ---- radiators (local box frame: x along the radiator, z up)
    radiator_look = Look(Tiled(_fins(), 0.005))
    rad_a = (1.3, 2.5)
    b.part(
        Box((0.0, -0.08, 0.15), (rad_a[1] - rad_a[0], 0.0, 0.75)),
        Material(texture=RadiatorThermal(58.0, 40.0, 0.15, 0.75, 0.0, rad_a[1] - rad_a[0])),
        radiator_look,
        _translate(rad_a[0], y1 - 0.03, 0.0),
        MeshSpec(0.02, ("+y",)),
    )
    b.finish("radiator")
    b.part(
        Box((0.0, -0.08, 0.15), (rad_b_y[1] - rad_b_y[0], 0.0, 0.7)),
        Material(
            texture=RadiatorThermal(
                52.0, 36.0, 0.15, 0.7, rad_b_y[1] - rad_b_y[0], rad_b_y[1] - rad_b_y[0]
            )
        ),
        radiator_look,
        _frame((bx1 - 0.03, rad_b_y[1], 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0)),
        MeshSpec(0.02, ("+y",)),
    )
    b.finish("radiator")
    # ---- pipes (cylinders about their local z)
    pipe_look = Look(Uniform((0.8, 0.8, 0.78)))
    r_pipe = 0.011
    # hot riser in the NW corner of room A, floor to ceiling
    b.part(
        Cylinder(r_pipe * 1.4, 0.0, h),
        Material(texture=PipeThermal(62.0, 58.0, 0.0, h)),
        pipe_look,
        _translate(0.06, y1 - 0.06, 0.0),
        MeshSpec(0.015, ("caps",)),
    )
    # flow and return along the north wall at 8 and 4 cm above the floor, riser → radiator
    along_x = _frame((0, 0, 0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))  # local z → site +x
    for z_pipe, x_end, (t0, t1) in (
        (0.1, rad_a[0] + 0.05, (60.0, 57.0)),
        (0.05, rad_a[1] - 0.05, (42.0, 40.5)),
    ):
        length = x_end - 0.06
        b.part(
            Cylinder(r_pipe, 0.0, length),
            Material(texture=PipeThermal(t0, t1, 0.0, length)),
            pipe_look,
            _translate(0.06, y1 - 0.05, z_pipe) @ along_x,
            MeshSpec(0.015, ("caps",)),
        )
        b.part(
            Cylinder(r_pipe, z_pipe, 0.15),
            Material(t1, 0.9),
            pipe_look,
            _translate(x_end, y1 - 0.05, 0.0),
            MeshSpec(0.015, ("caps",)),
        )
    b.finish("pipe")
    # ---- furniture, room A: desk (top + two side panels), monitor, PC, cabinet, boxes
    wood_look = Look(Tiled(oak, px))
    birch_look = Look(Tiled(birch, px))
    dark_look = Look(Tiled(dark_wood, px))
    desk_x = (2.7, 4.2)
    b.part(
        Box((desk_x[0], 0.0, 0.72), (desk_x[1], 0.75, 0.75)),
        Material(21.0, 0.9),
        birch_look,
        mesh=MeshSpec(0.03),
    )
    for xx in (desk_x[0], desk_x[1] - 0.03):
        b.part(
            Box((xx, 0.02, 0.0), (xx + 0.03, 0.72, 0.72)),
            Material(20.8, 0.9),
            birch_look,
            mesh=MeshSpec(0.03, ("-z",)),
        )
    b.finish("desk")
    mon_x = 3.2
    monitor = ZoneThermal(31.0, (((0.0, -0.04, 0.2), (0.6, -0.03, 0.38), 42.0),))  # back vents
    plastic = Look(Uniform((0.03, 0.03, 0.035)), depth_dropout=0.05)
    b.part(
        Box((0.0, -0.04, 0.0), (0.6, 0.04, 0.38)),
        Material(texture=monitor),
        plastic,
        _translate(mon_x, 0.25, 0.95),
        MeshSpec(0.02),
    )
    b.part(
        Rect(0.02, 0.02, 0.58, 0.36),
        Material(34.0, 0.9),
        Look(
            Uniform((0.02, 0.02, 0.02)),
            emission=Decals(Uniform((0, 0, 0)), ((0.02, 0.02, 0.58, 0.36, screen_image(rng)),)),
            emits_when_dark=True,
        ),
        _frame((mon_x, 0.25 + 0.0405, 0.95), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
        MeshSpec(0.02),
    )
    b.part(
        Box((0.25, -0.03, 0.75), (0.35, 0.03, 0.95)),
        Material(27.0, 0.92),
        plastic,
        _translate(mon_x, 0.25, 0.0),
        MeshSpec(0.02, ("-z",)),
    )
    b.finish("monitor")
    pc = ZoneThermal(28.0, (((0.0, 0.0, 0.25), (0.2, 0.02, 0.42), 37.0),))
    b.part(
        Box((0.0, 0.0, 0.0), (0.2, 0.45, 0.45)),
        Material(texture=pc),
        Look(Uniform((0.08, 0.08, 0.1))),
        _translate(3.9, 0.1, 0.0),
        MeshSpec(0.02, ("-z",)),
    )
    b.finish("computer")
    b.part(
        Box((0.0, 0.8, 0.0), (0.5, 2.0, 1.9)),
        Material(20.5, 0.9),
        dark_look,
        mesh=MeshSpec(0.03, ("-z", "-x")),
    )
    b.finish("cabinet")
    for k, (bx, by, sz) in enumerate(((0.8, 0.4, 0.4), (1.25, 0.35, 0.3), (0.9, 0.45, 0.25))):
        z0 = 0.0 if k < 2 else 0.4
        b.part(
            Box((bx - sz / 2, by - sz / 2, z0), (bx + sz / 2, by + sz / 2, z0 + sz)),
            Material(20.0 + 0.3 * k, 0.92),
            Look(Tiled(_cardboard(rng), 0.003)),
            mesh=MeshSpec(0.03, ("-z",)),
        )
    b.finish("box")
    # ---- furniture, room B: shelf, sofa, boxes
    b.part(
        Box((5.2, y1 - 0.35, 0.0), (6.6, y1, 1.8)),
        Material(20.4, 0.9),
        wood_look,
        mesh=MeshSpec(0.03, ("-z", "+y")),
    )
    b.finish("shelf")
    fabric = Look(Tiled(_fabric(rng), 0.003))
    b.part(
        Box((5.6, 0.0, 0.0), (7.6, 0.85, 0.42)),
        Material(21.5, 0.95),
        fabric,
        mesh=MeshSpec(0.03, ("-z", "-y")),
    )
    b.part(
        Box((5.6, 0.0, 0.42), (7.6, 0.2, 0.85)),
        Material(21.5, 0.95),
        fabric,
        mesh=MeshSpec(0.03, ("-y",)),
    )
    b.finish("sofa")
    for bx, by, sz in ((7.6, 3.0, 0.45), (5.3, 1.6, 0.35)):
        b.part(
            Box((bx - sz / 2, by - sz / 2, 0.0), (bx + sz / 2, by + sz / 2, sz)),
            Material(20.2, 0.92),
            Look(Tiled(_cardboard(rng), 0.003)),
            mesh=MeshSpec(0.03, ("-z",)),
        )
    b.finish("box")
    # ---- ceiling lamps (warm when lit)
    lamps = ((2.25, 1.8), (6.5, 1.8))
    for lx, ly in lamps:
        b.part(
            Cylinder(0.18, h - 0.08, h),
            Material(AIR_C if dark else 28.0, 0.9),
            Look(Uniform((0.9, 0.9, 0.85)), emission=Uniform((3.0, 2.8, 2.4))),
            _translate(lx, ly, 0.0),
            MeshSpec(0.03, ("+z",)),
        )
    b.finish("lamp")
    lit = Lighting(
        ambient=(0.22, 0.22, 0.21),
        lights=tuple(((lx, ly, h - 0.15), (1.6, 1.5, 1.35)) for lx, ly in lamps),
    )
    night = Lighting(ambient=(0.0003, 0.0003, 0.0004), lights=(), emission_on=True, dark=True)
    return RoomScene(b.scene, b.looks, b.meshing, lit, night, b._names)


def ball_part() -> tuple[Sphere, Material, Look]:
    """The heated lamp ball of the time-calibration variant: hot (80 °C) and bright."""
    return (
        Sphere(0.06),
        Material(80.0, 0.95),
        Look(Uniform((0.9, 0.9, 0.9)), emission=Uniform((6.0, 5.5, 4.5)), emits_when_dark=True),
    )


def _fins() -> np.ndarray:
    """Radiator paint with vertical fin grooves every 5 cm (10 texels of 5 mm)."""
    img = np.full((10, 10, 3), 0.88, np.float32)
    img[:, 0] = 0.55
    img[:, 1] = 0.7
    return img


def _cardboard(rng: np.random.Generator) -> np.ndarray:
    tone = 1.0 + 0.08 * value_noise(rng, (128, 128), 10) + 0.04 * value_noise(rng, (128, 128), 1.5)
    img = np.asarray((0.55, 0.42, 0.27), np.float32)[None, None, :] * tone[..., None]
    img[60:66] *= 0.6  # tape
    return img.astype(np.float32)


def _fabric(rng: np.random.Generator) -> np.ndarray:
    weave = (np.indices((96, 96)).sum(0) % 4 < 2).astype(np.float32)
    tone = 1.0 + 0.1 * weave + 0.1 * value_noise(rng, (96, 96), 12)
    return (np.asarray((0.2, 0.28, 0.45), np.float32)[None, None, :] * tone[..., None]).astype(
        np.float32
    )
