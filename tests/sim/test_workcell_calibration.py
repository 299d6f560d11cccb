"""The workcell's projector-calibration session: layout, truth, poses, realism."""

from __future__ import annotations

import numpy as np
import pytest

from tests.calib._projector_sim import POSES, session_root, workcell
from thermokit import InvalidInputError
from thermokit.calib._projector_session import gray_code_names
from thermokit.camera import load_transform
from thermokit.geometry import invert_transform
from thermokit.io import Recording
from thermokit.sim import simulate_workcell
from thermokit.sim._workcell_calibration import CALIB_BOARD, calibration_board_poses


@pytest.fixture(scope="module")
def session() -> Recording:
    return Recording.open(session_root() / "projector_calibration")


def _board_poses(rec: Recording) -> list[np.ndarray]:
    t = rec.groundtruth.table("board_poses")
    assert t is not None
    out = []
    for k in range(len(t["pose"])):
        m = np.eye(4)
        m[:3] = np.array([[t[f"m{i}{j}"][k] for j in range(4)] for i in range(3)])
        out.append(m)
    return out


def test_session_layout(session: Recording) -> None:
    md = session.metadata
    names = gray_code_names((1920, 1200))
    assert md["patterns"] == names and md["poses"] == POSES
    assert md["board"] == str(CALIB_BOARD)
    frames, _, _ = session.index("rgb")
    assert sorted(frames.tolist()) == list(range(POSES * len(names)))
    depth_frames, _, _ = session.index("depth")
    assert sorted(depth_frames.tolist()) == list(range(POSES))
    cell = workcell()
    rgb_from_depth = load_transform(session.folder / "calibration" / "rgb_from_depth.yaml")
    assert np.allclose(rgb_from_depth, invert_transform(cell.rig.rig_from_cam["rgb"]))


def test_board_is_seen_where_the_truth_says(session: Recording) -> None:
    cell = workcell()
    rgb = cell.cameras["rgb"]
    rgb_from_depth = invert_transform(cell.rig.rig_from_cam["rgb"])
    poses = _board_poses(session)
    n = len(gray_code_names((1920, 1200)))
    white = {f.frame_index // n: f.image.astype(float).mean(-1) for f in session.images("rgb")
             if f.frame_index % n == n - 2}  # fmt: skip
    black = {f.frame_index // n: f.image.astype(float).mean(-1) for f in session.images("rgb")
             if f.frame_index % n == n - 1}  # fmt: skip
    depth = {f.frame_index: f.image for f in session.images("depth")}
    obj = CALIB_BOARD.object_points()
    p = CALIB_BOARD.pitch_m
    for k, depth_from_board in enumerate(poses):
        # the middle of a white and of a black square (board frame), seen by the colour camera
        centres = np.array([[1.5 * p, 0.5 * p, 0], [0.5 * p, 0.5 * p, 0]])
        pts = centres @ depth_from_board[:3, :3].T + depth_from_board[:3, 3]
        uv = rgb.project(pts @ rgb_from_depth[:3, :3].T + rgb_from_depth[:3, 3])
        (u0, v0), (u1, v1) = np.rint(uv).astype(int)
        on_white = white[k][v0, u0] - black[k][v0, u0]
        on_black = white[k][v1, u1] - black[k][v1, u1]
        assert on_white > 100 and on_black < 20  # black squares reflect 4 % of the light
        # the depth camera sees the board at its true distance (centre of the pattern)
        c = obj.mean(0) @ depth_from_board[:3, :3].T + depth_from_board[:3, 3]
        du, dv = np.rint(cell.cameras["depth"].project(c[None])[0]).astype(int)
        patch = depth[k][dv - 2 : dv + 3, du - 2 : du + 3]
        assert abs(np.nanmedian(patch) - c[2]) < 0.01


def test_poses_are_varied(session: Recording) -> None:
    cell = workcell()
    poses = calibration_board_poses(cell, 8, np.random.default_rng(3))
    tilts, dists = [], []
    eye = cell.cell_from_cam["projector"][:3, 3]
    for m in poses:
        centre = m[:3, :3] @ CALIB_BOARD.center_m + m[:3, 3]
        view = (centre - eye) / np.linalg.norm(centre - eye)
        tilts.append(np.degrees(np.arccos(abs(m[:3, 2] @ view))))
        dists.append(np.linalg.norm(centre - eye))
    assert min(tilts) > 15 and max(tilts) < 60 and np.ptp(tilts) > 8
    assert np.ptp(dists) > 0.3 and min(dists) > 0.8 and max(dists) < 1.9
    # the corners cover much of the projector's image
    t = session.groundtruth.table("corners")
    assert t is not None
    assert np.ptp(t["u_projector"]) > 0.5 * 1920 and np.ptp(t["v_projector"]) > 0.4 * 1200


def test_rod_shadows_corners_from_the_projector(session: Recording) -> None:
    t = session.groundtruth.table("corners")
    assert t is not None
    unlit = t["lit"] == 0
    assert 0 < unlit.sum() < 10 and set(t["pose"][unlit]) == {1}  # the rod stands in pose 1


def test_projector_poses_checked(tmp_path) -> None:
    with pytest.raises(InvalidInputError, match="projector_poses"):
        simulate_workcell(tmp_path / "x", duration_s=0.05, projector_poses=-1)
    with pytest.raises(InvalidInputError, match="poses must be an int >= 1"):
        calibration_board_poses(workcell(), 0, np.random.default_rng(0))
