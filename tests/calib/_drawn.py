"""Board images drawn for the detector tests (independent of the code under test).

Each image is ray-cast: every pixel of a 4× supersampled copy of the camera is unprojected
through the *true* lens model, intersected with the board plane and coloured by the board's
analytic pattern (circles, squares, holes); the supersampled image is box-filtered down
(``cv2.INTER_AREA``), blurred like a thermal lens and given sensor noise. The true image
points are the board's object points projected by the same true camera, so a detector is
judged against geometry it never saw.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from thermokit.boards import BoardSpec
from thermokit.camera import PinholeCamera
from thermokit.geometry import apply_transform, invert_transform, transform_from

SUPERSAMPLE = 4


def _fine_rays(camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    """Unit rays (H·s·W·s, 3) of the supersampled pixel centres, and their validity."""
    key = (
        camera.K.tobytes(),
        camera.resolution_wh,
        camera.distortion.kind,
        np.asarray(camera.distortion.coefficients).tobytes(),
    )
    return _fine_rays_cached(key, camera)


_RAYS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _fine_rays_cached(key: tuple, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    if key in _RAYS:
        return _RAYS[key]
    s = SUPERSAMPLE
    w, h = camera.resolution_wh
    # exact rays on a 1-px grid with a 1-px border, bilinearly interpolated to the fine grid
    # (the lens mapping is smooth: the interpolation error is far below 0.01 px)
    uu, vv = np.meshgrid(np.arange(-1.0, w + 1.0), np.arange(-1.0, h + 1.0))
    coarse = np.stack([uu.ravel(), vv.ravel()], axis=1)
    rays_c, valid_c = camera.unproject(coarse, return_valid=True)
    xy_c = np.where(valid_c[:, None], rays_c[:, :2] / rays_c[:, 2:3], np.nan)
    fu = ((np.arange(w * s) + 0.5) / s - 0.5) + 1.0  # coarse-map column of each fine pixel
    fv = ((np.arange(h * s) + 0.5) / s - 0.5) + 1.0
    map_u, map_v = (m.astype(np.float32) for m in np.meshgrid(fu, fv))
    planes = [
        cv2.remap(
            xy_c[:, k].reshape(h + 2, w + 2).astype(np.float32), map_u, map_v, cv2.INTER_LINEAR
        ).ravel()
        for k in range(2)
    ]
    xy = np.stack(planes, axis=1).astype(np.float64)
    valid = np.all(np.isfinite(xy), axis=1)
    rays = np.concatenate([np.nan_to_num(xy), np.ones((len(xy), 1))], axis=1)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    if len(_RAYS) > 8:
        _RAYS.clear()
    _RAYS[key] = (rays, valid)
    return _RAYS[key]


def _pattern_mask(board: BoardSpec, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(on_board, feature) boolean masks for board-frame points (M, 2) metres, and circle distances.

    The circle distance is each point's squared distance to the nearest circle centre over the
    squared radius (circle boards; zeros otherwise).
    """
    x0, y0, x1, y1 = board.outline_m[[0, 2], :2].ravel()
    on_board = (xy_m[:, 0] >= x0) & (xy_m[:, 0] <= x1) & (xy_m[:, 1] >= y0) & (xy_m[:, 1] <= y1)
    p = board.pitch_m
    feature = np.zeros(len(xy_m), dtype=bool)
    q = np.zeros(len(xy_m))
    if board.kind in ("circles", "acircles"):
        centres = board.object_points()[:, :2]
        rad2 = (board.feature_diameter_m / 2) ** 2
        idx = np.nonzero(on_board)[0]
        pts = xy_m[idx]
        best = np.full(len(pts), np.inf)
        for c in centres:
            best = np.minimum(best, ((pts - c) ** 2).sum(axis=1))
        feature[idx] = best <= rad2
        q[idx] = best / rad2
    elif board.kind == "chess":
        ix = np.floor(xy_m[:, 0] / p)
        iy = np.floor(xy_m[:, 1] / p)
        inside = (ix >= -1) & (ix <= board.cols - 1) & (iy >= -1) & (iy <= board.rows - 1)
        feature = inside & ((ix + iy) % 2 == 0)  # dark square at [-p, 0]^2
    else:  # mask: holes [2a, 2a+1] x [2b, 2b+1] pitches
        ix = np.floor(xy_m[:, 0] / p)
        iy = np.floor(xy_m[:, 1] / p)
        feature = (
            (ix >= 0)
            & (ix < 2 * board.cols)
            & (iy >= 0)
            & (iy < 2 * board.rows)
            & (ix % 2 == 0)
            & (iy % 2 == 0)
        )
    return on_board, feature & on_board, q


def render_board(
    camera: PinholeCamera,
    board: BoardSpec,
    cam_from_board: np.ndarray,
    rng: np.random.Generator,
    *,
    background: float = 7000.0,
    board_level: float = 6600.0,
    feature_level: float = 7800.0,
    blur_sigma_px: float = 0.6,
    noise_counts: float = 15.0,
    gradient_counts: float = 300.0,
    dome: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast one view of ``board``.

    Circle features are ``dome`` × their contrast cooler at the rim than at the centre.

    Returns
    -------
    image : (H, W) uint16 raw counts
    uv_true : (N, 2) float64 pixels, the true projections of ``board.object_points()``
    """
    s = SUPERSAMPLE
    w, h = camera.resolution_wh
    rays, valid = _fine_rays(camera)
    board_from_cam = invert_transform(cam_from_board)
    origin = board_from_cam[:3, 3]
    dirs = rays @ board_from_cam[:3, :3].T
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = -origin[2] / dirs[:, 2]
    hit = valid & np.isfinite(lam) & (lam > 0)
    xy = origin[:2] + np.where(hit, lam, 0.0)[:, None] * dirs[:, :2]
    on_board, feature, q = _pattern_mask(board, xy)
    on_board &= hit
    feature &= hit
    fine = np.full(len(rays), background, dtype=np.float64)
    fine[on_board] = board_level
    # a dome (a bulb, a hole unevenly heated): warmest at the centre, on the board plane
    fine[feature] = board_level + (feature_level - board_level) * (1 - dome * q[feature])
    image = cv2.resize(fine.reshape(h * s, w * s), (w, h), interpolation=cv2.INTER_AREA)
    ramp = np.linspace(-0.5, 0.5, w)[None, :] * gradient_counts
    image = image + np.where(image == background, ramp, 0.0)
    if blur_sigma_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), blur_sigma_px)
    image = image + rng.normal(0.0, noise_counts, image.shape)
    uv_true = camera.project(apply_transform(cam_from_board, board.object_points()))
    return np.clip(np.rint(image), 0, 65535).astype(np.uint16), uv_true


def random_pose(
    camera: PinholeCamera,
    board: BoardSpec,
    rng: np.random.Generator,
    *,
    distance_m: tuple[float, float],
    max_tilt_deg: float = 40.0,
    margin_px: float = 6.0,
    tries: int = 2000,
) -> np.ndarray:
    """A ``cam_from_board`` with the whole physical board inside the image, facing the camera.

    The board centre is placed on the ray of a uniformly drawn pixel, at a uniformly drawn
    distance, tilted up to ``max_tilt_deg`` about its x and y axes and rolled up to 15°.
    """
    corners4 = board.outline_m
    t = np.linspace(0.0, 1.0, 9)[:, None]
    outline = np.concatenate(
        [corners4[k] + t * (corners4[(k + 1) % 4] - corners4[k]) for k in range(4)]
    )
    centre = board.center_m
    for _ in range(tries):
        uv = rng.uniform([0.15 * camera.width, 0.15 * camera.height],
                         [0.85 * camera.width, 0.85 * camera.height])  # fmt: skip
        ray = camera.unproject(uv[None])[0]
        angles = rng.uniform(-1, 1, 3) * [max_tilt_deg, max_tilt_deg, 15.0]
        rot = Rotation.from_euler("xyz", angles, degrees=True).as_matrix()
        pos = ray * rng.uniform(*distance_m)
        cam_from_board = transform_from(rot, pos - rot @ centre)
        corners = apply_transform(cam_from_board, outline)
        uv_c, ok = camera.project(corners, return_valid=True)
        if ok.all() and camera.in_image(uv_c, margin_px).all():
            return cam_from_board
    raise RuntimeError("no board pose fits in the image: reduce the board or the distance")
