from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tests import tolerances as tol
from tests.mapping import _synth
from thermokit import ThermokitError
from thermokit.mapping import (
    FrameTrack,
    ReconstructionConfig,
    RGBDFrame,
    absolute_trajectory_error,
    extract_mesh,
    lost_spans,
    open_rgbd,
    read_ply,
    reconstruct,
    write_ply,
)

CONFIG = ReconstructionConfig(tracking="frame-to-frame", method="point-to-plane", voxel_size_m=0.02)


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[RGBDFrame], np.ndarray]:
    folder = tmp_path_factory.mktemp("rw")
    poses = _synth.write_redwood(folder / "rw", n=10, size_wh=(320, 240))
    return list(open_rgbd(folder / "rw")), poses


def test_tracks_the_synthetic_room(room: tuple[list[RGBDFrame], np.ndarray]) -> None:
    frames, poses = room
    rec = reconstruct(frames, CONFIG)
    assert rec.frames_lost == 0 and rec.lost_spans == []
    assert np.allclose(rec.trajectory.world_from_cam[0], np.eye(4))
    from thermokit.mapping import Trajectory

    ate = absolute_trajectory_error(rec.trajectory, Trajectory(rec.trajectory.timestamps_s, poses))
    assert ate["rmse_m"] <= tol.MAP_ODOMETRY_ATE_M
    mesh = extract_mesh(rec.grid, max_triangles=20_000)
    assert 0 < len(mesh.triangles) <= 20_000 and mesh.colours_rgb is not None
    # Mesh vertices lie on the true room surfaces (distance to the nearest box face).
    v = mesh.vertices_m
    lo, hi = _synth.ROOM_MIN, _synth.ROOM_MAX
    d_room = np.minimum(np.abs(v - lo), np.abs(v - hi)).min(axis=1)
    olo, ohi = _synth.OBSTACLE_MIN, _synth.OBSTACLE_MAX
    outside = np.maximum(np.maximum(olo - v, v - ohi), 0)
    inside = np.minimum(v - olo, ohi - v)
    d_obst = np.where(
        np.all(outside == 0, axis=1), inside.min(axis=1), np.linalg.norm(outside, axis=1)
    )
    assert np.median(np.minimum(d_room, d_obst)) < 0.02


def test_jump_is_lost_and_reported(room: tuple[list[RGBDFrame], np.ndarray]) -> None:
    frames, _ = room
    # Frames 4 and 5 come from a far away place (the first frame seen from 1.5 m further
    # back is not what follows frame 3): replace them by a depth image of another view.
    far = _synth.render(_synth.raycasting_scene(), frames[0].camera, _far_pose())[0]
    broken = list(frames)
    for i in (4, 5):
        broken[i] = RGBDFrame(
            far, frames[i].rgb, frames[i].timestamp_s, frames[i].frame_index, frames[i].camera
        )
    rec = reconstruct(broken, CONFIG)
    assert [t.status for t in rec.tracks][4:6] != ["ok", "ok"]
    assert len(rec.lost_spans) == 1 and rec.lost_spans[0][:2] == (4, 5)
    assert len(rec.trajectory) == len(frames) - 2


def _far_pose() -> np.ndarray:
    from scipy.spatial.transform import Rotation

    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("y", 150, degrees=True).as_matrix()
    out[:3, 3] = (1.0, 0.0, 1.5)
    return out


def test_lost_spans() -> None:
    st = ["first", "ok", "jump", "low_fitness", "ok", "odometry_failed"]
    tracks = [FrameTrack(i, float(i), 1.0, 0.0, s) for i, s in enumerate(st)]
    assert lost_spans(tracks) == [(2, 3, "jump"), (5, 5, "odometry_failed")]


def test_config_checks() -> None:
    with pytest.raises(ThermokitError, match="tracking must be"):
        ReconstructionConfig(tracking="slam")
    with pytest.raises(ThermokitError, match="method must be"):
        ReconstructionConfig(method="icp")
    with pytest.raises(ThermokitError, match="depth_min_m < depth_max_m"):
        ReconstructionConfig(depth_min_m=5.0)
    with pytest.raises(ThermokitError, match="no RGB-D frame"):
        reconstruct([], CONFIG)


def test_single_frame_is_not_a_map(room: tuple[list[RGBDFrame], np.ndarray]) -> None:
    with pytest.raises(ThermokitError, match="tracking kept only 1"):
        reconstruct(room[0][:1], CONFIG)


def test_frames_of_two_cameras_refused(room: tuple[list[RGBDFrame], np.ndarray]) -> None:
    frames, _ = room
    other = _synth.depth_camera(160, 120)
    small = RGBDFrame(np.ones((120, 160), np.float32), None, 1.0, 99, other)
    with pytest.raises(ThermokitError, match="one depth camera"):
        reconstruct([frames[0], small], replace(CONFIG))


def test_ply_round_trip(tmp_path: Path) -> None:
    v, f = _synth.scene_mesh()
    temp = _synth.temperature_at(v)
    colours = np.arange(len(v) * 3, dtype=np.uint8).reshape(-1, 3)
    write_ply(tmp_path / "m.ply", v, f, colours_rgb=colours, properties={"temperature": temp})
    v2, f2, props = read_ply(tmp_path / "m.ply")
    assert np.allclose(v2, v, atol=1e-6) and np.array_equal(f2, f)
    assert np.allclose(props["temperature"], temp, atol=1e-5)
    assert np.array_equal(props["red"], colours[:, 0])
    (tmp_path / "bad.ply").write_bytes(b"not a ply")
    with pytest.raises(ThermokitError, match="not a PLY"):
        read_ply(tmp_path / "bad.ply")


def test_dark_frames_track_on_depth(room: tuple[list[RGBDFrame], np.ndarray]) -> None:
    frames, poses = room
    rng = np.random.default_rng(5)
    dark = [
        RGBDFrame(
            f.depth_m,
            rng.integers(0, 4, (*f.depth_m.shape, 3), dtype=np.uint8),
            f.timestamp_s,
            f.frame_index,
            f.camera,
        )
        for f in frames
    ]
    from thermokit.mapping import Trajectory

    rec = reconstruct(dark, replace(CONFIG, method="hybrid"))
    ate = absolute_trajectory_error(rec.trajectory, Trajectory(rec.trajectory.timestamps_s, poses))
    assert rec.frames_lost == 0 and ate["rmse_m"] <= tol.MAP_ODOMETRY_ATE_M


def test_exposure_ratio(room: tuple[list[RGBDFrame], np.ndarray]) -> None:
    from thermokit.mapping import exposure_ratio

    frames, _ = room
    grey = [f.rgb.astype(np.float32).mean(axis=2) / 255.0 for f in frames[:2] if f.rgb is not None]
    # Consecutive views of a fixed-exposure scene: ratio ~1; the next frame 12 % darker: 0.88.
    assert exposure_ratio(grey[0], grey[1]) == pytest.approx(1.0, abs=0.02)
    assert exposure_ratio(grey[0], 0.88 * grey[1]) == pytest.approx(0.88, abs=0.02)
    assert exposure_ratio(np.zeros((4, 4)), np.zeros((4, 4))) == 1.0  # too few pixels
