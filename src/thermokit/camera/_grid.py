"""Pixel grids shared by every camera model."""

from __future__ import annotations

import numpy as np


def pixel_grid(resolution_wh: tuple[int, int]) -> np.ndarray:
    """All pixel centres of a (width, height) image: (H·W, 2) float64 ``uv``, row-major."""
    w, h = resolution_wh
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    return np.stack([u.ravel(), v.ravel()], axis=1)
