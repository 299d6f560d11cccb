"""Thermal ↔ depth extrinsics from the heated-bulb board (issue #22, item 4).

Depth side, per frame: the depth image → points (optionally cropped to a bounding box in the
depth frame), RANSAC planes (Open3D ``segment_plane``) → the plane segment whose extent
matches the board's outline; the board model (its outline, sampled every few millimetres)
placed at the segment's centre, facing the camera, and fitted by ICP (Open3D point-to-point)
→ the board's pose → the bulbs' 3D positions. Validation: after ICP every model point must
lie within ``model_tolerance_m`` of a data point (a board cut by the image border or by an
occluder fails). Thermal side: the bulbs as a validated circle grid
(:func:`~thermokit.calib.detect_board`). Then PnP on all frames' bulb pairs, iterated: each
frame's bulb order (the grid is symmetric under a half turn) is chosen against the current
estimate, outliers beyond 3 RMS are dropped, and PnP is refined again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from thermokit._errors import CalibrationError, InvalidInputError, PatternNotFoundError
from thermokit.boards import BoardSpec
from thermokit.calib._detection import detect_board
from thermokit.camera import PinholeCamera

#: Depth points of the model's outline spacing, metres.
MODEL_STEP_M = 0.005
#: ICP iterations after the area-moment placement (0: the placement only)
ICP_ITERATIONS = 30
#: Voxel size of the plane search, metres.
SEARCH_VOXEL_M = 0.008
#: Relative tolerance on the board's extent when picking the plane segment.
EXTENT_TOLERANCE = 0.25


@dataclass
class BoardInDepth:
    """The bulb board found in one depth frame.

    Attributes
    ----------
    depth_from_board : (4, 4) float64 the fitted board pose
    bulbs_depth : (N, 3) float64 bulb centres, depth frame, metres (the board's point order)
    plane : (4,) float64 ``n · x + d = 0`` of the RANSAC plane, depth frame
    inliers : points on the board segment
    fit_rmse_m : ICP RMSE of the model
    model_coverage : share of model points within the tolerance of a data point
    """

    depth_from_board: np.ndarray
    bulbs_depth: np.ndarray
    plane: np.ndarray
    inliers: int
    fit_rmse_m: float
    model_coverage: float


@dataclass
class BulbExtrinsics:
    """Result of :func:`calibrate_bulb_extrinsics`.

    Attributes
    ----------
    thermal_from_depth : (4, 4) float64
    rms_px : reprojection RMS of the kept bulbs, thermal pixels
    residuals_px : (M,) float64 per kept bulb sighting
    frames : frames used; skipped : (frame, reason) of the others
    outliers : bulb sightings dropped by the 3-RMS rule
    boards : the depth fits of the frames used
    """

    thermal_from_depth: np.ndarray
    rms_px: float
    residuals_px: np.ndarray
    frames: int
    skipped: list[tuple[int, str]] = field(default_factory=list)
    outliers: int = 0
    boards: list[BoardInDepth] = field(default_factory=list, repr=False)

    def metadata(self) -> dict[str, Any]:
        return {"method": "board (bulb board: plane + ICP, PnP)", "rms_px": round(self.rms_px, 4),
                "frames": self.frames, "frames_skipped": len(self.skipped),
                "outliers": self.outliers,
                "max_residual_px": round(float(self.residuals_px.max()), 4)}  # fmt: skip


def _cloud(depth_m: np.ndarray, depth: PinholeCamera) -> np.ndarray:
    d = np.asarray(depth_m, np.float64)
    if d.shape != (depth.resolution_wh[1], depth.resolution_wh[0]):
        raise InvalidInputError(
            f"depth image {d.shape[1]}x{d.shape[0]} differs from the depth camera's "
            f"{depth.resolution_wh[0]}x{depth.resolution_wh[1]}"
        )
    rays = depth.unproject(depth.pixel_grid())
    z = d.ravel()
    ok = np.isfinite(z) & (z > 0)
    return rays[ok] / rays[ok, 2:3] * z[ok, None]


def _model(board: BoardSpec) -> np.ndarray:
    o = board.outline_m
    xs = np.arange(o[0, 0] + MODEL_STEP_M / 2, o[1, 0], MODEL_STEP_M)
    ys = np.arange(o[0, 1] + MODEL_STEP_M / 2, o[2, 1], MODEL_STEP_M)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])


def find_board_in_depth(
    depth_m: np.ndarray,
    depth: PinholeCamera,
    board: BoardSpec,
    *,
    bbox_m: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None,
    plane_threshold_m: float = 0.006,
    model_tolerance_m: float = 0.012,
    min_coverage: float = 0.97,
    max_planes: int = 6,
    seed: int = 0,
    refine: bool = True,
) -> BoardInDepth:
    """The board's pose in one depth frame (plane, extent, ICP, validation).

    Parameters
    ----------
    depth_m : (H, W) float32 metres (NaN / 0 = no data)
    depth : the depth camera
    board : the board (its outline is the model; its points are the bulbs)
    bbox_m : ``((x0, y0, z0), (x1, y1, z1))`` depth-frame box the board lies in (None: all)
    plane_threshold_m : RANSAC inlier distance (≈ 3 × the depth noise at the board)
    model_tolerance_m : how close to a data point every model point must end up
    min_coverage : share of model points that must be that close
    refine : fit the outline in the plane and by ICP (False: the area-moment placement only,
        the benchmark's baseline)

    Raises
    ------
    CalibrationError
        No plane, no plane segment of the board's size, or the fitted model not covered by
        data (the board is partly outside the depth image or occluded).
    """
    import open3d as o3d

    pts = _cloud(depth_m, depth)
    if bbox_m is not None:
        lo, hi = np.asarray(bbox_m[0], float), np.asarray(bbox_m[1], float)
        pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
    if len(pts) < 100:
        raise CalibrationError(
            f"{len(pts)} depth points{' in the bounding box' if bbox_m else ''}: no plane can "
            "be found (check the depth frame and --bbox)"
        )
    o = board.outline_m
    size = np.sort([o[1, 0] - o[0, 0], o[2, 1] - o[1, 1]])
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    o3d.utility.random.seed(seed)
    # the plane search runs on a 1 cm voxel grid; the board's points come back at full
    # resolution once its plane is known
    left = cloud.voxel_down_sample(SEARCH_VOXEL_M)
    search_m = max(plane_threshold_m, SEARCH_VOXEL_M)
    best: tuple[np.ndarray, np.ndarray] | None = None
    seen = []
    others: list[np.ndarray] = []  # the other planes (table, wall …)
    for _ in range(max_planes):
        if len(left.points) < 100:
            break
        plane, idx = left.segment_plane(search_m, 3, 500)
        if len(idx) < 50:
            break
        inl = np.asarray(left.points)[idx]
        left = left.select_by_index(idx, invert=True)
        others.append(np.asarray(plane, float))
        sub = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(inl))
        eps = 2.5 * SEARCH_VOXEL_M
        labels = np.asarray(sub.cluster_dbscan(eps=eps, min_points=5))
        for lab in set(labels.tolist()) - {-1}:
            seg = inl[labels == lab]
            c = seg.mean(0)
            _, _, vt = np.linalg.svd(seg - c, full_matrices=False)
            proj = (seg - c) @ vt[:2].T
            ext = np.sort(np.percentile(proj, 99.5, axis=0) - np.percentile(proj, 0.5, axis=0))
            seen.append(ext)
            if np.all(np.abs(ext / size - 1) < EXTENT_TOLERANCE):
                best = (np.asarray(plane, float), seg)
                others.pop()
                break
        if best is not None:
            break
    if best is None:
        sizes = ", ".join(f"{a * 100:.0f}×{b * 100:.0f} cm" for a, b in seen[:5]) or "none"
        raise CalibrationError(
            f"no plane segment of the board's size ({size[0] * 100:.0f}×{size[1] * 100:.0f} cm) "
            f"in the depth frame (segments: {sizes}): check the board is in view, or pass a "
            "bounding box around it (--bbox)"
        )
    plane, seg = best
    # where the board meets another plane (its foot on the table) points near the line fit
    # both: each goes to the plane it is nearer, so the board's edge there is not biased
    for _ in range(3):
        if len(left.points) < 100:
            break
        extra, idx = left.segment_plane(search_m, 3, 500)
        if len(idx) < 50:
            break
        others.append(np.asarray(extra, float))
        left = left.select_by_index(idx, invert=True)
    # the board's points taken by a plane found earlier (its foot, in the table's band) come
    # back: every point within the band near the segment, then the nearer-plane rule
    c = seg.mean(0)
    _, _, vt = np.linalg.svd(seg - c, full_matrices=False)
    uv_seg = (seg - c) @ vt[:2].T
    lo, hi = uv_seg.min(0) - 0.015, uv_seg.max(0) + 0.015
    near = np.abs(pts @ plane[:3] + plane[3]) <= plane_threshold_m
    uv_all = (pts[near] - c) @ vt[:2].T
    seg = pts[near][np.all((uv_all >= lo) & (uv_all <= hi), axis=1)]
    mine = np.abs(seg @ plane[:3] + plane[3])
    for q in others:
        seg = seg[mine[: len(seg)] <= np.abs(seg @ q[:3] + q[3])]
        mine = np.abs(seg @ plane[:3] + plane[3])
    # the plane refitted to the board's points (least squares), then those within the band
    c = seg.mean(0)
    normal = np.linalg.svd(seg - c, full_matrices=False)[2][2]
    plane = np.append(normal, -normal @ c)
    seg = seg[np.abs(seg @ plane[:3] + plane[3]) <= plane_threshold_m]
    return _fit_model(seg, plane, board, model_tolerance_m, min_coverage, refine)


def _fit_model(
    seg: np.ndarray,
    plane: np.ndarray,
    board: BoardSpec,
    tol_m: float,
    min_coverage: float,
    refine: bool = True,
) -> BoardInDepth:
    import open3d as o3d

    model = _model(board)
    n = plane[:3] / np.linalg.norm(plane[:3])
    n = n if n @ seg.mean(0) > 0 else -n  # board z points away from the camera
    # area moments of the segment: each depth pixel covers z² / cos(incidence) / f² of the
    # surface, so weighting by that gives the centre and axes of the board's visible area
    # (a plain mean leans towards the nearer part, seen with more pixels)
    dist = np.linalg.norm(seg, axis=1)
    w = dist**2 / np.maximum(np.abs(seg @ n) / dist, 0.2)
    w /= w.sum()
    c = w @ seg
    q = seg - c
    q -= np.outer(q @ n, n)
    _, evecs = np.linalg.eigh((q * w[:, None]).T @ q)
    o = board.outline_m
    wide_x = (o[1, 0] - o[0, 0]) >= (o[2, 1] - o[1, 1])
    long_axis = evecs[:, 2]
    x = long_axis if wide_x else np.cross(n, long_axis)
    if x[0] < 0:
        x = -x  # board x towards the camera's +x
    y = np.cross(n, x)
    init = np.eye(4)
    init[:3, :3] = np.stack([x, y, n], 1)
    init[:3, 3] = c - init[:3, :3] @ board.center_m
    if refine:
        init = _fit_in_plane(seg, init, board)
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(model))
    dst = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(seg))
    reg = o3d.pipelines.registration
    crit = reg.ICPConvergenceCriteria(max_iteration=ICP_ITERATIONS if refine else 0)
    fit = reg.registration_icp(src, dst, tol_m, init, reg.TransformationEstimationPointToPoint(),
                               crit)  # fmt: skip
    pose = np.asarray(fit.transformation, float)
    placed = model @ pose[:3, :3].T + pose[:3, 3]
    tree = o3d.geometry.KDTreeFlann(dst)
    near = np.array([np.sqrt(tree.search_knn_vector_3d(p, 1)[2][0]) for p in placed])
    coverage = float((near <= tol_m).mean())
    if coverage < min_coverage:
        raise CalibrationError(
            f"the board model is covered by depth data on {100 * coverage:.1f} % of its area "
            f"(< {100 * min_coverage:.0f} %): the board is partly outside the depth image or "
            "occluded — move it fully into view"
        )
    bulbs = board.object_points() @ pose[:3, :3].T + pose[:3, 3]
    return BoardInDepth(pose, bulbs, plane, len(seg), float(fit.inlier_rmse), coverage)


def _fit_in_plane(seg: np.ndarray, init: np.ndarray, board: BoardSpec) -> np.ndarray:
    """Refine the board's in-plane pose (x, y, turn) so its outline matches the data.

    Two-sided, robust (soft-L1): data points outside the outline pull it over them; model
    points (the outline sampled) far from any data point push it back onto the data.
    """
    from scipy.optimize import least_squares
    from scipy.spatial import cKDTree

    rot, t = init[:3, :3], init[:3, 3]
    local = (seg - t) @ rot  # board frame of the initial placement
    xy = local[:, :2]
    tree = cKDTree(xy)
    o = board.outline_m
    lo, hi = o[0, :2], o[2, :2]
    model = _model(board)[:, :2]
    w_data, w_model = 1.0 / np.sqrt(len(xy)), 1.0 / np.sqrt(len(model))  # both sides count alike

    def residuals(p: np.ndarray) -> np.ndarray:
        c, s = np.cos(p[2]), np.sin(p[2])
        r = np.array([[c, -s], [s, c]])
        # data in the moved board frame
        d = (xy - p[:2]) @ r
        out = np.maximum(lo - d, 0) + np.maximum(d - hi, 0)
        m = model @ r.T + p[:2]
        gap, _ = tree.query(m)
        return np.concatenate([w_data * np.hypot(out[:, 0], out[:, 1]), w_model * gap])

    sol = least_squares(residuals, np.zeros(3), loss="linear", x_scale=[0.01, 0.01, 0.02])
    c, s = np.cos(sol.x[2]), np.sin(sol.x[2])
    move = np.eye(4)
    move[:2, :2] = [[c, -s], [s, c]]
    move[:2, 3] = sol.x[:2]
    return init @ move


def _pnp(obj: np.ndarray, img: np.ndarray, thermal: PinholeCamera, guess: np.ndarray | None):
    k, d = thermal.K, np.asarray(getattr(thermal.distortion, "coefficients", np.zeros(5)))
    if guess is None:
        ok, rv, tv = cv2.solvePnP(obj, img, k, d, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            ok, rv, tv = cv2.solvePnP(obj, img, k, d)
    else:
        rv, tv = cv2.Rodrigues(guess[:3, :3])[0], guess[:3, 3].reshape(3, 1).copy()
    rv, tv = cv2.solvePnPRefineLM(obj, img, k, d, rv, tv)
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(rv)[0]
    pose[:3, 3] = tv.ravel()
    proj, _ = cv2.projectPoints(obj, rv, tv, k, d)
    return pose, np.linalg.norm(proj.reshape(-1, 2) - img, axis=1)


def _angle(m: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(m[:3, :3]) - 1) / 2, -1.0, 1.0)))


def _reprojection(obj: np.ndarray, img: np.ndarray, thermal: PinholeCamera, pose: np.ndarray):
    p = obj @ pose[:3, :3].T + pose[:3, 3]
    return np.linalg.norm(thermal.project(p) - img, axis=1)


def calibrate_bulb_extrinsics(
    frames: list[tuple[int, np.ndarray, np.ndarray]],
    thermal: PinholeCamera,
    depth: PinholeCamera,
    board: BoardSpec,
    *,
    bbox_m: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None,
    plane_threshold_m: float = 0.006,
    model_tolerance_m: float = 0.012,
    iterations: int = 3,
    initial: np.ndarray | None = None,
    refine: bool = True,
) -> BulbExtrinsics:
    """``thermal_from_depth`` from frame pairs (index, thermal °C, depth metres) of the board.

    Frames whose board is not found (depth or thermal) are skipped and counted. ``initial``:
    a guess of ``thermal_from_depth`` (default: the identity — devices upright, looking the
    same way) that picks between the grid's two orders.

    Raises
    ------
    CalibrationError
        No frame gave both a depth fit and a thermal grid (the message lists why).
    """
    if board.kind not in ("circles", "acircles"):
        raise InvalidInputError(f"the bulb board is a circle grid, got {board}")
    obj_all, img_all, skipped, boards = [], [], [], []
    for index, thermal_c, depth_m in frames:
        try:
            fit = find_board_in_depth(depth_m, depth, board, bbox_m=bbox_m,
                                      plane_threshold_m=plane_threshold_m,
                                      model_tolerance_m=model_tolerance_m,
                                      refine=refine)  # fmt: skip
            det = detect_board(np.asarray(thermal_c, np.float32), board, source=f"frame {index}")
        except (CalibrationError, PatternNotFoundError) as exc:
            skipped.append((index, str(exc)))
            continue
        obj_all.append(fit.bulbs_depth)
        img_all.append(det.image_points)
        boards.append(fit)
    if not obj_all:
        why = "; ".join(f"frame {k}: {r}" for k, r in skipped[:3])
        raise CalibrationError(f"no frame gave the board in both images ({why})")
    # the grid looks the same turned by a half turn: both bulb orders fit the thermal image
    # equally well, with poses a half turn apart about the board's normal; the devices stand
    # upright side by side, so the order whose thermal_from_depth turns least (or is nearest
    # the guess) is the true one
    ref = np.eye(4) if initial is None else np.asarray(initial, float)
    first = [_pnp(o, img_all[0], thermal, None) for o in (obj_all[0], obj_all[0][::-1])]
    pose = min(first, key=lambda r: _angle(r[0] @ np.linalg.inv(ref)))[0]
    keep_obj: np.ndarray = np.zeros((0, 3))
    keep_img: np.ndarray = np.zeros((0, 2))
    outliers = 0
    for _ in range(max(iterations, 1)):
        objs, imgs = [], []
        for o, i in zip(obj_all, img_all, strict=True):
            errs = [_reprojection(cand, i, thermal, pose) for cand in (o, o[::-1])]
            objs.append(o if errs[0].mean() <= errs[1].mean() else o[::-1])
            imgs.append(i)
        obj, img = np.concatenate(objs), np.concatenate(imgs)
        pose, res = _pnp(obj, img, thermal, pose)
        rms = float(np.sqrt(np.mean(res**2)))
        good = res <= max(3 * rms, 0.05)
        outliers = int((~good).sum())
        keep_obj, keep_img = obj[good], img[good]
        pose, res = _pnp(keep_obj, keep_img, thermal, pose)
    rms = float(np.sqrt(np.mean(res**2)))
    return BulbExtrinsics(pose, rms, res, len(obj_all), skipped, outliers, boards)
