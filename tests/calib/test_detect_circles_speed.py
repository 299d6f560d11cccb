"""The missed-blob search gives exactly what it gave before it was made fast.

The references below are the search as it was (every candidate's ring gathered and sorted):
the shipped :func:`missed_blobs` drops the peaks that cannot pass before ranking their rings
and selects the ring's upper quartile without a full sort, which must not change any result.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from thermokit.calib._detect_circles import (
    _MISSED_CONTRAST,
    _MISSED_NN,
    _RING_NN,
    _lattice_scale,
    _ring_contrast,
    missed_blobs,
)


def _ring_contrast_reference(
    dark: np.ndarray, rc: np.ndarray, r_in: float, r_out: float
) -> np.ndarray:
    h, w = dark.shape
    half = int(np.ceil(r_out))
    offs = np.arange(-half, half + 1)
    dy, dx = (a.ravel() for a in np.meshgrid(offs, offs, indexing="ij"))
    r = np.hypot(dy, dx)
    sel = (r >= r_in) & (r <= r_out)
    yy, xx = rc[:, :1] + dy[sel][None], rc[:, 1:] + dx[sel][None]
    inside = (yy >= 0) & (yy < h) & (xx >= 0) & (xx < w)
    ring = np.where(inside, dark[np.clip(yy, 0, h - 1), np.clip(xx, 0, w - 1)], np.inf)
    n = inside.sum(axis=1)
    bg = np.sort(ring, axis=1)[np.arange(len(rc)), (3 * np.maximum(n - 1, 0)) // 4]
    return np.where(n >= 3, dark[rc[:, 0], rc[:, 1]] - bg, 0.0)


def _missed_blobs_reference(u8: np.ndarray, points: np.ndarray, spacing: np.ndarray) -> np.ndarray:
    h, w = u8.shape
    dark = 255.0 - u8.astype(np.float64)
    s = float(np.median(spacing))
    r_in, r_out = _RING_NN[0] * s, max(_RING_NN[1] * s, _RING_NN[0] * s + 1.0)
    border = int(np.ceil(r_in))
    reach = _MISSED_NN[1] * float(spacing.max()) + 1.0
    x0, y0 = (max(int(v), border) for v in np.floor(points.min(axis=0) - reach))
    x1, y1 = np.ceil(points.max(axis=0) + reach).astype(int) + 1
    x1, y1 = min(int(x1), w - border), min(int(y1), h - border)
    if x1 <= x0 or y1 <= y0:
        return np.zeros((0, 2))
    box = dark[y0 - 1 : y1 + 1, x0 - 1 : x1 + 1]
    peak = (box >= cv2.dilate(box, np.ones((3, 3), np.uint8)))[1:-1, 1:-1]
    rows, cols = np.nonzero(peak)
    if len(rows) == 0:
        return np.zeros((0, 2))
    rows, cols = rows + y0, cols + x0
    xy = np.stack([cols, rows], axis=1).astype(np.float64)
    d, j = cKDTree(points).query(xy)
    near = (d > _MISSED_NN[0] * spacing[j]) & (d < _MISSED_NN[1] * spacing[j])
    if not near.any():
        return np.zeros((0, 2))
    own = np.clip(np.rint(points[:, ::-1]).astype(int), 0, [h - 1, w - 1])
    ref = float(np.median(_ring_contrast_reference(dark, own, r_in, r_out)))
    rc = np.stack([rows[near], cols[near]], axis=1)
    contrast = _ring_contrast_reference(dark, rc, r_in, r_out)
    return xy[near][contrast >= _MISSED_CONTRAST * max(ref, 1.0)]


def _spot_board(
    shape: tuple[int, int], step_px: float, sigma_px: float, noise: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) uint8 dark spots on a grey, noisy, shaded background, and the spot centres."""
    rng = np.random.default_rng(seed)
    h, w = shape
    n_x, n_y = int(0.6 * w / step_px), int(0.6 * h / step_px)
    gx, gy = np.meshgrid(np.arange(n_x) * step_px, np.arange(n_y) * step_px)
    centres = np.stack([gx.ravel(), gy.ravel()], axis=1) + rng.uniform(0.1, 0.3, 2) * [w, h]
    centres += rng.normal(0, 0.2, centres.shape)
    yy, xx = np.mgrid[:h, :w].astype(np.float64)
    dark = np.zeros(shape)
    for cx, cy in centres:
        x0, x1 = int(max(cx - 5 * sigma_px, 0)), int(min(cx + 5 * sigma_px + 1, w))
        y0, y1 = int(max(cy - 5 * sigma_px, 0)), int(min(cy + 5 * sigma_px + 1, h))
        dark[y0:y1, x0:x1] += np.exp(
            -0.5 * ((xx[y0:y1, x0:x1] - cx) ** 2 + (yy[y0:y1, x0:x1] - cy) ** 2) / sigma_px**2
        )
    grey = 190.0 - 150.0 * np.clip(dark, 0, 1) + 20.0 * xx / w + rng.normal(0, noise, shape)
    return np.clip(grey, 0, 255).astype(np.uint8), centres


@pytest.mark.parametrize("r_in, r_out", [(1.35, 2.35), (4.1, 6.9), (13.0, 21.7)])
def test_ring_contrast_is_unchanged(r_in: float, r_out: float) -> None:
    """Every pixel of a noisy image, the border rows and columns included."""
    rng = np.random.default_rng(3)
    dark = np.rint(rng.normal(100, 30, (60, 80)).clip(0, 255))
    rc = np.stack(np.nonzero(np.ones_like(dark, dtype=bool)), axis=1)
    np.testing.assert_array_equal(
        _ring_contrast(dark, rc, r_in, r_out), _ring_contrast_reference(dark, rc, r_in, r_out)
    )


@pytest.mark.parametrize(
    "shape, step_px, sigma_px, noise, seed",
    [
        ((40, 40), 3.2, 0.8, 0.0, 0),  # a dense grid of 2-px spots
        ((240, 320), 9.0, 2.0, 2.0, 1),
        ((512, 640), 22.0, 5.0, 3.0, 2),  # a 640×512 frame: large circles, noise, shading
        ((512, 640), 16.0, 3.5, 6.0, 3),
    ],
)
def test_missed_blobs_are_unchanged(
    shape: tuple[int, int], step_px: float, sigma_px: float, noise: float, seed: int
) -> None:
    """The same peaks, bit for bit, with circles missing and with none missing."""
    u8, centres = _spot_board(shape, step_px, sigma_px, noise, seed)
    rng = np.random.default_rng(seed)
    seen = np.delete(centres, rng.choice(len(centres), 3, replace=False), axis=0)
    for points in (seen, centres):
        spacing = _lattice_scale(points)
        new, ref = missed_blobs(u8, points, spacing), _missed_blobs_reference(u8, points, spacing)
        assert new.shape == ref.shape
        np.testing.assert_array_equal(new, ref)
    assert len(missed_blobs(u8, seen, _lattice_scale(seen))) >= 3  # the test sees real peaks
