"""Poses between RGB-D frames: a local cubic spline on SE(3), with linear and nearest baselines.

The thermal camera runs on its own clock and rate, so each thermal frame needs the rig pose at
its (de-jittered, offset-corrected) capture time, which falls between two tracked RGB-D frames.
``method="spline"`` fits, for the interval ``[t_i, t_i+1]`` that holds the query, a cubic
spline through the four neighbouring poses ``i-1 … i+2``: positions with
:class:`scipy.interpolate.CubicSpline`, orientations with
:class:`scipy.spatial.transform.RotationSpline` (a cubic spline of rotation vectors with
continuous angular rate — correct on SO(3): no quaternion-component blending, no
renormalisation). ``linear`` (lerp + slerp) and ``nearest`` are the ablation baselines.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from thermokit._errors import InvalidInputError
from thermokit.mapping._trajectory import Trajectory

POSE_METHODS = ("spline", "linear", "nearest")


def interpolate_poses(
    trajectory: Trajectory,
    times_s: np.ndarray,
    *,
    method: str = "spline",
    max_gap_s: float | None = None,
    return_valid: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Camera poses at arbitrary times.

    Parameters
    ----------
    trajectory : Trajectory
        Tracked poses (≥ 2), strictly increasing timestamps.
    times_s : (M,) float64, seconds on the trajectory's clock
    method : {"spline", "linear", "nearest"}
    max_gap_s : float or None
        A query whose bracketing poses are more than this apart (tracking lost in between) is
        invalid. None: no limit.
    return_valid : bool
        False: raise for a query outside the trajectory's time span or in a gap. True: return
        ``(poses, valid)`` with NaN poses where invalid.

    Returns
    -------
    poses : (M, 4, 4) float64 ``world_from_cam``
    valid : (M,) bool, only with ``return_valid=True``

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(5.0)
    >>> poses = np.tile(np.eye(4), (5, 1, 1)); poses[:, 0, 3] = t ** 2
    >>> out = interpolate_poses(Trajectory(t, poses), np.array([1.5]))
    >>> round(float(out[0, 0, 3]), 6)  # a cubic reproduces the parabola exactly
    2.25
    """
    if method not in POSE_METHODS:
        raise InvalidInputError(f"method must be one of {', '.join(POSE_METHODS)}, got {method!r}")
    t_query = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(t_query)):
        raise InvalidInputError("times_s must be finite")
    n = len(trajectory)
    if n < 2:
        raise InvalidInputError(
            f"need at least 2 poses to interpolate, the trajectory has {n}: check that tracking "
            "succeeded"
        )
    t = trajectory.timestamps_s
    out = np.full((len(t_query), 4, 4), np.nan)
    inside = (t_query >= t[0]) & (t_query <= t[-1])
    seg = np.clip(np.searchsorted(t, t_query, side="right") - 1, 0, n - 2)
    valid = inside.copy()
    if max_gap_s is not None:
        valid &= (t[seg + 1] - t[seg]) <= max_gap_s
    if not return_valid and not np.all(valid):
        bad = int(np.count_nonzero(~valid))
        raise InvalidInputError(
            f"{bad} of {len(t_query)} times lie outside the trajectory [{t[0]:.3f}, {t[-1]:.3f}] s "
            "or in a tracking gap: pass return_valid=True to get a mask instead"
        )
    poses = trajectory.world_from_cam
    rots = Rotation.from_matrix(poses[:, :3, :3])
    pos = poses[:, :3, 3]
    if method == "nearest":
        near = np.where(np.abs(t_query - t[seg]) <= np.abs(t[seg + 1] - t_query), seg, seg + 1)
        out[valid] = poses[near[valid]]
    elif method == "linear":
        q = np.flatnonzero(valid)
        if len(q):
            out[q, :3, :3] = Slerp(t, rots)(t_query[q]).as_matrix()
            s, w = seg[q], (t_query[q] - t[seg[q]]) / (t[seg[q] + 1] - t[seg[q]])
            out[q, :3, 3] = (1 - w)[:, None] * pos[s] + w[:, None] * pos[s + 1]
            out[q, 3] = (0, 0, 0, 1)
    else:
        for i in np.unique(seg[valid]):
            q = np.flatnonzero(valid & (seg == i))
            lo, hi = max(0, i - 1), min(n, i + 3)
            tw = t[lo:hi]
            out[q, :3, :3] = RotationSpline(tw, rots[lo:hi])(t_query[q]).as_matrix()
            if len(tw) >= 3:
                out[q, :3, 3] = CubicSpline(tw, pos[lo:hi], bc_type="not-a-knot")(t_query[q])
            else:
                w = (t_query[q] - tw[0]) / (tw[1] - tw[0])
                out[q, :3, 3] = (1 - w)[:, None] * pos[lo] + w[:, None] * pos[lo + 1]
            out[q, 3] = (0, 0, 0, 1)
    return (out, valid) if return_valid else out
