"""Projector calibration: Gray-code decoding, local homographies, the calibration, bad input."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from tests import tolerances as tol
from tests.calib._projector_sim import session_root, workcell
from thermokit import CalibrationError, InvalidInputError, ThermokitIOError
from thermokit.boards import BoardSpec
from thermokit.calib import calibrate_projector, open_session, save_projector_calibration
from thermokit.calib._projector import detect_corners, solve_projector
from thermokit.calib._projector_decode import decode_view, global_homography_corners
from thermokit.calib._projector_session import exposure_problem, gray_code_names
from thermokit.camera import PinholeCamera, load, load_transform
from thermokit.geometry import invert_transform
from thermokit.io import Recording


def _angle_deg(m: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(m[:3, :3]) - 1) / 2, -1, 1))))


def _truth_corners(session, pose: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = session.recording.groundtruth.table("corners")
    sel = t["pose"] == pose
    return (np.c_[t["u_rgb"][sel], t["v_rgb"][sel]],
            np.c_[t["u_projector"][sel], t["v_projector"][sel]], t["lit"][sel] > 0)  # fmt: skip


def test_local_homographies_put_corners_on_the_true_projector_pixel() -> None:
    session = open_session(session_root())
    session.poses = session.poses[:2]
    local, glob = [], []
    for pose in session.iter_poses():
        cam_uv, proj_uv, lit = _truth_corners(session, pose.index)
        view = decode_view(pose, cam_uv, session.board.cols, session.projector_wh)
        assert view.valid[lit].mean() > 0.9  # lit corners decode
        local.append(np.linalg.norm(view.projector_uv - proj_uv, axis=1)[view.valid])
        glob.append(np.linalg.norm(global_homography_corners(view) - proj_uv, axis=1)[view.valid])
    err, base = np.concatenate(local), np.concatenate(glob)
    # a camera pixel spans ~8 projector pixels here: the fit still lands within a fraction
    assert np.median(err) < tol.PROJECTOR_CORNER_MEDIAN_PX
    assert np.median(err) < np.median(base)  # one homography per view is bent by the lenses


def test_calibration_small_session_against_truth(tmp_path) -> None:
    session = open_session(session_root())
    result = calibrate_projector(session)
    cell = workcell()
    truth = cell.cameras["projector"]
    p_from_d = invert_transform(cell.rig.rig_from_cam["projector"])
    assert result.projector.resolution_wh == (1920, 1200)
    focal = result.projector.K[0, 0]
    assert focal == pytest.approx(truth.K[0, 0], rel=tol.PROJECTOR_SMALL_FOCAL_REL)
    assert result.projector_from_depth is not None
    err = result.projector_from_depth @ invert_transform(p_from_d)
    assert _angle_deg(err) < tol.PROJECTOR_SMALL_ROTATION_DEG
    assert np.linalg.norm(err[:3, 3]) < tol.PROJECTOR_SMALL_TRANSLATION_M
    assert len(result.views) == 4 and not result.skipped
    assert 0 < result.rms_camera_px < 1.0 and 0 < result.rms_projector_px < 5.0
    # the file: a camera calibration with camera_matrix, plus the extrinsics
    path = save_projector_calibration(result, tmp_path / "projector.yaml")
    assert "camera_matrix" in path.read_text()
    back = load(path)
    assert isinstance(back, PinholeCamera)
    assert np.allclose(back.K, result.projector.K, atol=tol.CALIB_FILE_ATOL)
    pfd = load_transform(path, "projector_from_depth")
    assert np.allclose(pfd, result.projector_from_depth, atol=tol.CALIB_FILE_ATOL)


def test_detect_corners_finds_the_board_where_it_is() -> None:
    session = open_session(session_root())
    session.poses = [0]
    pose = next(session.iter_poses())
    truth, _, _ = _truth_corners(session, 0)
    found = detect_corners(pose.white, session.board)
    # the board's order may start at either end (a 9 x 6 chessboard looks alike turned 180°)
    err = min((np.linalg.norm(found - t, axis=1) for t in (truth, truth[::-1])),
              key=lambda e: float(e.max()))  # fmt: skip
    assert np.median(err) < tol.PROJECTOR_CAMERA_CORNER_MEDIAN_PX
    assert err.max() < tol.PROJECTOR_CAMERA_CORNER_MAX_PX
    with pytest.raises(CalibrationError, match="no chess"):
        h, w = pose.white.shape
        detect_corners(np.add.outer(np.arange(h), np.arange(w)).astype(np.uint8), session.board)


def test_wrong_capture_count_is_skipped_and_counted(tmp_path) -> None:
    folder = shutil.copytree(session_root() / "projector_calibration", tmp_path / "s")
    lines = (folder / "frames.csv").read_text().splitlines()
    # drop three captures of pose 0 (frames 3, 4, 5)
    keep = [ln for ln in lines if not ln.startswith(("rgb,3,", "rgb,4,", "rgb,5,"))]
    assert len(keep) == len(lines) - 3
    (folder / "frames.csv").write_text("\n".join(keep) + "\n")
    session = open_session(folder)
    session.poses = [0, 1]
    used = [p.index for p in session.iter_poses()]
    assert used == [1]
    assert session.skipped == [(0, "43 captures, the sequence has 46")]


def test_too_few_poses_is_a_clear_error() -> None:
    session = open_session(session_root())
    session.skipped.append((2, "no board: test"))
    with pytest.raises(CalibrationError, match=r"0 usable board poses, at least 4 .*pose 2: no"):
        solve_projector(session, [], (320, 256))


def test_exposure_problems() -> None:
    black = np.full((40, 50), 12, np.uint8)
    assert "all dark" in str(exposure_problem(black + 3, black))
    assert "saturated" in str(exposure_problem(np.full_like(black, 255), black))
    ok = black.copy()
    ok[10:30, 10:40] = 180
    assert exposure_problem(ok, black) is None


def test_projector_resolution_must_match_the_patterns() -> None:
    assert len(gray_code_names((1920, 1200))) == 46
    with pytest.raises(InvalidInputError, match="does not match the patterns"):
        open_session(session_root(), projector_wh=(1024, 768))


def test_session_errors(tmp_path) -> None:
    with pytest.raises(ThermokitIOError, match="not a recording"):
        open_session(tmp_path)
    with pytest.raises(InvalidInputError, match="needs a chessboard"):
        open_session(session_root(), board=BoardSpec.parse("circles:5x6:50mm"))
    with pytest.raises(InvalidInputError, match="no colour camera 'cam9'"):
        open_session(session_root(), camera_id="cam9")
    session = open_session(session_root())
    with pytest.raises(InvalidInputError, match="homography must be"):
        calibrate_projector(session, homography="nope")
    wrong = PinholeCamera.from_hfov((640, 480), 60.0)
    view_wh = (320, 256)
    with pytest.raises(InvalidInputError, match="captures are 320x256"):
        solve_projector(session, [object()] * 4, view_wh, camera=wrong)  # type: ignore[list-item]


def test_session_next_to_a_recording_is_found(tmp_path) -> None:
    # a recording folder that is not itself a session but holds one
    root = tmp_path / "R"
    Recording.create(root, ["thermal"]).close()
    shutil.copytree(session_root() / "projector_calibration", root / "projector_calibration")
    assert open_session(root).folder == root / "projector_calibration"
