"""GroundFilter: per-track constant-velocity Kalman filter in metres, ids given."""

from __future__ import annotations

import numpy as np
import pytest

from tests.tolerances import FILTER_VELOCITY_MPS, KALMAN_ATOL
from thermokit import InvalidInputError
from thermokit.sim import WaypointPath
from thermokit.thermal import FrameInfo
from thermokit.track import GroundFilter, GroundTracker

RATE_HZ = 27.0


def _walk(noise_m: float, seconds: float = 6.0, seed: int = 0):
    """A person walking an L-shaped path at 1.3 m/s (sim truth) and noisy measurements."""
    path = WaypointPath(np.array([[8.0, -4.0], [8.0, 2.0], [4.0, 2.0]]), 1.3)
    rng = np.random.default_rng(seed)
    times = np.arange(0.0, seconds, 1.0 / RATE_HZ)
    truth = np.array([path.state(t)[:2] for t in times])
    vel = np.array([(lambda s: s[3] * np.array([np.cos(s[2]), np.sin(s[2])]))(path.state(t))
                    for t in times])  # fmt: skip
    meas = truth + rng.normal(0.0, noise_m, truth.shape)
    return times, truth, vel, meas


def _run(gf: GroundFilter, times, meas, noise_m: float):
    cov = np.eye(2)[None] * noise_m**2
    out = []
    for k, (t, z) in enumerate(zip(times, meas, strict=True)):
        tracks = gf.update(np.array([7]), z[None], cov, FrameInfo(k, float(t)))
        out.append((tracks.position_xy_m[0], tracks.velocity_xy_mps[0], tracks.covariance[0]))
    return out


def test_filtered_track_is_smoother_and_closer_than_the_measurements() -> None:
    times, truth, _, meas = _walk(0.15)
    out = _run(GroundFilter(), times, meas, 0.15)
    xy = np.array([o[0] for o in out])
    err_raw = np.linalg.norm(meas - truth, axis=1)
    err_f = np.linalg.norm(xy - truth, axis=1)
    assert np.sqrt(np.mean(err_f[27:] ** 2)) < 0.6 * np.sqrt(np.mean(err_raw[27:] ** 2))

    def roughness(p: np.ndarray) -> float:  # RMS second difference
        return float(np.sqrt(np.mean(np.sum((p[2:] - 2 * p[1:-1] + p[:-2]) ** 2, axis=1))))

    assert roughness(xy) < 0.2 * roughness(meas)


def test_velocity_of_a_walking_person() -> None:
    times, _, vel, meas = _walk(0.15)
    out = _run(GroundFilter(), times, meas, 0.15)
    v = np.array([o[1] for o in out])
    # on the first leg, 2 s after the start and before the corner (at 6 / 1.3 = 4.6 s)
    leg = (times > 2.0) & (times < 4.4)
    err = np.linalg.norm(v[leg] - vel[leg], axis=1)
    assert np.median(err) < FILTER_VELOCITY_MPS
    sigma = np.sqrt(np.array([o[2][2, 2] + o[2][3, 3] for o in out]))[leg]
    assert np.all(np.isfinite(sigma)) and np.all(sigma < 1.0)


def test_same_equations_as_ground_tracker() -> None:
    """One track, same measurements: GroundFilter and GroundTracker agree (shared code)."""
    times, _, _, meas = _walk(0.1, seconds=1.0)
    gf = GroundFilter(accel_std_mps2=1.0, gate_probability=0.999999)
    gt = GroundTracker(accel_std_mps2=1.0, confirm_hits=1, measurement_std_m=0.1)
    for k, (t, z) in enumerate(zip(times, meas, strict=True)):
        a = gf.update(np.array([1]), z[None], np.eye(2)[None] * 0.01, FrameInfo(k, float(t)))
        b = gt.update(z[None], FrameInfo(k, float(t)))
    np.testing.assert_allclose(a.position_xy_m, b.position_xy_m, atol=KALMAN_ATOL)
    np.testing.assert_allclose(a.covariance, b.covariance, atol=KALMAN_ATOL)


def test_missing_and_bad_measurements_only_predict() -> None:
    gf = GroundFilter()
    cov = np.eye(2)[None] * 0.01
    gf.update(np.array([3]), np.array([[5.0, 0.0]]), cov, FrameInfo(0, 0.0))
    gf.update(np.array([3]), np.array([[5.1, 0.0]]), cov, FrameInfo(1, 0.1))
    before = gf.update(np.array([3]), np.array([[5.2, 0.0]]), cov, FrameInfo(2, 0.2))
    for k, (z, r) in enumerate(
        [
            (np.array([[np.nan, np.nan]]), cov),  # not localised
            (np.array([[9.0, 9.0]]), np.full((1, 2, 2), np.nan)),  # NaN σ
            (np.array([[9.0, 9.0]]), np.array([[[1.0, 2.0], [2.0, 1.0]]])),  # not pos. definite
            (np.array([[9.0, 9.0]]), np.full((1, 2, 2), np.inf)),
        ]
    ):
        after = gf.update(np.array([3]), z, r, FrameInfo(3 + k, 0.3 + 0.1 * k))
        assert after.misses[0] == 1 and after.hits[0] == before.hits[0]
        assert abs(after.position_xy_m[0, 1]) < 0.05  # never pulled towards (9, 9)
    # an id first seen without a measurement has no state
    none = gf.update(np.array([4]), np.array([[np.nan, np.nan]]), cov, FrameInfo(9, 1.0))
    assert len(none) == 0


def test_outlier_is_gated_then_the_track_restarts() -> None:
    gf = GroundFilter(max_rejections=3, history_length=10)
    cov = np.eye(2)[None] * 0.01
    for k in range(20):
        gf.update(np.array([1]), np.array([[5.0, 0.0]]), cov, FrameInfo(k, k / RATE_HZ))
    far = np.array([[12.0, 3.0]])
    out = [gf.update(np.array([1]), far, cov, FrameInfo(20 + k, (20 + k) / RATE_HZ))
           for k in range(3)]  # fmt: skip
    assert out[0].misses[0] == 1 and np.linalg.norm(out[0].position_xy_m[0] - [5, 0]) < 0.2
    assert out[2].misses[0] == 0  # the third rejection restarts it at the data
    np.testing.assert_allclose(out[2].position_xy_m[0], far[0])
    assert len(out[2].history[0]) == 1


def test_forgets_and_keeps_history() -> None:
    gf = GroundFilter(forget_after_s=1.0, history_length=5)
    cov = np.eye(2)[None] * 0.01
    for k in range(8):
        tr = gf.update(np.array([2]), np.array([[3.0, 1.0]]), cov, FrameInfo(k, 0.1 * k))
    assert tr.history[0].shape == (5, 3)
    tr = gf.update(np.array([5]), np.array([[1.0, 1.0]]), cov, FrameInfo(9, 5.0))
    tr = gf.update(np.array([2]), np.array([[np.nan, np.nan]]), cov, FrameInfo(10, 5.1))
    assert len(tr) == 0  # id 2 was forgotten


def test_bad_input() -> None:
    gf = GroundFilter()
    cov = np.eye(2)[None] * 0.01
    z = np.array([[1.0, 2.0]])
    with pytest.raises(InvalidInputError, match="FrameInfo"):
        gf.update(np.array([1]), z, cov)
    with pytest.raises(InvalidInputError, match="distinct"):
        gf.update(np.array([1, 1]), np.vstack([z, z]), np.vstack([cov, cov]), FrameInfo(0, 0))
    with pytest.raises(InvalidInputError, match="distinct"):
        gf.update(np.array([-1]), z, cov, FrameInfo(0, 0.0))
    with pytest.raises(InvalidInputError, match="shape"):
        gf.update(np.array([1]), z, np.eye(2), FrameInfo(0, 0.0))
    with pytest.raises(InvalidInputError, match="int"):
        gf.update(np.array([1.5]), z, cov, FrameInfo(0, 0.0))
    gf.update(np.array([1]), z, cov, FrameInfo(0, 1.0))
    with pytest.raises(InvalidInputError, match="earlier"):
        gf.update(np.array([1]), z, cov, FrameInfo(1, 0.5))
    with pytest.raises(InvalidInputError, match="gate_probability"):
        GroundFilter(gate_probability=1.0)
    with pytest.raises(InvalidInputError, match="max_rejections"):
        GroundFilter(max_rejections=0)
    empty = gf.update(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2, 2)), FrameInfo(2, 2))
    assert len(empty) == 0
