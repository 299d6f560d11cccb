"""The faster circle-board paths give what the slower ones give.

* the fast detection path (blobs only, both polarities first) and the full search find the
  same points on the views both find, and the fast path loses no view;
* the all-circles-at-once centroid measurement equals the per-circle loop it replaced
  (kept below as the reference);
* the lattice completion that keeps each support's homography equals the one that fits
  every prediction again (reference below);
* the radtan5 multi-start that ranks short solves and polishes the best ends where the
  multi-start run to convergence from every start ends (reference below).

Images are ray-cast by ``tests/calib/_drawn.py``, views and lattices from known geometry.
"""

from __future__ import annotations

import contextlib

import cv2
import numpy as np
import pytest

from tests.calib._drawn import random_pose, render_board
from thermokit.boards import BoardSpec
from thermokit.calib import _detection, detect_board, find_board
from thermokit.calib import _intrinsics as intr
from thermokit.calib._detect_circles import (
    _AREA_LEVEL,
    _CENTROID_ITERATIONS,
    _COMPLETE_SUPPORT,
    _COMPLETE_TOLERANCE,
    _DIAGONALS,
    _FLOOR_LEVEL,
    _MAX_SHIFT_PX,
    _MAX_SHIFT_REL,
    _SIZE_SLACK,
    _STEPS,
    AREA_MIN_RADIUS_PX,
    BLUR_MARGIN_PX,
    _centroids,
    _complete,
    find_circle_grid,
    local_affines,
)
from thermokit.calib._detection import BoardDetection
from thermokit.calib._preprocess import _noise_sigma, preprocess
from thermokit.camera import PinholeCamera, RadTanDistortion
from thermokit.geometry import apply_transform
from thermokit.sim import PANOTHERM_DISTORTION, PANOTHERM_HFOV_DEG, panotherm_camera

CAMERA = panotherm_camera()  # 320×256
#: the benchmark's camera: the PanoTherm lens at 640×512
CAMERA_640 = PinholeCamera.from_hfov(
    (640, 512), PANOTHERM_HFOV_DEG, RadTanDistortion(PANOTHERM_DISTORTION)
)
COLD = {"board_level": 7400.0, "feature_level": 6200.0}


def _views(camera, spec, n, seed, distance_m, **levels):
    board = BoardSpec.parse(spec)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        pose = random_pose(camera, board, rng, distance_m=distance_m, max_tilt_deg=40)
        out.append(render_board(camera, board, pose, rng, **levels))
    return board, out


CASES = [
    (CAMERA, "acircles:4x11:20mm", (0.25, 0.45), {}),
    (CAMERA, "circles:5x6:40mm", (0.45, 0.8), COLD),
    pytest.param(CAMERA_640, "acircles:4x11:30mm", (0.35, 0.7), {}, marks=pytest.mark.slow),
]


@pytest.mark.parametrize("camera, spec, distance_m, levels", CASES)
def test_fast_and_full_paths_give_the_same_points(
    camera, spec, distance_m, levels, monkeypatch
) -> None:
    board, views = _views(camera, spec, 6, 11, distance_m, **levels)
    both = 0
    for image, _ in views:
        for name in ("stretch", "stretch-inverted"):
            u8 = preprocess(image, name)
            fast = find_circle_grid(u8, board, fast=True)
            full = find_circle_grid(u8, board)
            assert fast is None or full is not None  # the full search finds what the fast one does
            if fast is not None and full is not None:
                np.testing.assert_array_equal(fast[0], full[0])
                both += 1
    assert both >= 3  # the fast path finds boards here: the comparison is not empty
    with_fast = [find_board(im, board) for im, _ in views]
    monkeypatch.setattr(_detection, "_FAST_DETECTORS", {})
    full_only = [find_board(im, board) for im, _ in views]
    for a, b in zip(with_fast, full_only, strict=True):
        assert isinstance(a, BoardDetection) or not isinstance(b, BoardDetection)  # none lost
        if isinstance(a, BoardDetection) and isinstance(b, BoardDetection):
            assert a.preprocessing == b.preprocessing
            np.testing.assert_array_equal(a.image_points, b.image_points)


def test_the_full_search_runs_when_the_fast_path_finds_nothing(monkeypatch) -> None:
    """With blobs-only search disabled in effect (no fast grid), the full chain still finds it."""
    board, views = _views(CAMERA, "acircles:4x11:20mm", 2, 3, (0.25, 0.4))
    monkeypatch.setattr(_detection, "_FAST_DETECTORS", {"acircles": lambda *a: None})
    for image, uv_true in views:
        det = detect_board(image, board)
        assert np.sqrt(np.mean(np.sum((det.image_points - uv_true) ** 2, axis=1))) < 0.3


# ------------------------------------------------------------------------- centroids
def _centroids_reference(img, uv, board, affines=None):
    """The per-circle loop the vectorised :func:`_centroids` replaced."""
    out = uv.copy()
    h, w = img.shape
    affines = local_affines(uv, board) if affines is None else affines
    obj = board.object_points()[:, :2]
    d = np.linalg.norm(obj[:, None] - obj[None], axis=2)
    np.fill_diagonal(d, np.inf)
    gap = d.min(axis=1)
    rad = board.feature_diameter_m / 2
    for k in range(len(uv)):
        a = affines[k]
        if not np.all(np.isfinite(a)) or abs(np.linalg.det(a)) < 1e-9:
            continue
        a_inv = np.linalg.inv(a)
        per_px = float(np.linalg.norm(a_inv, 2))
        r_img = rad * np.sqrt(abs(np.linalg.det(a)))
        large = r_img >= AREA_MIN_RADIUS_PX
        inner = rad * (1 + _SIZE_SLACK) if large else rad
        reach = inner + max(0.4 * rad, 3 * BLUR_MARGIN_PX * per_px)
        half = np.abs(a).sum(axis=1) * min(reach + BLUR_MARGIN_PX * per_px, gap[k])
        half_disk = np.abs(a).sum(axis=1) * (rad + BLUR_MARGIN_PX * per_px)
        c = out[k].copy()
        for _ in range(_CENTROID_ITERATIONS):
            if np.any(c - half_disk < 0) or np.any(c + half_disk > [w - 1, h - 1]):
                break
            x0, x1 = max(int(np.floor(c[0] - half[0])), 0), min(int(np.ceil(c[0] + half[0])) + 1, w)
            y0, y1 = max(int(np.floor(c[1] - half[1])), 0), min(int(np.ceil(c[1] + half[1])) + 1, h)
            patch = img[y0:y1, x0:x1]
            yy, xx = np.mgrid[y0:y1, x0:x1]
            off = np.stack([xx - c[0], yy - c[1]], axis=-1)
            q = off @ a_inv.T
            rho = np.hypot(q[..., 0], q[..., 1])
            margin = BLUR_MARGIN_PX * rho / np.maximum(np.hypot(off[..., 0], off[..., 1]), 1e-9)
            disk = rho < inner + margin
            ring = ~disk & (rho <= np.minimum(reach + margin, gap[k] - rad - margin))
            if ring.sum() < 4 or disk.sum() < 3:
                break
            contrast = patch[disk] - np.median(patch[ring])
            peak = np.percentile(contrast, 95)
            if peak <= 0:
                break
            if large:
                weight = np.clip((contrast - _FLOOR_LEVEL * peak)
                                 / ((_AREA_LEVEL - _FLOOR_LEVEL) * peak), 0.0, 1.0)  # fmt: skip
            else:
                weight = np.clip(contrast, 0.0, None)
            new = np.array([(weight * xx[disk]).sum(), (weight * yy[disk]).sum()]) / weight.sum()
            moved = np.linalg.norm(new - c)
            c = new
            if moved < 1e-3:
                break
        if np.linalg.norm(c - uv[k]) <= max(_MAX_SHIFT_PX, _MAX_SHIFT_REL * r_img):
            out[k] = c
    return out


@pytest.mark.parametrize(
    "camera, spec, distance_m",
    [
        (CAMERA, "circles:5x6:40mm", (0.45, 0.8)),  # 2–4 px radius: contrast weights
        (CAMERA, "circles:5x6:40mm", (0.2, 0.3)),  # ≥ 4 px: soft-area weights
        pytest.param(CAMERA_640, "acircles:4x11:30mm", (0.3, 0.6), marks=pytest.mark.slow),
    ],
)
def test_vectorised_centroids_equal_the_per_circle_loop(camera, spec, distance_m) -> None:
    board, views = _views(camera, spec, 4, 5, distance_m)
    rng = np.random.default_rng(8)
    for image, uv_true in views:
        img = image.astype(np.float64)
        start = uv_true + rng.normal(0, 0.3, uv_true.shape)  # a blob detector's centres
        for affines in (None, local_affines(uv_true, board)):
            new = _centroids(img, start, board, affines)
            ref = _centroids_reference(img, start, board, affines)
            np.testing.assert_allclose(new, ref, rtol=0, atol=1e-9)
            assert np.abs(new - start).max() > 0.05  # the circles were measured, not kept
    # a circle cut by the image border keeps its start, as in the loop
    image, uv_true = views[0]
    shifted = uv_true - uv_true.min(axis=0) + [0.5, 0.5]
    new = _centroids(image.astype(np.float64), shifted, board)
    ref = _centroids_reference(image.astype(np.float64), shifted, board)
    np.testing.assert_allclose(new, ref, rtol=0, atol=1e-9)


# ------------------------------------------------------------------------ completion
def _complete_once_reference(points, label, free, moves) -> bool:
    sites = np.array(list(label.keys()), dtype=np.float64)
    index = np.array(list(label.values()))
    known = set(label)
    targets = {(a + da, b + db) for a, b in known for da, db in moves} - known
    added = False
    for target in sorted(targets):
        if not free:
            break
        t = np.array(target, dtype=np.float64)
        near = np.argsort(np.linalg.norm(sites - t, axis=1))[:_COMPLETE_SUPPORT]
        src, dst = sites[near], points[index[near]]
        if np.linalg.matrix_rank(src - src.mean(axis=0)) < 2:
            continue
        hom, _ = cv2.findHomography(src, dst, 0)
        if hom is None:
            continue
        q = hom @ np.r_[t, 1.0]
        if abs(q[2]) < 1e-12:
            continue
        pred = q[:2] / q[2]
        step = float(np.linalg.norm(pred - dst[0]))
        free_idx = np.array(sorted(free))
        dist = np.linalg.norm(points[free_idx] - pred, axis=1)
        j = int(np.argmin(dist))
        if dist[j] <= _COMPLETE_TOLERANCE * step:
            label[target] = int(free_idx[j])
            free.discard(int(free_idx[j]))
            added = True
    return added


def _complete_reference(points, label):
    if len(label) < _COMPLETE_SUPPORT:
        return label
    label = dict(label)
    free = set(range(len(points))) - set(label.values())
    while free:
        added = False
        for moves in (_STEPS, _DIAGONALS):
            added = _complete_once_reference(points, label, free, moves)
            if added:
                break
        if not added:
            break
    return label


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_completion_with_kept_homographies_equals_refitting_each(seed: int) -> None:
    """A distorted, foreshortened lattice with clutter, a quarter of it labelled to start."""
    rng = np.random.default_rng(seed)
    cam = CAMERA_640
    board = BoardSpec.parse("circles:7x6:40mm")
    pose = random_pose(cam, board, rng, distance_m=(0.3, 0.4), max_tilt_deg=45)
    grid = np.rint(board.object_points()[:, :2] / board.pitch_m).astype(int)
    pts = cam.project(apply_transform(pose, board.object_points()))
    pts = pts + rng.normal(0, 0.2, pts.shape)
    clutter = rng.uniform(pts.min(axis=0) - 20, pts.max(axis=0) + 20, (25, 2))
    points = np.vstack([pts, clutter])
    order = rng.permutation(len(points))
    points = points[order]
    where = np.argsort(order)  # board point k is points[where[k]]
    start = {(int(a), int(b)): int(where[k]) for k, (a, b) in enumerate(grid)
             if a <= 2 and b <= 2}  # fmt: skip
    new = _complete(points, start)
    ref = _complete_reference(points, start)
    assert new == ref
    assert len(new) > len(start) + 10  # the completion did the work


# ------------------------------------------------------------------------ multi-start
def _radtan5_reference(obj, img, size):
    w, h = size
    candidates = []
    starts = [None] + [np.array([[f * w, 0, (w - 1) / 2], [0, f * w, (h - 1) / 2], [0, 0, 1.0]])
                       for f in intr._FOCAL_STARTS]  # fmt: skip
    for k0 in starts:
        with contextlib.suppress(cv2.error):
            candidates.append(intr._staged(obj, img, size, k0, 0))
    with contextlib.suppress(cv2.error):
        candidates.append(intr._pinhole(obj, img, size, 0))
    return min(candidates, key=lambda c: c.rms)


@pytest.mark.parametrize("seed", [0, 1])
def test_short_multistart_ends_where_the_converged_one_does(seed: int) -> None:
    rng = np.random.default_rng(seed)
    board = BoardSpec.parse("acircles:4x11:30mm")
    obj, img = [], []
    for _ in range(12):
        pose = random_pose(CAMERA_640, board, rng, distance_m=(0.3, 0.7), max_tilt_deg=40)
        uv = CAMERA_640.project(apply_transform(pose, board.object_points()))
        obj.append(board.object_points())
        img.append(uv + rng.normal(0, 0.05, uv.shape))
    size = CAMERA_640.resolution_wh
    new = intr._radtan5(obj, img, size, None)
    ref = _radtan5_reference(obj, img, size)
    np.testing.assert_allclose(new.k, ref.k, rtol=1e-6)
    np.testing.assert_allclose(new.dist[:5], ref.dist[:5], rtol=0, atol=1e-5)
    assert new.rms <= ref.rms * (1 + 1e-6)
    assert abs(new.k[0, 0] - CAMERA_640.fx) < 0.01 * CAMERA_640.fx  # the true minimum


# ------------------------------------------------------------------------------- noise
@pytest.mark.parametrize("dtype, low, high", [(np.uint8, 0, 256), (np.uint16, 0, 65536),
                                              (np.int16, -3000, 3000)])  # fmt: skip
@pytest.mark.parametrize("shape", [(512, 640), (17, 16), (16, 17), (3, 2)])
def test_integer_noise_median_from_the_histogram_equals_np_median(dtype, low, high, shape):
    rng = np.random.default_rng(4)
    image = rng.integers(low, high, shape).astype(dtype)
    diffs = np.abs(np.diff(image.astype(np.float64), axis=1))
    assert _noise_sigma(image) == 1.4826 * float(np.median(diffs)) / np.sqrt(2.0)
    assert _noise_sigma(image.astype(np.float32)) == _noise_sigma(image)
