"""Box IoU, planar or on a cylinder (360° panorama whose columns wrap at ``wrap_width``)."""

from __future__ import annotations

import numpy as np

from thermokit._check import check_array, check_positive


def box_iou(
    a_xyxy: np.ndarray, b_xyxy: np.ndarray, *, wrap_width: float | None = None
) -> np.ndarray:
    """Pairwise intersection over union of two box sets.

    Parameters
    ----------
    a_xyxy : (N, 4) float, pixels
    b_xyxy : (M, 4) float, pixels
    wrap_width : float, optional
        Panorama width W in pixels. Boxes then live on a cylinder of circumference W: each
        ``b`` box is shifted by a multiple of W to the copy whose centre is nearest to the
        ``a`` box's centre before the overlap is measured, so boxes on both sides of the seam
        (or one box given with ``x2 > W``) overlap as they do on the panorama.

    Returns
    -------
    (N, M) float64
        IoU in [0, 1]; 0 for pairs where either box has zero area.
    """
    a = check_array(a_xyxy, "a_xyxy", (None, 4))
    b = check_array(b_xyxy, "b_xyxy", (None, 4))
    if wrap_width is not None:
        wrap_width = check_positive(wrap_width, "wrap_width")
    return iou_matrix(a, b, wrap_width)


def iou_matrix(a: np.ndarray, b: np.ndarray, wrap_width: float | None) -> np.ndarray:
    """:func:`box_iou` without input checks (internal hot path): (N, 4), (M, 4) float64."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    bx1, bx2 = b[:, 0], b[:, 2]
    if wrap_width is not None:
        a_cx = (a[:, 0] + a[:, 2]) * 0.5
        b_cx = (bx1 + bx2) * 0.5
        shift = np.round((a_cx[:, None] - b_cx) / wrap_width) * wrap_width
        bx1, bx2 = bx1 + shift, bx2 + shift
    iw = np.minimum(a[:, 2:3], bx2) - np.maximum(a[:, 0:1], bx1)
    ih = np.minimum(a[:, 3:4], b[:, 3]) - np.maximum(a[:, 1:2], b[:, 1])
    np.maximum(iw, 0.0, out=iw)
    np.maximum(ih, 0.0, out=ih)
    inter = iw * ih
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b - inter
    # union == 0 only when both boxes are empty; inter is 0 then too
    return inter / np.maximum(union, 1e-12)
