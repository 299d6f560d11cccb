"""The ``calibration`` scenario: the PanoTherm rig in a room, a board held in front of it.

Views (each held still for :data:`VIEW_PERIOD_S`, every camera captures one frame of it):

- ``views`` per camera, for intrinsics, cycling over a 3 × 3 grid of image cells. How the
  board is placed in its cell is the ``placement``:

  - ``"edges"`` (default, the way calibration guides ask for views): the board close,
    0.3 … 1 m, tilted up to ±55°; in an edge cell the pattern is slid until its extent
    touches that image edge (4–12 px margin), in a corner cell until its point nearest
    the corner does. A wide lens is only known where the board has been: points near
    the image border and strong tilts are what pin down the distortion and the focal
    length there;
  - ``"centres"``: the board at 0.5 … 2 m, tilted up to ±40°, its *centre* on the cell's
    grid position (15 / 50 / 85 % of the image) — a casual session that leaves the image
    border uncovered;
  - ``"partial"`` (for boards that identify their points, ``charuco``; the detectors of the
    other kinds reject the cut views, which makes it a comparison on the same poses): as
    ``"edges"``, but
    in an edge or corner cell the pattern is slid *past* that image border by
    :data:`PARTIAL_OUT_RANGE` of its extent, so that only part of the board is in view
    (at least :data:`PARTIAL_MIN_INSIDE` of its points); the centre cell's view is whole.
    The ground truth marks every point outside the image as not visible;

- ``overlap_views`` per pair of neighbouring cameras: the whole pattern visible in *both*
  cameras at the same instant with the same board pose, 1 … 2 m — for the rig extrinsics.

World frame = rig frame (z up); the rig carries the random mounting errors of
:func:`~thermokit.sim.panotherm_rig` (the ground truth to recover).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from thermokit._errors import InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.camera import PinholeCamera, Rig
from thermokit.geometry import apply_transform, transform_from
from thermokit.sim._motion import KeyframePoses
from thermokit.sim._objects import Scene, SceneObject
from thermokit.sim._rigs import panotherm_rig
from thermokit.sim._scenarios import Scenario
from thermokit.sim._scene import Box, HotZones, Material, Part, Sky
from thermokit.sim._sensor import FrameTiming, SensorParams, ThermalSensor
from thermokit.sim._targets import BOARD_TEMPERATURES_C, board_target

DEFAULT_BOARD = "acircles:4x11:30mm"
VIEW_PERIOD_S = 1.0
PLACEMENTS = ("edges", "centres", "partial")
#: ``"partial"`` placement: fraction of the pattern's image extent slid past the border…
PARTIAL_OUT_RANGE = (0.15, 0.5)
#: …keeping at least this fraction of the board's points inside the image.
PARTIAL_MIN_INSIDE = 0.3
DISTANCE_RANGE_M = (0.5, 2.0)  # overlap views (from 1 m) and "centres" views
MAX_TILT_DEG = 40.0
EDGE_DISTANCE_RANGE_M = (0.3, 1.0)
EDGE_MAX_TILT_DEG = 55.0
EDGE_MARGIN_PX = (4.0, 12.0)
#: image cells (column, row) the views cycle through, row by row
CELLS = tuple((col, row) for row in range(3) for col in range(3))
_MARGIN_PX = 3.0
_MAX_TRIES = 4000


def _room() -> SceneObject:
    zones = (((-4.0, 3.9, -1.0), (-1.0, 4.0, -0.3), 45.0),  # radiator on the left wall
             ((-4.0, -4.0, 1.49), (4.0, 4.0, 1.5), 23.0))  # warmer ceiling  # fmt: skip
    mat = Material(texture=HotZones(20.0, zones, emissivity=0.93))
    return SceneObject(1, "room", (Part(Box((-4.0, -4.0, -1.3), (4.0, 4.0, 1.5)), mat),))


def _pattern_check_points(spec: BoardSpec) -> np.ndarray:
    """Object points plus the corners of the pattern's ink, board frame."""
    x0, y0, x1, y1 = spec.pattern_extent_m
    ink = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0.0]])
    return np.concatenate([spec.object_points(), ink])


def _facing_rotation(direction: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Pose ``rig_from_board`` with board z along ``direction`` (away from the camera).

    Board y (down the pattern) roughly along −``up``.
    """
    z = direction / np.linalg.norm(direction)
    x = np.cross(-up, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], 1)


def _pinhole(rig: Rig, cid: str) -> PinholeCamera:
    camera = rig[cid]
    if not isinstance(camera, PinholeCamera):
        raise InvalidInputError(
            f"camera {cid!r} is a {camera.model} camera: the calibration scenario needs "
            "pinhole cameras"
        )
    return camera


def _fits(
    spec: BoardSpec,
    rig: Rig,
    rig_from_board: np.ndarray,
    cams: list[str],
    distance_range_m: tuple[float, float] = DISTANCE_RANGE_M,
    partial: bool = False,
) -> bool:
    """Whether the board fits every camera of ``cams`` (wholly, or partly if ``partial``)."""
    pts = _pattern_check_points(spec)
    normal = rig_from_board[:3, 2]
    centre = rig_from_board[:3, :3] @ spec.center_m + rig_from_board[:3, 3]
    for cid in cams:
        cam_from_board = rig.cam_from_rig(cid) @ rig_from_board
        pc = pts @ cam_from_board[:3, :3].T + cam_from_board[:3, 3]
        camera = _pinhole(rig, cid)
        uv, valid = camera.project(pc, return_valid=True)
        inside = valid & camera.in_image(np.nan_to_num(uv, nan=-1e9), _MARGIN_PX)
        if partial:
            share = float(inside[: spec.n_points].mean())
            if not PARTIAL_MIN_INSIDE <= share < 1.0 or not (pc[:, 2] > 0).all():
                return False
        elif not inside.all():
            return False
        to_board = centre - rig.rig_from_cam[cid][:3, 3]
        dist = float(np.linalg.norm(to_board))
        if not distance_range_m[0] <= dist <= distance_range_m[1] + 0.3:
            return False
        if np.dot(normal, to_board) / dist < np.cos(np.deg2rad(65.0)):  # too oblique / back
            return False
    return True


def _sample_pose(
    rng: np.random.Generator,
    spec: BoardSpec,
    rig: Rig,
    cams: list[str],
    uv_target: np.ndarray,
    distance_range_m: tuple[float, float] = DISTANCE_RANGE_M,
    max_tilt_deg: float = MAX_TILT_DEG,
) -> np.ndarray | None:
    """A rig_from_board whose whole pattern is visible in every camera of ``cams``."""
    up = np.array([0.0, 0.0, 1.0])
    for _ in range(_MAX_TRIES):
        if len(cams) == 1:
            cam = rig[cams[0]]
            jitter = rng.uniform(-0.06, 0.06, 2) * cam.resolution_wh
            ray = cam.unproject((uv_target + jitter)[None])[0]
            direction = rig.rig_from_cam[cams[0]][:3, :3] @ ray
            origin = rig.rig_from_cam[cams[0]][:3, 3]
            dist = rng.uniform(*distance_range_m)
        else:  # between the two optical axes, jittered
            axes = [rig.rig_from_cam[c][:3, 2] for c in cams]
            direction = axes[0] + axes[1]
            direction /= np.linalg.norm(direction)
            yaw = rng.uniform(-4.0, 4.0)
            pitch = rng.uniform(-20.0, 15.0)
            direction = Rotation.from_euler("zy", [yaw, pitch], degrees=True).apply(direction)
            origin = np.mean([rig.rig_from_cam[c][:3, 3] for c in cams], axis=0)
            dist = rng.uniform(1.0, distance_range_m[1])
        tilt = Rotation.from_euler(
            "xyz", [*rng.uniform(-max_tilt_deg, max_tilt_deg, 2), rng.uniform(-25.0, 25.0)],
            degrees=True,
        )  # fmt: skip
        if len(cams) == 2 and rng.random() < 0.5:  # portrait or landscape
            tilt = tilt * Rotation.from_euler("z", 90.0, degrees=True)
        rot = _facing_rotation(direction, up) @ tilt.as_matrix()
        centre = origin + dist * direction
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = centre - rot @ spec.center_m
        if _fits(spec, rig, pose, cams, distance_range_m):
            return pose
    return None


def _turn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction ``a`` onto direction ``b``: (3, 3)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.eye(3)
    return Rotation.from_rotvec(axis / s * np.arctan2(s, float(np.dot(a, b)))).as_matrix()


def _edge_pose(
    rng: np.random.Generator,
    spec: BoardSpec,
    rig: Rig,
    cid: str,
    cell: tuple[int, int],
    partial: bool = False,
) -> np.ndarray | None:
    """A close, tilted single-camera view whose pattern reaches the image border of ``cell``.

    ``cell``: column, row in 0 … 2; ``partial``: slide the pattern past that border (see
    the module docstring).
    """
    cam = _pinhole(rig, cid)
    w, h = cam.resolution_wh
    size = np.array([w - 1.0, h - 1.0])
    centre_uv = size / 2
    pts = _pattern_check_points(spec)
    rig_from_cam = rig.rig_from_cam[cid]
    for _ in range(200):
        pose = _sample_pose(rng, spec, rig, [cid], centre_uv, EDGE_DISTANCE_RANGE_M,
                            EDGE_MAX_TILT_DEG)  # fmt: skip
        if pose is None:
            return None
        if cell == (1, 1):
            return pose
        cam_from_board = rig.cam_from_rig(cid) @ pose
        margin = rng.uniform(*EDGE_MARGIN_PX, 2)
        # (drawn only for partial views: the other placements keep their random stream)
        out = rng.uniform(*PARTIAL_OUT_RANGE, 2) if partial else np.zeros(2)
        along = centre_uv + rng.uniform(-0.1, 0.1, 2) * size  # the free direction of an edge
        for _step in range(12):  # turn the board about the camera centre until it touches
            uv, ok = cam.project(apply_transform(cam_from_board, pts), return_valid=True)
            if not ok.all():
                break
            lo, hi = uv.min(0), uv.max(0)
            ref, want = (lo + hi) / 2, along.copy()
            for k in (0, 1):
                past = out[k] * (hi[k] - lo[k]) if partial else -margin[k]
                if cell[k] == 0:
                    ref[k], want[k] = lo[k], -past
                elif cell[k] == 2:
                    ref[k], want[k] = hi[k], size[k] + past
            if cell[0] != 1 and cell[1] != 1 and not partial:  # corner: its nearest point
                corner = np.where(np.array(cell) == 0, 0.0, size)
                ref = uv[np.argmin(np.linalg.norm(uv - corner, axis=1))]
            if np.abs(want - ref).max() < 0.3:
                break
            rays, ok = cam.unproject(np.stack([ref, want]), return_valid=True)
            if not ok.all():  # slid past the lens model's region: another pose
                break
            turn = _turn(*rays)
            cam_from_board = transform_from(turn, np.zeros(3)) @ cam_from_board
        candidate = rig_from_cam @ cam_from_board
        if _fits(spec, rig, candidate, [cid], EDGE_DISTANCE_RANGE_M, partial):
            return candidate
    return None


def _check_board_can_fit(spec: BoardSpec, rig: Rig) -> None:
    """Fail fast when even the farthest frontal board overfills a camera's field of view."""
    x0, y0, x1, y1 = spec.pattern_extent_m
    half = np.deg2rad(min(_pinhole(rig, rig.names[0]).fov_deg())) / 2
    fits = np.arctan(0.5 * min(x1 - x0, y1 - y0) / DISTANCE_RANGE_M[1]) < half
    if not fits:
        raise InvalidInputError(
            f"board {spec} ({x1 - x0:.2f} × {y1 - y0:.2f} m) cannot be placed fully inside a "
            f"camera at {DISTANCE_RANGE_M[1]} m: use a smaller board or pitch "
            "(e.g. acircles:4x11:30mm)"
        )


def calibration_scenario(
    seed: int,
    board: BoardSpec | str = DEFAULT_BOARD,
    views: int = 12,
    *,
    overlap_views: int | None = None,
    sensor_params: SensorParams | None = None,
    placement: str = "edges",
    cold_features: bool = False,
) -> Scenario:
    """Build the calibration scenario (see the module docstring).

    Parameters
    ----------
    seed : everything random derives from it
    board : board spec (``KIND:COLSxROWS:PITCH``)
    views : views per camera, ≥ 1
    overlap_views : views per neighbouring pair (default: ``max(1, views // 2)``), ≥ 0
    sensor_params : sensor characteristics (default: no NUC, no drops)
    placement : how single-camera views are placed, one of :data:`PLACEMENTS` (see the
        module docstring)
    cold_features : the board's features (circles, dark squares, marker cells, holes) are
        cooler than the board instead of warmer: the two temperatures of
        :data:`BOARD_TEMPERATURES_C` swap (an inverted board in a white-hot image)

    Raises
    ------
    InvalidInputError
        Bad board spec or counts, or a board that cannot be placed fully in view.
    """
    spec = board if isinstance(board, BoardSpec) else BoardSpec.parse(board)
    if isinstance(views, bool) or not isinstance(views, int) or views < 1:
        raise InvalidInputError(f"views must be an int >= 1, got {views!r}")
    overlap_views = max(1, views // 2) if overlap_views is None else overlap_views
    if isinstance(overlap_views, bool) or not isinstance(overlap_views, int) or overlap_views < 0:
        raise InvalidInputError(f"overlap_views must be an int >= 0, got {overlap_views!r}")
    if placement not in PLACEMENTS:
        raise InvalidInputError(
            f"unknown placement {placement!r}: choose one of {', '.join(PLACEMENTS)}"
        )
    seeds = np.random.SeedSequence(seed).spawn(8)
    rig = panotherm_rig(np.random.default_rng(seeds[0]))
    _check_board_can_fit(spec, rig)
    rng = np.random.default_rng(seeds[1])
    names = rig.names
    grid = [((0.15, 0.5, 0.85)[col], (0.15, 0.5, 0.85)[row]) for col, row in CELLS]
    plan: list[list[str]] = []
    for cid in names:
        plan += [[cid]] * views
    for k in range(len(names)):
        plan += [[names[k], names[(k + 1) % len(names)]]] * overlap_views
    poses, used = [], []
    counters = dict.fromkeys(names, 0)
    for cams in plan:
        w, h = rig[cams[0]].resolution_wh
        fu, fv = grid[counters[cams[0]] % len(grid)] if len(cams) == 1 else (0.5, 0.5)
        pose = None
        if len(cams) == 1 and placement in ("edges", "partial"):
            cell = CELLS[counters[cams[0]] % len(CELLS)]
            pose = _edge_pose(rng, spec, rig, cams[0], cell, placement == "partial")
        counters[cams[0]] += len(cams) == 1
        if pose is None:
            pose = _sample_pose(rng, spec, rig, cams, np.array([fu * (w - 1), fv * (h - 1)]))
        if pose is None and len(cams) == 1:  # a corner position that this board cannot reach
            pose = _sample_pose(rng, spec, rig, cams, np.array([(w - 1) / 2, (h - 1) / 2]))
        if pose is None:
            raise InvalidInputError(
                f"board {spec} cannot be placed fully inside {' and '.join(cams)} at "
                f"{DISTANCE_RANGE_M[0]}–{DISTANCE_RANGE_M[1]} m: use a smaller board or pitch "
                "(e.g. acircles:4x11:30mm)"
            )
        poses.append(pose)
        used.append("+".join(cams))
    times = VIEW_PERIOD_S * np.arange(len(poses))
    scene = Scene(sky=Sky(20.0, 20.0), reflected_c=20.0)
    scene.add(_room())
    board_c, feature_c = BOARD_TEMPERATURES_C[spec.kind]
    if cold_features:
        board_c, feature_c = feature_c, board_c
    target = board_target(spec, 2, KeyframePoses(times, np.array(poses)), board_c=board_c,
                          feature_c=feature_c)  # fmt: skip
    scene.add(target.obj)
    params = sensor_params or SensorParams(nuc_interval_s=None)
    sensors, schedules = {}, {}
    for k, cid in enumerate(names):
        srng = np.random.default_rng(seeds[2].spawn(len(names))[k])
        sensor = ThermalSensor(cid, rig[cid].resolution_wh, srng, params)
        capture = times + 0.1 * VIEW_PERIOD_S + sensor.phase_s
        stamps = capture + sensor.timestamp_offset_s + srng.normal(0, params.jitter_s, len(times))
        schedules[cid] = [FrameTiming(i, float(capture[i]), float(stamps[i]), False, False)
                          for i in range(len(times))]  # fmt: skip
        sensors[cid] = sensor
    table = {"view": list(range(len(poses))), "time_s": list(times), "cameras": used}
    for i in range(3):
        for j in range(4):
            table[f"m{i}{j}"] = [float(p[i, j]) for p in poses]
    metadata = {
        "scenario": "calibration",
        "seed": int(seed),
        "board": str(spec),
        "board_size_m": list(spec.size_m),
        "board_temperature_c": board_c,
        "feature_temperature_c": feature_c,
        "views_per_camera": views,
        "placement": placement,
        "cold_features": bool(cold_features),
        "overlap_views_per_pair": overlap_views,
        "view_period_s": VIEW_PERIOD_S,
        "world_frame": "rig",
        "board_poses": "groundtruth/board_poses.csv (m_ij = world_from_board[i, j])",
    }
    return Scenario(
        "calibration", scene, rig, lambda t: np.eye(4), sensors, schedules, [target],
        float(times[-1] + VIEW_PERIOD_S), metadata, supersample=8,
        tables={"board_poses": table},
    )  # fmt: skip
