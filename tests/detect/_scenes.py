"""Synthetic thermal scenes for the detector tests (seeded; ground truth known by construction)."""

from __future__ import annotations

import numpy as np


def person_scene(
    rng: np.random.Generator,
    people: list[tuple[float, float, float]],
    *,
    shape: tuple[int, int] = (240, 320),
    background_c: float = 18.0,
    noise_c: float = 0.3,
    body_c: float = 31.0,
    wrap: bool = False,
) -> tuple[np.ndarray, list[tuple[int, int, int, int]]]:
    """A °C image with upright people: an elliptic body plus a warmer head.

    Parameters
    ----------
    people : list of (u, v_bottom, height)
        Column of the body axis, row of the feet, height in pixels.
    wrap : bool
        Column distances are cyclic (360° panorama): a person at u near W is cut by the seam.

    Returns
    -------
    image : (H, W) float32 °C
    boxes : list of (col0, row0, col1, row1) inclusive pixel ranges of each silhouette, with
        ``col0`` in [0, W) and ``col1`` possibly >= W for a person cut by the seam.
    """
    h_img, w_img = shape
    rows, cols = np.mgrid[0:h_img, 0:w_img]
    image = background_c + rng.normal(0.0, noise_c, shape)
    boxes = []
    for u, v_bottom, height in people:
        du = cols - u
        if wrap:
            du = (du + w_img / 2) % w_img - w_img / 2
        body_h = 0.8 * height
        v_body = v_bottom - body_h / 2
        body = (du / (0.16 * height)) ** 2 + ((rows - v_body) / (body_h / 2)) ** 2 < 1
        v_head = v_bottom - body_h - 0.09 * height
        head = (du / (0.09 * height)) ** 2 + ((rows - v_head) / (0.11 * height)) ** 2 < 1
        silhouette = body | head
        image[body] = body_c + rng.normal(0.0, 0.3, int(body.sum()))
        image[head] = body_c + 3.0 + rng.normal(0.0, 0.3, int(head.sum()))
        r = np.flatnonzero(silhouette.any(axis=1))
        c_rel = np.flatnonzero(silhouette.any(axis=0))
        if wrap and c_rel.size and c_rel[0] == 0 and c_rel[-1] == w_img - 1:
            # cut by the seam: the left part continues beyond the right edge
            gap = np.flatnonzero(np.diff(c_rel) > 1)
            left_end = c_rel[gap[0]]
            right_start = c_rel[gap[0] + 1]
            boxes.append((int(right_start), int(r[0]), int(left_end + w_img), int(r[-1])))
        else:
            boxes.append((int(c_rel[0]), int(r[0]), int(c_rel[-1]), int(r[-1])))
    return image.astype(np.float32), boxes


def xyxy_of(box: tuple[int, int, int, int]) -> np.ndarray:
    """Inclusive pixel ranges -> pixel-edge ``xyxy`` (centre-of-pixel origin)."""
    c0, r0, c1, r1 = box
    return np.array([c0 - 0.5, r0 - 0.5, c1 + 0.5, r1 + 0.5])
