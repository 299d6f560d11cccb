"""The mask detector's blurred-quadrilateral model (thermokit.calib._detect_mask).

Exact for corners of any angle, with a Jacobian that matches the model.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from thermokit.calib import _detect_mask

#: Sub-pixel sampling of the drawn holes (each sample anti-aliased), and the lens blur
#: applied at that resolution (a continuous Gaussian, integrated over each pixel as a sensor
#: does).
SUPERSAMPLE = 8
PSF_SIGMA_PX = 0.5
#: Hole corners of a noise-free drawing, fitted from 0.2 px off: the model is exact up to
#: the drawing's own sampling (measured 0.002–0.005 px; the right-angle product model it
#: replaced was 0.11–0.16 px off on the oblique grids).
EXACT_CORNER_PX = 0.015


def _draw(quads: list[np.ndarray], shape: tuple[int, int]) -> np.ndarray:
    """Warm quadrilateral holes (corners clockwise in the image) on a cooler plate."""
    h, w = shape
    s = SUPERSAMPLE
    ys, xs = np.mgrid[0 : h * s, 0 : w * s]
    x, y = (xs + 0.5) / s - 0.5, (ys + 0.5) / s - 0.5
    cover = np.zeros(x.shape)
    for q in quads:
        inside = np.ones(x.shape)
        for k in range(4):  # each sample's share inside the side: edges are not quantised
            p, r = q[k], q[(k + 1) % 4]
            dist = ((r[0] - p[0]) * (y - p[1]) - (r[1] - p[1]) * (x - p[0])) / np.hypot(*(r - p))
            inside *= np.clip(0.5 + dist * s, 0.0, 1.0)
        cover = np.maximum(cover, inside)
    fine = (21.0 + 19.0 * cover).astype(np.float32)
    fine = cv2.GaussianBlur(fine, (0, 0), PSF_SIGMA_PX * s)
    return fine.reshape(h, s, w, s).mean(axis=(1, 3)).astype(np.float64)


def _oblique_holes(shear: float, side_px: float) -> tuple[np.ndarray, np.ndarray]:
    """A 2 × 2 hole grid seen obliquely: the frame and the (4, 4, 2) true corner grid.

    The corners are of 90° ± the shear's angle.
    """
    m = np.array([[1.0, shear], [0.0, 0.85]])
    unit = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64) * side_px
    quads, grid = [], np.zeros((4, 4, 2))
    slots = ((0, 0), (0, 1), (1, 1), (1, 0))
    for b in range(2):
        for a in range(2):
            q = (unit + np.array([2 * side_px * a, 2 * side_px * b])) @ m.T + [12.3, 10.7]
            quads.append(q)
            for v, (i, j) in enumerate(slots):
                grid[2 * b + i, 2 * a + j] = q[v]
    size = int(np.ceil(grid.max())) + 12
    return _draw(quads, (size, size)), grid


@pytest.mark.parametrize("shear", [0.0, 0.6, -0.45])
def test_hole_corners_of_any_angle_are_exact(shear: float) -> None:
    """Right-angled and 60°/120° corners (an oblique board) are found where they are."""
    image, truth = _oblique_holes(shear, 7.0)
    start = truth + np.random.default_rng(3).normal(0.0, 0.2, truth.shape)
    refined = _detect_mask.refine_hole_corners(image, start)
    assert refined is not None
    err = np.linalg.norm(refined - truth, axis=-1)
    assert err.max() <= EXACT_CORNER_PX, err.max()


@pytest.mark.parametrize("exact", [True, False])
def test_model_jacobian_matches_the_model(exact: bool) -> None:
    """The analytic derivatives agree with central differences.

    Derivatives by side angles, also through the corners' correlations, offsets, levels, blur,
    curvatures; for the exact model and the first pass's product of edge profiles.
    """
    rng = np.random.default_rng(0)
    quads = np.array([[[-3, -3], [3.5, -2.5], [3, 3.2], [-2.8, 2.6]]] * 3, dtype=np.float64)
    quads += rng.normal(0.0, 0.4, quads.shape)
    theta, c = _detect_mask._lines_from_quads(quads)
    params = np.c_[theta, c, np.full(3, 20.0), np.full(3, 35.0), np.full(3, np.log(0.7)),
                   rng.normal(0.0, 0.02, (3, 4))]  # fmt: skip
    xy = rng.uniform(-5.0, 5.0, (400, 2))
    hole = rng.integers(0, 3, 400)
    _, jac = _detect_mask._model(params, xy, hole, jacobian=True, exact_corners=exact)
    step = 1e-6
    for j in range(params.shape[1]):
        up, down = params.copy(), params.copy()
        up[:, j] += step
        down[:, j] -= step
        numeric = (
            _detect_mask._model(up, xy, hole, exact_corners=exact)
            - _detect_mask._model(down, xy, hole, exact_corners=exact)
        ) / (2 * step)
        np.testing.assert_allclose(jac[:, j], numeric, atol=1e-5 * max(1.0, np.abs(numeric).max()))
