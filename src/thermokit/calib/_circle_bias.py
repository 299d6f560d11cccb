"""Perspective and lens bias of circle centres.

The detectors measure a circle by the centroid of its image (:mod:`._detect_circles`). A
tilted circle images to an ellipse whose centre is *not* the image of the circle's centre,
and a wide lens bends that ellipse further (the half nearer the image centre is stretched
more). On a close, tilted board near the edge of the PanoTherm lens the two together move the
centroid by up to ~2 px: far more than the detector noise, and systematic, so a calibration
trusts it and bends the distortion to explain it.

The bias is a function of the geometry alone, so once a calibration has estimated the camera
and each board pose it can be predicted: the rim of every circle is projected through the
camera model and the centroid of the projected outline (the shoelace formula over
:data:`RIM_SAMPLES` rim points) is compared with the projection of the centre. The
calibrations subtract it from the measured centres and solve again (Heikkilä 2000 treats the
perspective part analytically; the lens part is the reason to project the rim instead).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from thermokit.boards import BoardSpec
from thermokit.camera import PinholeCamera

#: Board kinds whose points are circle centres.
CIRCLE_KINDS = ("acircles", "circles")
#: Points on each circle's rim; the polygon's centroid matches the curve's to ~1e-4 px.
RIM_SAMPLES = 48


@lru_cache(maxsize=16)
def _rims(board: BoardSpec) -> np.ndarray:
    """(N · RIM_SAMPLES, 3) rim points of every circle, board frame."""
    t = np.linspace(0.0, 2 * np.pi, RIM_SAMPLES, endpoint=False)
    rim = 0.5 * board.feature_diameter_m * np.stack([np.cos(t), np.sin(t), 0 * t], 1)
    return (board.object_points()[:, None, :] + rim[None]).reshape(-1, 3)


def circle_centre_bias_px(
    camera: PinholeCamera, cam_from_board: np.ndarray, board: BoardSpec
) -> np.ndarray:
    """How far each circle's image centroid lies from the image of its centre.

    Parameters
    ----------
    camera : the camera (any distortion model of :class:`PinholeCamera`).
    cam_from_board : (4, 4) board pose in the camera frame.
    board : a circle board (:data:`CIRCLE_KINDS`).

    Returns
    -------
    (N, 2) float64 pixels, ``centroid − projected centre`` in board point order; zero for a
    circle whose rim does not project (behind the camera, outside the lens model).
    """
    if board.kind not in CIRCLE_KINDS:
        raise ValueError(f"{board} has no circles")
    m = np.asarray(cam_from_board, dtype=np.float64)
    n = board.n_points
    centre, ok_c = camera.project(board.object_points() @ m[:3, :3].T + m[:3, 3],
                                  return_valid=True)  # fmt: skip
    uv, ok = camera.project(_rims(board) @ m[:3, :3].T + m[:3, 3], return_valid=True)
    uv, ok = uv.reshape(n, RIM_SAMPLES, 2), ok.reshape(n, RIM_SAMPLES).all(axis=1) & ok_c
    x, y = uv[..., 0] - centre[:, None, 0], uv[..., 1] - centre[:, None, 1]  # well-conditioned
    x1, y1 = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    cross = x * y1 - x1 * y
    area = cross.sum(axis=1) / 2
    ok &= np.abs(area) > 1e-9
    safe = np.where(ok, area, 1.0)
    bias = np.stack([((x + x1) * cross).sum(axis=1), ((y + y1) * cross).sum(axis=1)], 1)
    bias /= 6 * safe[:, None]
    bias[~ok] = 0.0
    return bias
