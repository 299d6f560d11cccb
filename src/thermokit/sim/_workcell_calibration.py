"""The workcell's projector-calibration session: a chessboard at varied poses under Gray code.

For each pose of a printed chessboard (:data:`CALIB_BOARD`, held in front of the devices:
tilts of 30–40°, distances across the working volume) the projector shows OpenCV's
Gray-code sequence plus white and black, and the colour camera captures every pattern; the
depth camera takes one frame of the pose. Geometry is rendered once per pose
(:class:`PatternShader`); each pattern only re-shades it.

Realism the calibration has to survive: projector defocus (the pattern is blurred by
:data:`PROJECTOR_BLUR_PX` projector pixels before it lands), ambient light
(:data:`CALIB_AMBIENT`), the board's albedo (black squares reflect 4 % of the light), camera
noise (σ :data:`CAMERA_NOISE_DN` grey levels) and, in some poses, a thin rod between the
projector and the board whose shadow hides a corner or two from the projector (the camera
still sees them).

Layout (``docs/sar.md``): ``R/projector_calibration/`` is a recording with cameras ``rgb``
(colour, frame index = ``pose · P + pattern``, P patterns per pose named in the metadata
``patterns``) and ``depth`` (frame index = pose); ``calibration/rgb_from_depth.yaml`` is
the RGB-D camera's factory extrinsics (what real RGB-D cameras ship with); ground truth:
``groundtruth/board_poses.csv`` (``depth_from_board`` per pose) and
``groundtruth/corners.csv`` (each corner's true colour-camera and projector pixel and
whether projector light reaches it).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.camera import save_transform
from thermokit.geometry import invert_transform
from thermokit.io import Recording
from thermokit.sim._objects import Scene, SceneObject
from thermokit.sim._scene import Cylinder, Material, Part, Rect
from thermokit.sim._targets import BoardTexture
from thermokit.sim._workcell_scene import TINTS, workcell_albedo_scene, workcell_scene

#: a :class:`~thermokit.sim.Workcell` (not imported: ``_scenario_workcell`` imports this module)
Workcell = Any

#: The printed calibration chessboard (9 × 6 inner corners, 40 mm squares) on card.
CALIB_BOARD = BoardSpec("chess", 9, 6, 0.04)
CALIB_BOARD_ID = 8
ROD_ID = 9
DEFAULT_PROJECTOR_POSES = 8
#: Projector defocus: Gaussian σ in projector pixels.
PROJECTOR_BLUR_PX = 1.2
#: Share of a white-lit surface's light that is ambient (room light) during the session.
CALIB_AMBIENT = 0.2
CAMERA_NOISE_DN = 2.0
#: Every how many poses a rod shadows part of the board from the projector.
ROD_EVERY = 3
SESSION_FOLDER = "projector_calibration"
_MAX_CAPTURES = 64


def gray_code_sequence(resolution_wh: tuple[int, int]) -> list[tuple[str, np.ndarray]]:
    """OpenCV's Gray-code patterns for a projector of ``resolution_wh``, then white, black.

    Returns ``(name, (H, W) uint8)`` pairs: ``gray00`` … (pattern / inverse pairs in the order
    ``GrayCodePattern.generate`` gives), ``white``, ``black``.
    """
    w, h = resolution_wh
    gc = cv2.structured_light.GrayCodePattern.create(w, h)
    _, patterns = gc.generate()
    black, white = gc.getImagesForShadowMasks(np.zeros((h, w), np.uint8),
                                              np.zeros((h, w), np.uint8))  # fmt: skip
    out = [(f"gray{k:02d}", np.asarray(p)) for k, p in enumerate(patterns)]
    return [*out, ("white", np.asarray(white)), ("black", np.asarray(black))]


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    r, _ = cv2.Rodrigues(np.asarray(axis, float) / np.linalg.norm(axis) * angle)
    return np.asarray(r)


def calibration_board_poses(
    cell: Workcell, n_poses: int, rng: np.random.Generator
) -> list[np.ndarray]:
    """``n_poses`` (4, 4) ``cell_from_board`` of :data:`CALIB_BOARD`, seen whole by both devices.

    The board centres spread over the projector's image (a jittered grid) at 0.95–1.6 m
    from it; each board faces the middle of the colour camera and the projector, then tilts
    by 30–40° about an axis that turns from pose to pose, with a small in-plane rotation.
    """
    if isinstance(n_poses, bool) or not isinstance(n_poses, int) or n_poses < 1:
        raise InvalidInputError(f"the number of projector-calibration poses must be an int >= 1, "
                                f"got {n_poses!r}")  # fmt: skip
    proj, rgb = cell.cameras["projector"], cell.cameras["rgb"]
    c_proj, c_rgb = cell.cell_from_cam["projector"], cell.cell_from_cam["rgb"]
    eye = 0.5 * (c_proj[:3, 3] + c_rgb[:3, 3])
    pts = CALIB_BOARD.object_points()
    outline = CALIB_BOARD.outline_m
    grid = [(gx, gy) for gy in (-0.45, 0.0, 0.45) for gx in (-0.5, 0.0, 0.5)]
    order = rng.permutation(len(grid))
    poses: list[np.ndarray] = []
    fails = 0
    while len(poses) < n_poses:
        if fails > 500:
            raise InvalidInputError("cannot place the calibration board: fewer poses fit")
        k = len(poses)
        gx, gy = grid[order[(k + fails // 5) % len(grid)]]
        gx += rng.uniform(-0.12, 0.12)
        gy += rng.uniform(-0.12, 0.12)
        dist = 0.95 + 0.65 * ((k * 0.618 + rng.uniform(0, 0.3)) % 1.0)
        ray = np.array([gx * np.tan(np.deg2rad(25.0)), gy * np.tan(np.deg2rad(16.0)), 1.0])
        centre = c_proj[:3, :3] @ (ray / np.linalg.norm(ray) * dist) + c_proj[:3, 3]
        z = centre - eye  # board z points away from the devices (into the board)
        z /= np.linalg.norm(z)
        x = np.cross([0.0, 0.0, 1.0], z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        facing = np.stack([x, y, z], 1)
        phi = np.pi * k / max(n_poses, 1) * 1.7 + rng.uniform(-0.3, 0.3)
        tilt = np.deg2rad(rng.uniform(30.0, 40.0))
        axis = facing @ np.array([np.cos(phi), np.sin(phi), 0.0])
        rot = _rotation(axis, tilt) @ facing @ _rotation(np.array([0, 0, 1.0]),
                                                          rng.uniform(-0.25, 0.25))  # fmt: skip
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = centre - rot @ CALIB_BOARD.center_m
        corners = pts @ rot.T + pose[:3, 3]
        if not _fits(cell, corners, outline @ rot.T + pose[:3, 3], proj, rgb):
            fails += 1
            continue
        fails = 0
        poses.append(pose)
    return poses


def _fits(cell: Workcell, corners: np.ndarray, outline: np.ndarray, proj: Any, rgb: Any) -> bool:
    """All corners well inside both images, seen at < 65°, the board clear of the table."""
    for name, cam in (("projector", proj), ("rgb", rgb)):
        m = invert_transform(cell.cell_from_cam[name])
        p = corners @ m[:3, :3].T + m[:3, 3]
        if (p[:, 2] < 0.3).any():
            return False
        uv = cam.project(p)
        margin = 0.07 * cam.resolution_wh[0]
        if not cam.in_image(uv, margin_px=margin).all():
            return False
        n = np.cross(corners[1] - corners[0], corners[CALIB_BOARD.cols] - corners[0])
        view = p.mean(0) / np.linalg.norm(p.mean(0))
        if abs(float((m[:3, :3] @ n / np.linalg.norm(n)) @ view)) < np.cos(np.deg2rad(65)):
            return False
    above = outline[:, 2] > 0.08
    in_front = outline[:, 1] < -0.55
    return bool((above | in_front).all()) and bool((outline[:, 2] > -0.6).all())


def _board_object(pose: np.ndarray, spec: BoardSpec, texture: BoardTexture) -> SceneObject:
    o = spec.outline_m
    part = Part(Rect(o[0, 0], o[0, 1], o[2, 0], o[2, 1]), Material(texture=texture))
    return SceneObject(CALIB_BOARD_ID, "calibration_board", (part,), fixed_pose=pose)


def _rod_pose(cell: Workcell, cell_from_board: np.ndarray, k: int) -> np.ndarray | None:
    """A short rod 30 cm in front of the board on the projector's ray to an edge corner.

    Its shadow hides that corner (and maybe a neighbour) from the projector; the corner is
    chosen so that the colour camera sees the rod clear of every corner (beside the board or
    over a square's middle). None when no edge corner allows that.
    """
    pts = CALIB_BOARD.object_points() @ cell_from_board[:3, :3].T + cell_from_board[:3, 3]
    rgb = cell.cameras["rgb"]
    rgb_from_cell = invert_transform(cell.cell_from_cam["rgb"])
    corners_uv = rgb.project(pts @ rgb_from_cell[:3, :3].T + rgb_from_cell[:3, 3])
    spacing = float(np.median(np.linalg.norm(np.diff(corners_uv, axis=0), axis=1)))
    origin = cell.cell_from_cam["projector"][:3, 3]
    cols, rows = CALIB_BOARD.cols, CALIB_BOARD.rows
    edge = [i for i in range(len(pts)) if i % cols in (0, cols - 1) or i // cols in (0, rows - 1)]
    for i in np.roll(edge, -7 * k):
        d = pts[i] - origin
        centre = pts[i] - d / np.linalg.norm(d) * 0.30
        ends = centre + np.linspace(-0.035, 0.035, 8)[:, None] * np.array([0.0, 0.0, 1.0])
        uv = rgb.project(ends @ rgb_from_cell[:3, :3].T + rgb_from_cell[:3, 3])
        gap = np.linalg.norm(uv[:, None] - corners_uv[None], axis=2).min()
        if gap > 0.6 * spacing:
            pose = np.eye(4)
            pose[:3, 3] = centre - np.array([0.0, 0.0, 0.03])
            return pose
    return None


def calibration_scenes(
    cell: Workcell, cell_from_board: np.ndarray, rod_pose: np.ndarray | None
) -> tuple[Scene, Scene]:
    """(geometry scene for the depth camera, albedo scene for the colour camera) of one pose."""
    geo = workcell_scene(0.0)
    alb = workcell_albedo_scene()
    geo.add(_board_object(cell_from_board, CALIB_BOARD, BoardTexture(CALIB_BOARD, 22.0, 22.3)))
    alb.add(_board_object(cell_from_board, CALIB_BOARD,
                          BoardTexture(CALIB_BOARD, 92.0, 4.0, 1.0, 1.0)))  # fmt: skip
    if rod_pose is not None:
        for scene, value in ((geo, 22.0), (alb, 30.0)):
            rod = Part(Cylinder(0.008, 0.0, 0.06), Material(value, 1.0), rod_pose)
            scene.add(SceneObject(ROD_ID, "rod", (rod,)))
    return geo, alb


class PatternShader:
    """One pose's colour-camera geometry, re-shaded for each projector pattern.

    Parameters
    ----------
    cell : the workcell (cameras, poses, noise generator for the colour camera)
    geo, alb : the pose's geometry and albedo scenes (:func:`calibration_scenes`)
    rng : the colour camera's noise
    """

    def __init__(
        self,
        cell: Workcell,
        geo: Scene,
        alb: Scene,
        rng: np.random.Generator,
        rays: np.ndarray | None = None,
    ) -> None:
        cam, proj = cell.cameras["rgb"], cell.cameras["projector"]
        res = cell.renderer("rgb").render(alb, cell.cell_from_cam["rgb"], 0.0)
        tint = np.zeros((max(max(TINTS), CALIB_BOARD_ID, ROD_ID) + 2, 3))
        for k, v in TINTS.items():
            tint[k] = v
        tint[CALIB_BOARD_ID] = tint[ROD_ID] = (1.0, 1.0, 1.0)
        ids = np.array([o.object_id for o in alb.objects] + [0])
        h, w = res.depth_m.shape
        #: (H, W, 3) float32 grey levels of each pixel under full light
        self.full = (res.temperature_c[..., None] / 100.0 * tint[ids[res.object_index]]
                     * 255.0).astype(np.float32)  # fmt: skip
        if rays is None:
            rays = cam.unproject(cam.pixel_grid())
        depth = res.depth_m.ravel()
        hit = np.isfinite(depth)
        pose = cell.cell_from_cam["rgb"]
        pts = pose[:3, 3] + (rays[hit] @ pose[:3, :3].T) * depth[hit, None]
        proj_from_cell = invert_transform(cell.cell_from_cam["projector"])
        p_p = pts @ proj_from_cell[:3, :3].T + proj_from_cell[:3, 3]
        uv, ok = proj.project(p_p, return_valid=True)
        ok &= proj.in_image(np.nan_to_num(uv, nan=-1e9))
        dist = np.linalg.norm(p_p, axis=1)
        first = np.full(len(p_p), np.inf, np.float32)
        if ok.any():
            first[ok], _ = cell.renderer("projector").cast(
                geo, cell.cell_from_cam["projector"], p_p[ok] / dist[ok, None], 0.0
            )
        lit = np.zeros(h * w, bool)
        lit[np.flatnonzero(hit)] = ok & (first >= dist - 0.002)
        map_uv = np.full((h * w, 2), -10.0, np.float32)
        map_uv[np.flatnonzero(hit)] = np.nan_to_num(uv, nan=-10.0)
        map_uv[~lit] = -10.0
        self.map_x = np.ascontiguousarray(map_uv[:, 0].reshape(h, w))
        self.map_y = np.ascontiguousarray(map_uv[:, 1].reshape(h, w))
        self.lit = lit.reshape(h, w)
        # camera noise: one bank per pose, each capture a different column offset of it (two
        # columns apart: a pattern and its inverse get independent noise at every pixel)
        self._noise = rng.standard_normal((h, w + 2 * _MAX_CAPTURES, 3), dtype=np.float32)
        self._noise *= CAMERA_NOISE_DN
        self._count = 0

    def __call__(self, pattern: np.ndarray, ambient: float = CALIB_AMBIENT) -> np.ndarray:
        """(H, W, 3) uint8: the colour camera's picture while the projector shows ``pattern``."""
        blurred = cv2.GaussianBlur(pattern, (0, 0), PROJECTOR_BLUR_PX)
        value = cv2.remap(blurred, self.map_x, self.map_y, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0)  # fmt: skip
        light = value.astype(np.float32) * np.float32((1.0 - ambient) / 255.0) + np.float32(ambient)
        img = self.full * light[..., None]
        off = 2 * (self._count % _MAX_CAPTURES)
        self._count += 1
        img += self._noise[:, off : off + img.shape[1]]
        return np.clip(img + 0.5, 0, 255).astype(np.uint8)


def write_projector_calibration(
    cell: Workcell,
    folder: str | Path,
    n_poses: int = DEFAULT_PROJECTOR_POSES,
    *,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> Recording:
    """Write the projector-calibration session of ``cell`` to ``folder`` (see module doc).

    Parameters
    ----------
    cell : the workcell (its seed drives the board poses and the noise)
    folder : the session recording's folder (normally ``R/projector_calibration``)
    n_poses : board poses (>= 1; a calibration needs >= 6)
    progress : called with (done, total) captured frames
    """
    seeds = np.random.SeedSequence([cell.seed, 22]).spawn(3)
    pose_rng, noise_rng = np.random.default_rng(seeds[0]), np.random.default_rng(seeds[1])
    depth_rng = np.random.default_rng(seeds[2])
    poses = calibration_board_poses(cell, n_poses, pose_rng)
    patterns = gray_code_sequence(cell.cameras["projector"].resolution_wh)
    names = [n for n, _ in patterns]
    rgb_from_depth = invert_transform(cell.rig.rig_from_cam["rgb"])
    metadata = {
        "scenario": "workcell projector calibration", "seed": cell.seed,
        "board": str(CALIB_BOARD), "poses": len(poses), "patterns": names,
        "projector_resolution_wh": list(cell.cameras["projector"].resolution_wh),
        "frame_index": "rgb: pose * len(patterns) + pattern; depth: pose",
        "projector_blur_px": PROJECTOR_BLUR_PX, "ambient": CALIB_AMBIENT,
        "camera_noise_dn": CAMERA_NOISE_DN,
    }  # fmt: skip
    rec = Recording.create(
        folder, {"rgb": cell.cameras["rgb"], "depth": cell.cameras["depth"]},
        kinds={"rgb": "color", "depth": "depth"}, metadata=metadata, overwrite=overwrite,
        calibration={"rgb_from_depth": "calibration/rgb_from_depth.yaml"},
    )  # fmt: skip
    folder = Path(folder)
    save_transform(folder / "calibration" / "rgb_from_depth.yaml", "rgb_from_depth",
                   rgb_from_depth)  # fmt: skip
    bp: dict[str, list[Any]] = {"pose": []}
    for i in range(3):
        for j in range(4):
            bp[f"m{i}{j}"] = []
    cols = ("pose", "point_index", "u_rgb", "v_rgb", "u_projector", "v_projector", "lit")
    corners: dict[str, list[Any]] = {k: [] for k in cols}
    total = len(poses) * len(patterns)
    done = 0
    depth_cam = cell.cameras["depth"]
    depth_rays = depth_cam.unproject(depth_cam.pixel_grid())
    rgb_cam = cell.cameras["rgb"]
    rgb_rays = rgb_cam.unproject(rgb_cam.pixel_grid())
    # one writer thread encodes the PNGs (OpenCV releases the GIL) while this one shades the
    # next capture; a single worker keeps frames.csv in order
    pending: list[Future[Path]] = []

    def write(*args: Any) -> None:
        pending.append(writer.submit(rec.append_image, *args))
        while len(pending) > 3:
            pending.pop(0).result()

    with rec, ThreadPoolExecutor(max_workers=1) as writer:
        for k, cell_from_board in enumerate(poses):
            rod = _rod_pose(cell, cell_from_board, k) if k % ROD_EVERY == 1 else None
            geo, alb = calibration_scenes(cell, cell_from_board, rod)
            shader = PatternShader(cell, geo, alb, noise_rng, rgb_rays)
            t0 = k * (len(patterns) + 10) / 30.0
            for j, (_, pattern) in enumerate(patterns):
                write("rgb", k * len(patterns) + j, t0 + j / 30.0, shader(pattern))
                done += 1
                if progress is not None:
                    progress(done, total)
            write("depth", k, t0, _depth_frame(cell, geo, depth_rays, depth_rng))
            depth_from_board = cell.depth_from_cell @ cell_from_board
            bp["pose"].append(k)
            for i in range(3):
                for j in range(4):
                    bp[f"m{i}{j}"].append(depth_from_board[i, j])
            _corner_truth(cell, shader, cell_from_board, k, corners)
        for f in pending:
            f.result()
        rec.write_table("board_poses", bp)
        rec.write_table("corners", corners)
    return rec


def _depth_frame(
    cell: Workcell, geo: Scene, rays: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    dist, _ = cell.renderer("depth").cast(geo, cell.cell_from_depth, rays, 0.0)
    z = dist.astype(np.float64) * rays[:, 2]
    z[~np.isfinite(z)] = np.nan
    w, h = cell.cameras["depth"].resolution_wh
    return cell.measure_depth(z.reshape(h, w), rng)


def _corner_truth(
    cell: Workcell, shader: PatternShader, cell_from_board: np.ndarray, k: int,
    out: dict[str, list[Any]],
) -> None:  # fmt: skip
    pts = CALIB_BOARD.object_points() @ cell_from_board[:3, :3].T + cell_from_board[:3, 3]
    uvs = {}
    for name in ("rgb", "projector"):
        m = invert_transform(cell.cell_from_cam[name])
        uvs[name] = cell.cameras[name].project(pts @ m[:3, :3].T + m[:3, 3])
    h, w = shader.lit.shape
    for i, ((ur, vr), (up, vp)) in enumerate(zip(uvs["rgb"], uvs["projector"], strict=True)):
        r, c = int(np.clip(round(vr), 0, h - 1)), int(np.clip(round(ur), 0, w - 1))
        lit = bool(shader.lit[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2].all())
        for key, v in zip(out, (k, i, ur, vr, up, vp, lit), strict=True):
            out[key].append(v)
