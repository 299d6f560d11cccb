"""Ego-motion compensation on a 360° panorama: ByteTrack's cyclic shift, GroundFilter's rotation."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.detect import Detections
from thermokit.thermal import FrameInfo
from thermokit.track import ByteTrack, GroundFilter

W = 400.0


def _dets(xs: list[float]) -> Detections:
    xyxy = np.array([[x, 50.0, x + 12.0, 90.0] for x in xs], np.float32).reshape(-1, 4)
    return Detections(xyxy, np.full(len(xs), 0.9, np.float32))


def _run(compensate: str) -> list[set[int]]:
    """Two static people; from frame 5 the vehicle turns: 15 columns per frame (> box width)."""
    tracker = ByteTrack(wrap_width=W)
    shift, ids = 0.0, []
    for f in range(40):
        step = 15.0 if f >= 5 else 0.0
        shift += step
        xs = [(100.0 + shift) % W, (390.0 + shift) % W]  # the second crosses the seam soon
        if compensate == "translate":
            tracker.translate(step)
            out = tracker.update(_dets(xs))
        elif compensate == "warp":
            out = tracker.update(_dets(xs), warp=np.array([[1, 0, step], [0, 1, 0.0]]))
        else:
            out = tracker.update(_dets(xs))
        ids.append(set(out.tracker_id.tolist()))
    return ids


def test_yaw_shift_keeps_ids_across_the_seam() -> None:
    for how in ("translate", "warp"):
        ids = _run(how)
        assert all(s == {1, 2} for s in ids[1:]), how  # confirmed on frame 2, never lost
    broken = _run("none")
    assert sum(s == {1, 2} for s in broken[5:]) < 10  # without it the tracks break in the turn


def test_translate_moves_every_track_cyclically() -> None:
    tracker = ByteTrack(wrap_width=W)
    for _ in range(3):
        tracker.update(_dets([100.0, 390.0]))
    _, before = tracker.forecast_xyxy()
    tracker.translate(20.0, 2.0)
    _, after = tracker.forecast_xyxy()
    cx0 = (before[:, 0] + before[:, 2]) / 2
    cx1 = (after[:, 0] + after[:, 2]) / 2
    np.testing.assert_allclose(np.mod(cx1 - cx0, W), 20.0, atol=1e-9)
    assert cx1.max() < W  # wrapped
    np.testing.assert_allclose(after[:, 1] - before[:, 1], 2.0, atol=1e-9)
    with pytest.raises(InvalidInputError, match="finite shift"):
        tracker.translate(np.nan)
    with pytest.raises(InvalidInputError, match="must be a translation"):
        tracker.update(_dets([]), warp=np.array([[1.0, 0.1, 3.0], [0.0, 1.0, 0.0], [0, 0, 1]]))
    ByteTrack().translate(5.0)  # no tracks: nothing to move


def test_ground_filter_rotate_known_values() -> None:
    gf = GroundFilter()
    cov = np.diag([0.04, 0.01])[None]
    gf.update(np.array([1]), np.array([[2.0, 0.0]]), cov, FrameInfo(0, 0.0))
    gf.rotate(np.pi / 2)  # the vehicle turned left by 90°: the point is now on its right
    tr = gf.update(np.array([1]), np.full((1, 2), np.nan), cov, FrameInfo(1, 0.0))
    np.testing.assert_allclose(tr.position_xy_m[0], [0.0, -2.0], atol=1e-12)
    np.testing.assert_allclose(tr.covariance[0, :2, :2], np.diag([0.01, 0.04]), atol=1e-12)
    with pytest.raises(InvalidInputError, match="finite yaw"):
        gf.rotate(np.inf)


def test_ground_filter_rotation_follows_a_turn() -> None:
    """A static point 5 m away seen from a vehicle that starts turning at 0.5 rad/s (27 Hz)."""
    rng = np.random.default_rng(3)
    p_world = np.array([4.0, 3.0])
    dt, rate = 1 / 27, 0.5
    onset: dict[bool, list[float]] = {True: [], False: []}
    speed: dict[bool, float] = {}
    for compensate in (True, False):
        gf = GroundFilter()
        psi = 0.0
        for k in range(60):
            step = rate * dt if k >= 30 else 0.0
            psi += step
            c, s = np.cos(-psi), np.sin(-psi)
            truth = np.array([[c, -s], [s, c]]) @ p_world
            if compensate:
                gf.rotate(step)
            z = truth + rng.normal(0, 0.05, 2)
            tr = gf.update(np.array([7]), z[None], np.eye(2)[None] * 0.05**2, FrameInfo(k, k * dt))
            if 30 <= k < 45:
                onset[compensate].append(float(np.hypot(*(tr.position_xy_m[0] - truth))))
        speed[compensate] = float(np.hypot(*tr.velocity_xy_mps[0]))
    # compensated, the point stays still in the filter; uncompensated it seems to move at
    # 5 m · 0.5 rad/s = 2.5 m/s, and the filter lags at the onset of the turn
    assert speed[True] < 0.3 < 1.5 < speed[False]
    assert np.mean(onset[True]) < 0.5 * np.mean(onset[False])
