"""Calibration targets as scene objects, each with its ground-truth points.

- boards (:class:`thermokit.boards.BoardSpec`): ``acircles`` — circles cut out of a cool
  board in front of a warm LCD (warm holes, cool board); ``mask`` — square holes in front of
  a warm backdrop; ``circles`` — heated light bulbs on a wooden board; ``chess`` — a heated
  checkerboard (the dark, absorbing squares are warm); ``charuco`` — a heated ChArUco board
  printed as OpenCV draws it (the black squares and marker cells are warm; swap the
  temperatures for a board whose ink is cooler, e.g. a cooled board or a reflective print);
- the hood marker: a warm steel square with an ArUco pattern, the pattern's white cells
  painted (ε ≈ 0.95, shows the steel's temperature) and its black cells bare steel
  (ε ≈ 0.2, reflects the cold sky), inside a painted quiet zone of one cell;
- hot-water buckets on measured ground points.

A target's points (``points_local``, target frame) are what a detector should find: board
object points in OpenCV's order, the marker's 4 outer corners in ArUco order (top-left,
top-right, bottom-right, bottom-left as seen on the printed pattern), a bucket's ground
point and the centre of its water surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.boards import BoardSpec, aruco_dictionary
from thermokit.sim._motion import KeyframePoses
from thermokit.sim._objects import SceneObject, bucket
from thermokit.sim._scene import Material, Part, Rect


@dataclass(frozen=True)
class Target:
    """A scene object whose points are ground truth.

    Attributes
    ----------
    name : e.g. ``board``, ``hood_marker``, ``bucket0``
    obj : the scene object (its frame is the target frame)
    points_local : (N, 3) float64, metres, target frame
    """

    name: str
    obj: SceneObject
    points_local: np.ndarray

    def points_world(self, t_s: float) -> np.ndarray:
        """(N, 3) float64 world points at ``t_s``."""
        pose = self.obj.world_from_object(t_s)
        return self.points_local @ pose[:3, :3].T + pose[:3, 3]


@lru_cache(maxsize=16)
def _charuco_cells(spec: BoardSpec) -> tuple[np.ndarray, np.ndarray]:
    """Marker id of every square ((rows, cols) int, −1 on black squares) and the markers' bits.

    Bits: (M, n + 2, n + 2) bool, True = white cell (the black border included).
    """
    dictionary = aruco_dictionary(str(spec.dictionary))
    n = int(dictionary.markerSize) + 2
    squares = spec.marker_squares()
    table = np.full((spec.rows, spec.cols), -1, dtype=np.int64)
    table[squares[:, 0], squares[:, 1]] = np.arange(len(squares))
    bits = np.stack(
        [cv2.aruco.generateImageMarker(dictionary, k, n) > 127 for k in range(len(squares))]
    )
    return table, bits


def _charuco_ink(spec: BoardSpec, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(…) bool: the point is black on the printed ChArUco board (board frame, metres)."""
    p, m = spec.pitch_m, float(spec.marker_m or 0.0)
    table, bits = _charuco_cells(spec)
    sc = np.floor(x / p).astype(np.int64) + 1
    sr = np.floor(y / p).astype(np.int64) + 1
    inside = (sc >= 0) & (sc < spec.cols) & (sr >= 0) & (sr < spec.rows)
    black = inside & ((sr + sc) % 2 == 0)
    ids = np.where(inside, table[np.clip(sr, 0, spec.rows - 1), np.clip(sc, 0, spec.cols - 1)], -1)
    lx = x - (sc - 1) * p - (p - m) / 2
    ly = y - (sr - 1) * p - (p - m) / 2
    n = bits.shape[1]
    cj = np.floor(lx / m * n).astype(np.int64)
    ci = np.floor(ly / m * n).astype(np.int64)
    marker = (ids >= 0) & (cj >= 0) & (cj < n) & (ci >= 0) & (ci < n)
    ink = np.zeros(x.shape, dtype=bool)
    ink[marker] = ~bits[ids[marker], ci[marker], cj[marker]]
    return black | ink


@dataclass(frozen=True)
class BoardTexture:
    """Temperature pattern of a board in its frame (z = 0 face), see the module docstring."""

    spec: BoardSpec
    board_c: float
    feature_c: float
    board_emissivity: float = 0.95
    feature_emissivity: float = 0.95

    def feature_mask(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """(…) bool: the point lies on a feature (circle, dark square, hole)."""
        s = self.spec
        p = s.pitch_m
        if s.kind in ("acircles", "circles"):
            i = np.clip(np.rint(y / p), 0, s.rows - 1)
            off = (i % 2) * p if s.kind == "acircles" else 0.0
            step = 2 * p if s.kind == "acircles" else p
            j = np.clip(np.rint((x - off) / step), 0, s.cols - 1)
            dx, dy = x - (j * step + off), y - i * p
            return dx * dx + dy * dy <= (s.feature_diameter_m / 2) ** 2
        if s.kind == "charuco":
            return _charuco_ink(s, np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        fi, fj = np.floor(y / p), np.floor(x / p)
        if s.kind == "chess":
            inside = (fj >= -1) & (fj <= s.cols - 1) & (fi >= -1) & (fi <= s.rows - 1)
            return inside & ((fi + fj) % 2 == 0)
        # mask: holes at even cells of the 2·cols × 2·rows corner grid
        inside = (fj >= 0) & (fj < 2 * s.cols) & (fi >= 0) & (fi < 2 * s.rows)
        return inside & (fj % 2 == 0) & (fi % 2 == 0)

    def __call__(
        self, x: np.ndarray, y: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        on = self.feature_mask(x, y)
        t = np.where(on, self.feature_c, self.board_c).astype(np.float32)
        if self.spec.kind == "circles":  # bulbs: hottest in the middle, smooth dome
            p, rad = self.spec.pitch_m, self.spec.feature_diameter_m / 2
            i = np.clip(np.rint(y / p), 0, self.spec.rows - 1)
            j = np.clip(np.rint(x / p), 0, self.spec.cols - 1)
            q = ((x - j * p) ** 2 + (y - i * p) ** 2) / rad**2
            dome = self.board_c + (self.feature_c - self.board_c) * (1.0 - 0.4 * q)
            t = np.where(on, dome, t).astype(np.float32)
        eps = np.where(on, self.feature_emissivity, self.board_emissivity).astype(np.float32)
        return t, eps


#: Default temperatures (board, feature) per kind, °C.
BOARD_TEMPERATURES_C = {
    "acircles": (22.0, 38.0),
    "mask": (21.0, 40.0),
    "circles": (24.0, 70.0),
    "chess": (24.0, 34.0),
    "charuco": (24.0, 34.0),
}


def board_target(
    spec: BoardSpec,
    object_id: int,
    world_from_board: np.ndarray | KeyframePoses,
    *,
    board_c: float | None = None,
    feature_c: float | None = None,
) -> Target:
    """A board as a two-sided rectangle (its outline) with the kind's texture.

    Its pose is fixed ((4, 4) ``world_from_board``) or changes per view
    (:class:`KeyframePoses`). The target's points are the board's object points in their
    order (for ``charuco``: ``points_local[k]`` is corner id ``k``).
    """
    b_c, f_c = BOARD_TEMPERATURES_C[spec.kind]
    tex = BoardTexture(spec, b_c if board_c is None else board_c, f_c if feature_c is None
                       else feature_c)  # fmt: skip
    o = spec.outline_m
    part = Part(Rect(o[0, 0], o[0, 1], o[2, 0], o[2, 1]), Material(texture=tex))
    if isinstance(world_from_board, KeyframePoses):
        obj = SceneObject(object_id, "board", (part,), world_from_board)
    else:
        obj = SceneObject(object_id, "board", (part,), fixed_pose=np.asarray(world_from_board))
    return Target("board", obj, spec.object_points())


@dataclass(frozen=True)
class MarkerTexture:
    """ArUco cells on a square plate ``[−q, size + q]²`` (q = one cell quiet zone)."""

    bits: np.ndarray  # (n + 2, n + 2) bool, True = white
    size_m: float
    steel_c: float
    paint_emissivity: float = 0.95
    steel_emissivity: float = 0.2

    def __call__(
        self, x: np.ndarray, y: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        n = self.bits.shape[0]
        cell = self.size_m / n
        cj = np.floor(x / cell).astype(np.int64)
        ci = np.floor(y / cell).astype(np.int64)
        inside = (cj >= 0) & (cj < n) & (ci >= 0) & (ci < n)
        white = np.ones(x.shape, bool)
        white[inside] = self.bits[ci[inside], cj[inside]]
        eps = np.where(white, self.paint_emissivity, self.steel_emissivity).astype(np.float32)
        return np.full(x.shape, self.steel_c, np.float32), eps


def marker_target(
    object_id: int,
    size_m: float,
    parent: SceneObject | None,
    parent_from_marker: np.ndarray,
    *,
    marker_id: int = 7,
    steel_c: float = 42.0,
) -> Target:
    """The flat ArUco (``DICT_4X4_50``) marker; ``size_m`` is the side of its black border.

    The marker frame has x along the printed pattern's rows, y down the pattern, z into the
    plate (as a board); ``parent_from_marker`` places it (e.g. on a car's hood).
    """
    if not size_m > 0:
        raise InvalidInputError(f"marker size_m must be > 0, got {size_m}")
    aruco = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    img = cv2.aruco.generateImageMarker(aruco, marker_id, 6)
    bits = img > 127
    q = size_m / 6
    tex = MarkerTexture(bits, size_m, steel_c)
    part = Part(Rect(-q, -q, size_m + q, size_m + q), Material(texture=tex))
    obj = SceneObject(
        object_id, "marker", (part,), parent=parent, fixed_pose=np.asarray(parent_from_marker)
    )
    corners = np.array([[0, 0, 0], [size_m, 0, 0], [size_m, size_m, 0], [0, size_m, 0.0]])
    return Target("hood_marker", obj, corners)


def bucket_target(object_id: int, index: int, xy: tuple[float, float]) -> Target:
    """A hot-water bucket on ground point ``xy``: points = ground point, water-surface centre."""
    obj = bucket(object_id, xy)
    height = obj.height_m
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, height]])
    return Target(f"bucket{index}", obj, pts)
