"""Circle centres measured again once the lens is known.

The centroid windows of :func:`~thermokit.calib._detect_circles.refine_centres` are shaped
by each circle's local board → image map, fitted to its neighbouring centres: at the grid's
corner near an image corner that fit misjudges the circle's image (its long axis by up to a
quarter, on the PanoTherm lens), the window cuts the circle, and its centroid stays near the
blob detector's estimate — 0.1–0.25 px off, at the very points that pin the lens down in the
image corners. After a first calibration the map is known: the derivative of the projection
at each circle. :func:`remeasured_views` measures the centroid views again over windows
shaped by it; the calibration is then solved again on them. Views of small circles (under
2 px radius, Gaussian spot fits at detection) are measured by centroids too when there is
room between the circles: the spot fits carry only ~0.8 of a circle's perspective bias,
which its correction assumes whole, and the known map now shapes a window that fits.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from thermokit.calib._circle_bias import CIRCLE_KINDS
from thermokit.calib._detect_circles import (
    BLUR_MARGIN_PX,
    SPOT_RADIUS_PX,
    circle_radii_px,
    remeasure_centres,
)
from thermokit.calib._detection import BoardDetection
from thermokit.calib._validate import validate_detection
from thermokit.camera import PinholeCamera
from thermokit.geometry import apply_transform

#: circles smaller than SPOT_RADIUS_PX are measured again when this many blur margins fit
#: between neighbouring edges. Chosen on the simulated recordings: 1.5 and 2 leave the
#: crowded acircles board as it was (1 makes it worse), 1.5 gains most on circles:5x6:50mm
MIN_CLEARANCE_MARGINS = 1.5
#: board-plane step for the projection's derivative, metres
_STEP_M = 1e-4


def projection_jacobians(
    camera: PinholeCamera, cam_from_board: np.ndarray, points_m: np.ndarray
) -> np.ndarray:
    """d(u, v) / d(x, y) of board points (N, 3) on the board plane: (N, 2, 2) pixels per metre.

    By central differences.
    """
    cols = []
    for axis in (0, 1):
        step = np.zeros(3)
        step[axis] = _STEP_M
        hi = camera.project(apply_transform(cam_from_board, points_m + step))
        lo = camera.project(apply_transform(cam_from_board, points_m - step))
        cols.append((hi - lo) / (2 * _STEP_M))
    return np.stack(cols, axis=2)


def remeasured_views(
    detections: Sequence[BoardDetection],
    used: Sequence[BoardDetection],
    cam_from_board: Sequence[np.ndarray],
    camera: PinholeCamera,
) -> list[BoardDetection] | None:
    """``detections`` with a calibration's centroid-measured circle views measured again.

    The views are those the calibration used (``used``, matched by ``source``, with their poses
    ``cam_from_board``); see the module docstring. None when none could be (other boards, no
    frames kept, sources not unique, spot-fitted views only).
    """
    if not detections or detections[0].board.kind not in CIRCLE_KINDS:
        return None
    sources = [d.source for d in detections]
    if len(set(sources)) != len(sources):
        return None
    pose = {v.source: p for v, p in zip(used, cam_from_board, strict=True)}
    out, changed = [], 0
    for det in detections:
        p = pose.get(det.source)
        if (
            p is None
            or det.image is None
            or not det.method.endswith("+refined")
            or not _measurable(det)
        ):
            out.append(det)
            continue
        affines = projection_jacobians(camera, p, det.object_points)
        bright = det.preprocessing.endswith("-inverted")
        uv = remeasure_centres(det.image, det.image_points, det.board, affines, bright=bright)
        scores = validate_detection(det.board, uv)
        if not np.all(np.isfinite(uv)) or scores.problem() is not None:
            out.append(det)
            continue
        out.append(dataclasses.replace(det, image_points=uv, scores=scores,
                                       method=f"{det.method}+remeasured"))  # fmt: skip
        changed += 1
    return out if changed else None


def _measurable(det: BoardDetection) -> bool:
    """Whether a view's circles are measured by centroids once the lens is known.

    Circles of :data:`SPOT_RADIUS_PX` or more (measured so already), and smaller ones with room
    between them: at least :data:`MIN_CLEARANCE_MARGINS` × the blur's reach
    (:data:`BLUR_MARGIN_PX`) from edge to edge. Crowded ones keep their Gaussian spot fits,
    which subtract the neighbours.
    """
    radius, gap = (float(np.median(x)) for x in circle_radii_px(det.image_points, det.board))
    return radius >= SPOT_RADIUS_PX or gap - 2 * radius >= MIN_CLEARANCE_MARGINS * BLUR_MARGIN_PX
