"""The workcell's scene: a table, a ground workpiece, a tool motor, the bulb board, a chessboard.

The scene is built in the *cell* frame (x right along the table as the devices see it, y
away from them, z up, origin at the centre of the table top). Temperatures change with time,
so :func:`workcell_scene` builds the scene of one instant. The same geometry with albedo
"temperatures" (0 … 100, emissivity 1) gives the colour camera's picture
(:func:`workcell_albedo_scene`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from thermokit.boards import BoardSpec
from thermokit.sim._objects import Scene, SceneObject
from thermokit.sim._scene import Box, Cylinder, Material, Part, Plane, Rect, Sky
from thermokit.sim._targets import BoardTexture

#: The 5 × 6 heated-bulb board and the printed chessboard.
BULB_BOARD = BoardSpec("circles", 5, 6, 0.05)
CHESSBOARD = BoardSpec("chess", 7, 5, 0.03)
ROOM_C = 21.0
TABLE_C = 22.0
#: Workpiece: a steel block on the table (cell frame, metres) and its grinding spot.
WORKPIECE_LO = (-0.55, -0.20, 0.0)
WORKPIECE_HI = (-0.25, 0.00, 0.06)
WORKPIECE_C = 26.0
SPOT_PEAK_C = 110.0
SPOT_SIGMA_M = 0.012
SPOT_SPEED_MPS = 0.08
SPOT_COOL_S = 0.6
WORKPIECE_EMISSIVITY = 0.85
#: Tool motor: a cylinder standing on the table; heats from MOTOR_START_C towards MOTOR_END_C.
MOTOR_XY = (0.45, 0.05)
MOTOR_RADIUS_M = 0.06
MOTOR_HEIGHT_M = 0.16
MOTOR_START_C = 28.0
MOTOR_END_C = 65.0
MOTOR_TAU_S = 6.0
#: Bulb board leaning back on the table; its bulbs warm from BULB_START_C towards BULB_END_C.
BOARD_TILT_DEG = 15.0
BOARD_X_M = 0.0
BOARD_Y_M = 0.25
BOARD_C = 24.0
BULB_START_C = 62.0
BULB_END_C = 72.0
BULB_TAU_S = 5.0
#: Chessboard printed on paper, flat on the table.
CHESS_XY = (0.12, -0.32)


def spot_centre_cell(t_s: float) -> np.ndarray:
    """(3,) where the grinding disc touches the workpiece's top at ``t_s`` (cell frame).

    It sweeps back and forth along x over the middle 80 % of the top at SPOT_SPEED_MPS.
    """
    lo, hi = np.asarray(WORKPIECE_LO), np.asarray(WORKPIECE_HI)
    span = 0.8 * (hi[0] - lo[0])
    x0 = lo[0] + 0.1 * (hi[0] - lo[0])
    s = (SPOT_SPEED_MPS * float(t_s)) % (2 * span)
    x = x0 + (s if s <= span else 2 * span - s)
    return np.array([x, 0.5 * (lo[1] + hi[1]), hi[2]])


def motor_c(t_s: float) -> float:
    """Physical motor surface temperature at ``t_s``, °C."""
    return MOTOR_END_C + (MOTOR_START_C - MOTOR_END_C) * float(np.exp(-t_s / MOTOR_TAU_S))


def bulb_c(t_s: float) -> float:
    """Physical peak temperature of every bulb at ``t_s``, °C."""
    return BULB_END_C + (BULB_START_C - BULB_END_C) * float(np.exp(-t_s / BULB_TAU_S))


@dataclass(frozen=True)
class GrindingTexture:
    """The workpiece: base temperature, a hot spot where the disc is and its cooling trail.

    ``T = base + (peak − base) · max_k exp(−d_k² / 2σ²) · exp(−age_k / τ)`` over the spot's
    positions of the last 3 τ (every 10 ms); local = cell frame (the block is not moved).
    """

    t_s: float
    emissivity: float = WORKPIECE_EMISSIVITY

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
        base = np.full(x.shape, WORKPIECE_C, np.float32)
        top = z >= WORKPIECE_HI[2] - 1e-4
        if not top.any():
            return base, self.emissivity
        xs, ys = x[top].astype(np.float64), y[top].astype(np.float64)
        best = np.zeros(xs.shape)
        for age in np.arange(0.0, 3 * SPOT_COOL_S, 0.01):
            if self.t_s - age < 0:
                break
            c = spot_centre_cell(self.t_s - age)
            d2 = (xs - c[0]) ** 2 + (ys - c[1]) ** 2
            best = np.maximum(best, np.exp(-d2 / (2 * SPOT_SIGMA_M**2) - age / SPOT_COOL_S))
        base[top] = (WORKPIECE_C + (SPOT_PEAK_C - WORKPIECE_C) * best).astype(np.float32)
        return base, self.emissivity


def board_pose_cell() -> np.ndarray:
    """(4, 4) ``cell_from_board`` of the bulb board (x along its rows, y down it, z into it)."""
    a = np.deg2rad(BOARD_TILT_DEG)
    rot = np.array([[1.0, 0, 0], [0, -np.sin(a), np.cos(a)], [0, -np.cos(a), -np.sin(a)]])
    o = BULB_BOARD.outline_m
    centre_x = 0.5 * (o[0, 0] + o[1, 0])
    bottom = o[2, 1]  # board y of the bottom edge, standing on the table
    pose = np.eye(4)
    pose[:3, :3] = rot
    foot = np.array([BOARD_X_M, BOARD_Y_M, 0.002])
    pose[:3, 3] = foot - rot @ np.array([centre_x, bottom, 0.0])
    return pose


def chess_pose_cell() -> np.ndarray:
    """(4, 4) ``cell_from_board`` of the printed chessboard lying on the table."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    c = CHESSBOARD.center_m
    pose[:3, 3] = np.array([CHESS_XY[0], CHESS_XY[1], 0.001]) - pose[:3, :3] @ c
    return pose


def bulb_points_cell() -> np.ndarray:
    """(30, 3) bulb centres in the cell frame (OpenCV's circle-grid order)."""
    pose = board_pose_cell()
    return BULB_BOARD.object_points() @ pose[:3, :3].T + pose[:3, 3]


def chess_corners_cell() -> np.ndarray:
    """(N, 3) inner corners of the chessboard in the cell frame (OpenCV's order)."""
    pose = chess_pose_cell()
    return CHESSBOARD.object_points() @ pose[:3, :3].T + pose[:3, 3]


def _translation(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def _objects(mats: dict[str, Material], bulb_tex: BoardTexture, chess_tex: BoardTexture) -> Scene:
    scene = Scene(sky=Sky(zenith_c=ROOM_C, horizon_c=ROOM_C), reflected_c=ROOM_C)
    scene.add(SceneObject(1, "floor", (Part(Plane(), mats["floor"], _translation(0, 0, -0.75)),)))
    scene.add(
        SceneObject(2, "wall", (Part(Box((-4.0, 1.4, -0.75), (4.0, 1.5, 2.5)), mats["wall"]),))
    )
    table = (Part(Box((-0.8, -0.5, -0.04), (0.8, 0.5, 0.0)), mats["table"]),
             Part(Box((-0.75, -0.45, -0.75), (-0.7, -0.4, -0.04)), mats["table"]),
             Part(Box((0.7, -0.45, -0.75), (0.75, -0.4, -0.04)), mats["table"]))  # fmt: skip
    scene.add(SceneObject(3, "table", table))
    scene.add(
        SceneObject(4, "workpiece", (Part(Box(WORKPIECE_LO, WORKPIECE_HI), mats["workpiece"]),))
    )
    motor = Part(Cylinder(MOTOR_RADIUS_M, 0.0, MOTOR_HEIGHT_M), mats["motor"],
                 _translation(MOTOR_XY[0], MOTOR_XY[1], 0.0))  # fmt: skip
    scene.add(SceneObject(5, "motor", (motor,)))
    o = BULB_BOARD.outline_m
    part = Part(Rect(o[0, 0], o[0, 1], o[2, 0], o[2, 1]), Material(texture=bulb_tex))
    scene.add(SceneObject(6, "bulb_board", (part,), fixed_pose=board_pose_cell()))
    oc = CHESSBOARD.outline_m
    chess = Part(Rect(oc[0, 0], oc[0, 1], oc[2, 0], oc[2, 1]), Material(texture=chess_tex))
    scene.add(SceneObject(7, "chessboard", (chess,), fixed_pose=chess_pose_cell()))
    return scene


def workcell_scene(t_s: float) -> Scene:
    """The thermal scene at ``t_s`` (cell frame)."""
    mats = {
        "floor": Material(20.0, 0.95),
        "wall": Material(ROOM_C, 0.95),
        "table": Material(TABLE_C, 0.95),
        "workpiece": Material(texture=GrindingTexture(float(t_s))),
        "motor": Material(motor_c(t_s), 0.95),
    }
    bulb_tex = BoardTexture(BULB_BOARD, BOARD_C, bulb_c(t_s))
    chess_tex = BoardTexture(CHESSBOARD, TABLE_C, TABLE_C + 0.3)  # printed: ink barely warmer
    return _objects(mats, bulb_tex, chess_tex)


#: Per object id: the colour camera's RGB tint (× albedo / 100).
TINTS = {1: (0.6, 0.6, 0.65), 2: (0.95, 0.93, 0.88), 3: (0.75, 0.55, 0.35), 4: (0.7, 0.72, 0.75),
         5: (0.25, 0.35, 0.6), 6: (0.85, 0.7, 0.5), 7: (1.0, 1.0, 1.0)}  # fmt: skip


def workcell_albedo_scene() -> Scene:
    """The same geometry with albedo in % as "temperature" (emissivity 1): the colour picture."""
    mats = {
        "floor": Material(40.0, 1.0),
        "wall": Material(85.0, 1.0),
        "table": Material(70.0, 1.0),
        "workpiece": Material(65.0, 1.0),
        "motor": Material(60.0, 1.0),
    }
    bulb_tex = BoardTexture(BULB_BOARD, 60.0, 98.0, 1.0, 1.0)
    chess_tex = BoardTexture(CHESSBOARD, 92.0, 4.0, 1.0, 1.0)  # white paper, black squares
    return _objects(mats, bulb_tex, chess_tex)
