"""Comparing two camera models over the whole image."""

from __future__ import annotations

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.calib._uncertainty import grid_uv
from thermokit.camera import PinholeCamera


def reprojection_difference_px(
    camera: PinholeCamera, reference: PinholeCamera, *, step_px: float = 4.0
) -> np.ndarray:
    """How far apart two intrinsic models put the same rays, over a dense pixel grid.

    Every grid pixel of ``reference`` is unprojected by ``reference`` and projected again by
    ``camera``; the distance to the pixel is the difference (0 for identical models). This
    compares the whole lens model (focal length, principal point and distortion together),
    which parameter errors alone do not: a focal-length error can be compensated by k1.

    Parameters
    ----------
    camera : the estimated camera.
    reference : the reference (true) camera, same resolution.
    step_px : grid spacing, pixels (the grid includes the image's outermost pixel centres).

    Returns
    -------
    (M,) float64 pixel distances; NaN where a ray falls outside ``camera``'s model.
    """
    if camera.resolution_wh != reference.resolution_wh:
        raise InvalidInputError(
            f"cameras of different resolution: {camera.resolution_wh} vs {reference.resolution_wh}"
        )
    uu, vv = np.meshgrid(*grid_uv(reference.resolution_wh, step_px))
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    rays, ok = reference.unproject(uv, return_valid=True)
    out = np.full(len(uv), np.nan)
    proj, ok2 = camera.project(np.where(ok[:, None], rays, [0.0, 0.0, 1.0]), return_valid=True)
    good = ok & ok2
    out[good] = np.linalg.norm(proj[good] - uv[good], axis=1)
    return out
