from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests import tolerances as tol
from thermokit import ThermokitError
from thermokit.mapping import (
    Trajectory,
    absolute_trajectory_error,
    align_umeyama,
    read_redwood_log,
    read_tum_trajectory,
    write_tum_trajectory,
)


def _poses(rng: np.random.Generator, n: int) -> np.ndarray:
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = Rotation.from_rotvec(rng.normal(0, 0.3, (n, 3))).as_matrix()
    out[:, :3, 3] = rng.normal(0, 1, (n, 3))
    return out


def test_tum_round_trip(tmp_path: Path, rng: np.random.Generator) -> None:
    traj = Trajectory(np.arange(5) * 0.1 + 100.0, _poses(rng, 5))
    back = read_tum_trajectory(write_tum_trajectory(tmp_path / "t.txt", traj))
    assert np.allclose(back.timestamps_s, traj.timestamps_s, atol=1e-6)
    assert np.allclose(back.world_from_cam, traj.world_from_cam, atol=tol.MAP_TRAJECTORY_IO_M * 10)


def test_tum_sorts_and_drops_duplicates(tmp_path: Path) -> None:
    p = tmp_path / "t.txt"
    p.write_text("# c\n2.0 1 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n2.0 5 0 0 0 0 0 1\n")
    t = read_tum_trajectory(p)
    assert t.timestamps_s.tolist() == [1.0, 2.0]
    assert t.positions_m[1, 0] == 1.0


def test_tum_bad_line(tmp_path: Path) -> None:
    p = tmp_path / "t.txt"
    p.write_text("1.0 0 0 0\n")
    with pytest.raises(ThermokitError, match="8 numbers"):
        read_tum_trajectory(p)


def test_redwood_log_bad_length(tmp_path: Path) -> None:
    p = tmp_path / "t.log"
    p.write_text("0 0 1\n1 0 0 0\n0 1 0 0\n")
    with pytest.raises(ThermokitError, match="multiple of 5"):
        read_redwood_log(p)


def test_trajectory_rejects_unsorted() -> None:
    with pytest.raises(ThermokitError, match="increase strictly"):
        Trajectory(np.array([1.0, 1.0]), np.tile(np.eye(4), (2, 1, 1)))


def test_umeyama_recovers_transform(rng: np.random.Generator) -> None:
    pts = rng.normal(size=(20, 3))
    truth = _poses(rng, 1)[0]
    moved = pts @ truth[:3, :3].T + truth[:3, 3]
    assert np.allclose(align_umeyama(pts, moved), truth, atol=tol.TRANSFORM_ATOL * 1e3)


def test_ate_known_offset(rng: np.random.Generator) -> None:
    ref_poses = _poses(rng, 6)
    ref = Trajectory(np.arange(6.0), ref_poses)
    # Expressed relative to the first frame, a 3 cm shift of frames 1..5 along the first
    # camera's x axis is an error of exactly 3 cm on 5 of 6 frames.
    est_poses = ref_poses.copy()
    shift = ref_poses[0][:3, :3] @ np.array([0.03, 0, 0])
    est_poses[1:, :3, 3] += shift
    ate = absolute_trajectory_error(Trajectory(np.arange(6.0), est_poses), ref)
    assert ate["max_m"] == pytest.approx(0.03, abs=1e-9)
    assert ate["rmse_m"] == pytest.approx(0.03 * np.sqrt(5 / 6), abs=1e-9)
    aligned = absolute_trajectory_error(Trajectory(np.arange(6.0), est_poses), ref, align=True)
    assert aligned["rmse_m"] < ate["rmse_m"]


def test_ate_needs_common_frames(rng: np.random.Generator) -> None:
    a = Trajectory(np.arange(3.0), _poses(rng, 3), np.array([0, 1, 2]))
    b = Trajectory(np.arange(3.0), _poses(rng, 3), np.array([7, 8, 9]))
    with pytest.raises(ThermokitError, match="share 0 frame"):
        absolute_trajectory_error(a, b)


def test_livingroom_log_matches_open3d_sample(shared_data: Path) -> None:
    folder = shared_data / "rgbd" / "livingroom1_micro"
    full = read_redwood_log(folder / "trajectory.log")
    sample = read_redwood_log(folder / "rgbd_sample_trajectory_0-4.log")
    assert len(full) == 211 and len(sample) == 5
    rel_full = [np.linalg.inv(full[0]) @ p for p in full[:5]]
    rel_sample = [np.linalg.inv(sample[0]) @ p for p in sample]
    err = max(
        np.linalg.norm(a[:3, 3] - b[:3, 3]) for a, b in zip(rel_full, rel_sample, strict=True)
    )
    assert err <= tol.MAP_REDWOOD_SAMPLE_M
