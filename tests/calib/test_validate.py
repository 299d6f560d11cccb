"""Geometric validation of detections and the canonical board order."""

from __future__ import annotations

import numpy as np
import pytest

from tests.calib._drawn import random_pose
from tests.tolerances import VALIDATION_SCORE_MAX
from thermokit.boards import BoardSpec
from thermokit.calib import board_symmetries, canonical_order, validate_detection
from thermokit.calib._validate import (
    MIN_SPACING_PX,
    _apply,
    _dlt,
    _lattice,
    _local_fits,
    lattice_continues,
)
from thermokit.geometry import apply_transform, transform_from_rvec_tvec
from thermokit.sim import panotherm_camera

BOARDS = {
    "acircles:4x11:20mm": (0.2, 0.5),
    "circles:5x6:40mm": (0.4, 0.9),
    "chess:9x6:25mm": (0.25, 0.6),
    "mask:6x4:20mm": (0.2, 0.5),
}


def _exact_views(spec: str, n: int, seed: int = 0) -> tuple[BoardSpec, list[np.ndarray]]:
    board = BoardSpec.parse(spec)
    cam = panotherm_camera()
    rng = np.random.default_rng(seed)
    views = []
    while len(views) < n:
        pose = random_pose(cam, board, rng, distance_m=BOARDS[spec], max_tilt_deg=50)
        uv = cam.project(apply_transform(pose, board.object_points()))
        d = np.linalg.norm(uv[:, None] - uv[None], axis=2)
        np.fill_diagonal(d, np.inf)
        if d.min() >= 2 * MIN_SPACING_PX:  # resolvable views only (tiny ones: own test)
            views.append(uv)
    return board, views


@pytest.mark.parametrize("spec", list(BOARDS))
def test_correct_detections_pass_through_a_strongly_distorting_lens(spec: str) -> None:
    """105° HFOV, k1 = −0.4, tilts up to 50°: exact and 0.1 px noisy points pass."""
    board, views = _exact_views(spec, 24)
    rng = np.random.default_rng(1)
    for uv in views:
        exact = validate_detection(board, uv)
        assert exact.problem() is None
        assert exact.local_score <= 0.5 * VALIDATION_SCORE_MAX
        assert not exact.folded
        noisy = validate_detection(board, uv + rng.normal(0, 0.1, uv.shape))
        assert noisy.problem() is None, noisy.problem()


@pytest.mark.parametrize("spec", list(BOARDS))
def test_wrong_grids_are_rejected(spec: str) -> None:
    board, views = _exact_views(spec, 6, seed=2)
    for uv in views:
        nn = np.linalg.norm(uv[:, None] - uv[None], axis=2)
        np.fill_diagonal(nn, np.inf)
        spacing = float(np.median(nn.min(axis=1)))
        # two neighbouring points swapped (a mis-ordered row)
        swapped = uv.copy()
        swapped[[5, 6]] = swapped[[6, 5]]
        assert validate_detection(board, swapped).problem() is not None
        # a clutter blob taken for a circle: one point a third of the spacing off
        moved = uv.copy()
        moved[len(uv) // 2] += [0.35 * spacing, 0.0]
        why = validate_detection(board, moved).problem()
        assert why is not None and "local-homography" in why
        # a row shifted by one point (OpenCV returning a grid with a wrapped row)
        shifted = uv.copy()
        cols = board.pattern_size[0]
        shifted[:cols] = np.roll(shifted[:cols], 1, axis=0)
        assert validate_detection(board, shifted).problem() is not None


def test_duplicate_points_and_tiny_boards() -> None:
    board, (uv,) = _exact_views("circles:5x6:40mm", 1)
    dup = uv.copy()
    dup[3] = dup[4]
    assert "px apart" in validate_detection(board, dup).problem()
    tiny = (uv - uv.mean(axis=0)) * 0.05 + uv.mean(axis=0)
    assert "bring the board closer" in validate_detection(board, tiny).problem()


@pytest.mark.parametrize(("spec", "accepted"), [("chess:9x6:25mm", True),
                                               ("circles:5x6:40mm", False)])  # fmt: skip
def test_checkerboard_corners_may_be_closer_than_circles(spec: str, accepted: bool) -> None:
    """Saddle points 1.8 px apart are still located; circles that close are not.

    1.8 px: a checkerboard in the narrow overlap of two PanoTherm cameras.
    """
    board, (uv,) = _exact_views(spec, 1)
    d = np.linalg.norm(uv[:, None] - uv[None], axis=2)
    np.fill_diagonal(d, np.inf)
    small = (uv - uv.mean(axis=0)) * (1.8 / d.min()) + uv.mean(axis=0)
    scores = validate_detection(board, small)
    assert scores.min_spacing_px == pytest.approx(1.8)
    if accepted:
        assert scores.problem() is None and scores.spacing_limit_px < MIN_SPACING_PX
    else:
        assert "px apart" in str(scores.problem())


def test_global_homography_residual_is_large_for_distorted_correct_views() -> None:
    """Why the checks are local: a global fit leaves pixels of residual on good views."""
    board, views = _exact_views("chess:9x6:25mm", 20)
    worst = max(validate_detection(board, uv).global_residual_px for uv in views)
    assert worst > 0.5
    assert all(validate_detection(board, uv).problem() is None for uv in views)


def test_symmetry_groups() -> None:
    # the group maps the point set onto itself; sizes worked out by hand
    assert len(board_symmetries(BoardSpec.parse("acircles:4x11:20mm"))) == 2  # id, mirror y
    assert len(board_symmetries(BoardSpec.parse("circles:5x6:40mm"))) == 4  # rectangle
    assert len(board_symmetries(BoardSpec.parse("circles:5x5:40mm"))) == 8  # square
    assert len(board_symmetries(BoardSpec.parse("mask:6x4:20mm"))) == 4
    for spec in ("acircles:4x11:20mm", "circles:5x5:40mm"):
        board = BoardSpec.parse(spec)
        obj = board.object_points()
        for perm in board_symmetries(board):
            assert sorted(perm.tolist()) == list(range(board.n_points))
            moved = obj[perm]
            assert {tuple(np.round(p, 9)) for p in moved} == {tuple(np.round(p, 9)) for p in obj}


@pytest.mark.parametrize("spec", list(BOARDS))
def test_canonical_order_undoes_detector_symmetries(spec: str) -> None:
    """Whatever symmetric order a detector returns, the canonical order is the true one.

    For front-facing boards with little roll, as random_pose draws them.
    """
    board, views = _exact_views(spec, 5, seed=3)
    for uv in views:
        for perm in board_symmetries(board):
            reordered = np.empty_like(uv)
            reordered[perm] = uv  # what a detector returns in another symmetric order
            np.testing.assert_array_equal(canonical_order(board, reordered), uv)


def test_lattice_continues() -> None:
    grid = np.stack(np.meshgrid(np.arange(5.0) * 10, np.arange(4.0) * 10), axis=-1)  # (4, 5, 2)
    assert lattice_continues(grid, np.zeros((0, 2)), asymmetric=False) is None
    extra_col = np.stack([np.full(4, 50.0), np.arange(4.0) * 10], axis=1)
    why = lattice_continues(grid, extra_col, asymmetric=False)
    assert why is not None and "right edge" in why
    scattered = np.array([[50.0, 3.0], [-20.0, 55.0], [100.0, 100.0]])
    assert lattice_continues(grid, scattered, asymmetric=False) is None


@pytest.mark.parametrize("spec", list(BOARDS))
def test_local_fits_at_once_equal_one_fit_per_neighbourhood(spec: str) -> None:
    """The stacked local homographies reproduce one DLT per neighbourhood.

    Also for a grid with a displaced point and a degenerate, collinear one.
    """
    board, [uv] = _exact_views(spec, 1, seed=5)
    obj = board.object_points()[:, :2] / board.pitch_m
    lat = _lattice(board)
    moved = uv.copy()
    moved[3] += 2.0
    for pts in (uv, moved, uv * [1.0, 0.0]):
        for idx in lat.stacks:
            fit = _local_fits(obj, pts, idx)
            for k, hood in enumerate(idx):
                h = _dlt(obj[hood], pts[hood])
                if h is None or not fit["valid"][k]:
                    assert h is None or not np.all(np.isfinite(_apply(h, obj[hood])))
                    continue
                res = np.linalg.norm(_apply(h, obj[hood]) - pts[hood], axis=1)
                np.testing.assert_allclose(fit["res"][k], res, rtol=1e-9, atol=1e-9)
    assert sum(len(s) for s in lat.stacks) == len(lat.neighbourhoods)


# Close mask boards (0.2–0.6 m) in the image corners, poses from the simulated
# mask:6x4:40mm calibration recordings: exact projections through the true lens, which the
# local homographies cannot follow (local score 1.05–1.32).
CLOSE_CORNER_MASKS = [
    ((0.1691, -1.2639, 0.2302), (-0.1663, -0.0893, 0.1932)),
    ((0.0387, 0.819, 0.3217), (0.0783, -0.3911, 0.5945)),
    ((0.0951, 0.619, -0.1415), (-0.1058, -0.014, 0.4749)),
]


@pytest.mark.parametrize(("rvec", "tvec"), CLOSE_CORNER_MASKS)
def test_a_marginal_rejection_says_what_to_do_and_a_farther_board_passes(
    rvec: tuple[float, ...], tvec: tuple[float, ...]
) -> None:
    """A known limit of the check, stated to the user: a correct close board in a corner.

    Such a board can score just above the limit; the message says to take it farther, and that
    works.
    """
    board = BoardSpec.parse("mask:6x4:40mm")
    cam = panotherm_camera()
    pose = transform_from_rvec_tvec(np.array(rvec), np.array(tvec))
    uv = cam.project(apply_transform(pose, board.object_points()))
    why = validate_detection(board, uv).problem()
    assert why is not None and "take it a little farther away" in why
    swapped = uv.copy()
    swapped[[5, 6]] = swapped[[6, 5]]
    assert "wrong or mis-ordered" in str(validate_detection(board, swapped).problem())
    farther = pose.copy()
    farther[:3, 3] *= 1.4  # the same view direction, 1.4× the distance
    uv_far = cam.project(apply_transform(farther, board.object_points()))
    assert cam.in_image(uv_far, 2.0).all()
    assert validate_detection(board, uv_far).problem() is None
