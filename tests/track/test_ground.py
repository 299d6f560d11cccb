"""GroundTracker: constant-velocity Kalman in metres, gating, confirmation, deletion."""

from __future__ import annotations

import numpy as np
import pytest

from tests.tolerances import GROUND_POSITION_M, GROUND_VELOCITY_MPS, KALMAN_ATOL
from thermokit import InvalidInputError
from thermokit.thermal import FrameInfo
from thermokit.track import GroundTracker, TrackState


def _at(time_s: float) -> FrameInfo:
    """The frame record of a detection time (GroundTracker reads only ``time_s``)."""
    return FrameInfo(0, time_s)


def test_walker_position_and_velocity(rng: np.random.Generator) -> None:
    # a steady walker: small acceleration noise is the right model (and the better data)
    tracker = GroundTracker(measurement_std_m=0.1, accel_std_mps2=0.2)
    velocity = np.array([1.2, -0.4])
    start = np.array([2.0, 5.0])
    for k in range(30):
        t = 0.1 * k
        z = start + velocity * t + rng.normal(0, 0.1, 2)
        tracks = tracker.update(z[None], _at(t))
        if k < 2:
            assert len(tracks) == 0  # tentative until 3 hits
    assert len(tracks) == 1
    assert tracks.track_id[0] == 1 and tracks.state[0] == TrackState.CONFIRMED
    truth = start + velocity * 2.9
    assert np.linalg.norm(tracks.position_xy_m[0] - truth) < GROUND_POSITION_M
    assert np.linalg.norm(tracks.velocity_xy_mps[0] - velocity) < GROUND_VELOCITY_MPS
    assert tracks.history[0].shape == (30, 3)
    np.testing.assert_allclose(tracks.history[0][-1, 0], 2.9)


def test_coasting_follows_the_velocity_then_deletes() -> None:
    tracker = GroundTracker(max_misses=3)
    for k in range(10):
        tracks = tracker.update(np.array([[1.0 * k, 0.0]]), _at(float(k)))
    v = tracks.velocity_xy_mps[0].copy()
    p = tracks.position_xy_m[0].copy()
    coast = tracker.update(np.zeros((0, 2)), _at(10.0))
    # predict on a known motion: x' = x + v dt with dt = 1 s
    np.testing.assert_allclose(coast.position_xy_m[0], p + v * 1.0, atol=KALMAN_ATOL)
    assert coast.misses[0] == 1
    assert coast.covariance[0, 0, 0] > tracks.covariance[0, 0, 0]  # uncertainty grows
    for t in (11.0, 12.0):
        assert len(tracker.update(np.zeros((0, 2)), _at(t))) == 1
    assert len(tracker.update(np.zeros((0, 2)), _at(13.0))) == 0  # 4 misses > max_misses


def test_tentative_track_dropped_at_first_miss() -> None:
    tracker = GroundTracker()
    tracker.update(np.array([[0.0, 0.0]]), _at(0.0))
    assert len(tracker.update(np.zeros((0, 2)), _at(0.1), include_tentative=True)) == 0


def test_gate_keeps_far_detections_apart() -> None:
    tracker = GroundTracker(confirm_hits=1)
    tracker.update(np.array([[0.0, 0.0]]), _at(0.0))
    tracks = tracker.update(np.array([[30.0, 0.0]]), _at(0.1))  # 300 m/s: outside the gate
    assert sorted(tracks.track_id.tolist()) == [1, 2]
    assert tracks.misses[tracks.track_id == 1][0] == 1
    assert tracker.gate_d2 == pytest.approx(9.2103, abs=1e-3)  # chi-square 0.99, 2 dof


def test_two_walkers_keep_their_ids(rng: np.random.Generator) -> None:
    tracker = GroundTracker(measurement_std_m=0.1)
    for k in range(40):
        t = 0.1 * k
        a = [0.5 * t, 0.0]
        b = [0.5 * t, 1.5]
        order = rng.permutation(2)  # the fusion stage gives no order guarantee
        z = np.array([a, b])[order] + rng.normal(0, 0.05, (2, 2))
        tracks = tracker.update(z, _at(t))
    by_id = dict(zip(tracks.track_id.tolist(), tracks.position_xy_m[:, 1], strict=True))
    assert sorted(by_id) == [1, 2]
    assert abs(by_id[1] - by_id[2]) > 1.0


def test_per_detection_covariance_weights_the_update() -> None:
    def after(variance_m2: float) -> float:
        tracker = GroundTracker(confirm_hits=1, measurement_std_m=1.0)
        tracker.update(np.array([[0.0, 0.0]]), _at(0.0))  # new track: P_xx = 1 m^2
        cov = np.eye(2)[None] * variance_m2
        return float(
            tracker.update(np.array([[0.5, 0.0]]), _at(0.0), covariances_m2=cov).position_xy_m[0, 0]
        )

    # same time (no prediction): x = 0.5 * P / (P + R)
    assert abs(after(1e-4) - 0.5 / (1 + 1e-4)) < KALMAN_ATOL
    assert abs(after(4.0) - 0.5 / 5) < KALMAN_ATOL


def test_zero_detections_and_errors() -> None:
    tracker = GroundTracker()
    assert len(tracker.update(np.zeros((0, 2)), _at(0.0))) == 0
    with pytest.raises(InvalidInputError, match=r"time_s -1.0 is earlier than the previous"):
        tracker.update(np.zeros((0, 2)), _at(-1.0))
    with pytest.raises(InvalidInputError, match=r"positions_xy_m must have shape \(N, 2\)"):
        tracker.update(np.zeros((1, 3)), _at(1.0))
    with pytest.raises(InvalidInputError, match=r"covariances_m2 must have shape \(1, 2, 2\)"):
        tracker.update(np.zeros((1, 2)), _at(1.0), covariances_m2=np.zeros((2, 2, 2)))
    with pytest.raises(InvalidInputError, match="positive definite"):
        tracker.update(np.zeros((1, 2)), _at(1.0), covariances_m2=-np.eye(2)[None])
    with pytest.raises(InvalidInputError, match=r"needs the detections' time: pass frame="):
        tracker.update(np.zeros((0, 2)))
    with pytest.raises(InvalidInputError, match="gate_probability"):
        GroundTracker(gate_probability=1.0)
