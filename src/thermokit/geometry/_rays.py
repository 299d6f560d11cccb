"""Ray–plane intersection."""

from __future__ import annotations

import numpy as np

from thermokit._check import check_array, check_points
from thermokit._errors import InvalidInputError


def intersect_rays_plane(
    origins: object,
    directions: object,
    plane_normal: object,
    plane_offset: float,
    *,
    min_cos: float = 1e-9,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intersect rays ``o + s·d`` with the plane ``n · p = offset``.

    Parameters
    ----------
    origins : (N, 3) float64, metres (or (3,) for one origin shared by all rays)
    directions : (N, 3) float64, any length (not normalised here)
    plane_normal : (3,) float64, non-zero
    plane_offset : float, metres; the ground plane z = 0 is ``normal (0, 0, 1), offset 0``
    min_cos : rays whose |n̂ · d̂| is below this are treated as parallel

    Returns
    -------
    points : (N, 3) float64, metres; NaN where there is no forward hit
    s : (N,) float64 ray parameter (distance along d in units of |d|); NaN where invalid
    valid : (N,) bool, the ray meets the plane in front of its origin (s > 0)
    """
    d = check_points(directions, "directions", 3)
    o = np.asarray(origins, dtype=np.float64)
    o = (
        check_array(o, "origins", (3,))[None, :].repeat(len(d), 0)
        if o.ndim == 1
        else check_points(o, "origins", 3)
    )
    if len(o) != len(d):
        raise InvalidInputError(f"origins has {len(o)} rows but directions has {len(d)}")
    n = check_array(plane_normal, "plane_normal", (3,))
    n_norm = float(np.linalg.norm(n))
    if n_norm == 0:
        raise InvalidInputError("plane_normal must be non-zero")
    n = n / n_norm
    offset = float(plane_offset) / n_norm
    denom = d @ n
    d_norm = np.linalg.norm(d, axis=1)
    parallel = np.abs(denom) <= min_cos * np.maximum(d_norm, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (offset - o @ n) / np.where(parallel, 1.0, denom)
    valid = ~parallel & (s > 0)
    s = np.where(valid, s, np.nan)
    return o + s[:, None] * d, s, valid
