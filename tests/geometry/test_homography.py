import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.tolerances import HOMOGRAPHY_PX
from thermokit import InvalidInputError
from thermokit.geometry import apply_homography, fit_homography


def _random_h(rng):
    h = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    h[2, :2] *= 0.01
    h[2, 2] = 1.0
    return h


@given(st.integers(0, 10_000))
@settings(max_examples=30)
def test_dlt_recovers_exact_homography(seed):
    rng = np.random.default_rng(seed)
    h = _random_h(rng)
    src = rng.uniform(0, 300, (12, 2))
    dst = apply_homography(h, src)
    est, inliers = fit_homography(src, dst)
    assert inliers.all()
    assert np.abs(apply_homography(est, src) - dst).max() < HOMOGRAPHY_PX
    assert np.allclose(est / est[2, 2], h / h[2, 2], atol=1e-6)


def test_apply_matches_opencv(rng):
    h = _random_h(rng)
    pts = rng.uniform(-50, 50, (20, 2))
    ref = cv2.perspectiveTransform(pts.reshape(-1, 1, 2), h).reshape(-1, 2)
    assert np.allclose(apply_homography(h, pts), ref, atol=1e-9)


def test_ransac_rejects_outliers(rng):
    h = _random_h(rng)
    src = rng.uniform(0, 300, (60, 2))
    dst = apply_homography(h, src) + rng.normal(0, 0.2, (60, 2))
    outliers = rng.choice(60, 12, replace=False)
    dst[outliers] += rng.uniform(30, 80, (12, 2))
    est, inliers = fit_homography(src, dst, method="ransac", ransac_threshold_px=2.0)
    assert not inliers[outliers].any()
    assert inliers.sum() >= 45
    good = np.setdiff1d(np.arange(60), outliers)
    assert np.abs(apply_homography(est, src[good]) - apply_homography(h, src[good])).max() < 0.5


def test_errors():
    with pytest.raises(InvalidInputError, match="at least 4"):
        fit_homography(np.zeros((3, 2)), np.zeros((3, 2)))
    collinear = np.c_[np.arange(6.0), 2 * np.arange(6.0)]
    with pytest.raises(InvalidInputError, match="degenerate"):
        fit_homography(collinear, collinear)
    with pytest.raises(InvalidInputError, match="identical"):
        fit_homography(np.ones((5, 2)), np.ones((5, 2)))
    with pytest.raises(InvalidInputError, match="method"):
        fit_homography(np.eye(4, 2), np.eye(4, 2), method="magic")
    with pytest.raises(InvalidInputError, match="points but"):
        fit_homography(np.zeros((5, 2)), np.zeros((4, 2)))
