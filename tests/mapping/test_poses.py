from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests import tolerances as tol
from tests.mapping import _synth
from thermokit import ThermokitError
from thermokit.mapping import Trajectory, interpolate_poses


def _errors(method: str) -> tuple[float, float]:
    t, poses = _synth.trajectory(31, 1 / 30)  # 1 s of the hand-held path at 30 Hz
    t_q = np.arange(1, 24) / 25.0 + 0.003  # thermal frames at 25 Hz, off the depth grid
    _, dense = _synth.trajectory(1001, 1e-3)
    truth = dense[np.rint(t_q / 1e-3).astype(int)]
    # The truth at 1 ms steps: the query times are rounded to the grid, so compare at the grid.
    t_q = np.rint(t_q / 1e-3) * 1e-3
    out = interpolate_poses(Trajectory(t, poses), t_q, method=method)
    pos = np.linalg.norm(out[:, :3, 3] - truth[:, :3, 3], axis=1).max()
    rel = Rotation.from_matrix(np.transpose(out[:, :3, :3], (0, 2, 1)) @ truth[:, :3, :3])
    return float(pos), float(np.degrees(rel.magnitude()).max())


def test_spline_on_so3_matches_truth() -> None:
    pos, rot = _errors("spline")
    assert pos <= tol.MAP_SPLINE_POS_M
    assert rot <= tol.MAP_SPLINE_ROT_DEG


def test_spline_beats_linear_beats_nearest() -> None:
    spline, linear, nearest = _errors("spline"), _errors("linear"), _errors("nearest")
    assert spline[0] < linear[0] < nearest[0]
    assert spline[1] < linear[1] < nearest[1]


def test_rotations_stay_orthonormal() -> None:
    rng = np.random.default_rng(3)
    poses = np.tile(np.eye(4), (6, 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(np.cumsum(rng.normal(0, 0.4, (6, 3)), 0)).as_matrix()
    out = interpolate_poses(Trajectory(np.arange(6.0), poses), np.linspace(0, 5, 41))
    r = out[:, :3, :3]
    assert np.allclose(r @ np.transpose(r, (0, 2, 1)), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(r), 1.0)
    # The spline passes through the knots.
    assert np.allclose(out[::8], poses, atol=1e-9)


def test_outside_and_gaps() -> None:
    t = np.array([0.0, 0.1, 0.2, 1.0, 1.1])
    traj = Trajectory(t, np.tile(np.eye(4), (5, 1, 1)))
    with pytest.raises(ThermokitError, match="return_valid=True"):
        interpolate_poses(traj, np.array([2.0]))
    _, valid = interpolate_poses(
        traj, np.array([-1.0, 0.05, 0.5, 1.05]), max_gap_s=0.25, return_valid=True
    )
    assert valid.tolist() == [False, True, False, True]


def test_bad_arguments() -> None:
    traj = Trajectory(np.array([0.0]), np.eye(4)[None])
    with pytest.raises(ThermokitError, match="at least 2 poses"):
        interpolate_poses(traj, np.array([0.0]))
    with pytest.raises(ThermokitError, match="method must be"):
        interpolate_poses(traj, np.array([0.0]), method="cubic")
