"""The ByteTrack Kalman filter on (cx, cy, a, h): hand-computed initiate / predict / update."""

from __future__ import annotations

import numpy as np

from tests.tolerances import KALMAN_ATOL
from thermokit.track import _kalman as kf


def test_box_conversions_round_trip() -> None:
    xyxy = np.array([[10.0, 20.0, 50.0, 100.0]])
    xyah = kf.xyah_from_xyxy(xyxy)
    np.testing.assert_allclose(xyah, [[30, 60, 0.5, 80]], atol=KALMAN_ATOL)
    np.testing.assert_allclose(kf.xyxy_from_xyah(xyah), xyxy, atol=KALMAN_ATOL)


def test_initiate_and_one_predict_by_hand() -> None:
    z = np.array([[100.0, 50.0, 0.5, 80.0]])
    mean, cov = kf.initiate(z)
    np.testing.assert_allclose(mean[0], [100, 50, 0.5, 80, 0, 0, 0, 0])
    # std: position 2 * 80 / 20 = 8, velocity 10 * 80 / 160 = 5, aspect 1e-2 / 1e-5
    np.testing.assert_allclose(
        np.diag(cov[0]), [64, 64, 1e-4, 64, 25, 25, 1e-10, 25], atol=KALMAN_ATOL
    )
    mean1, cov1 = kf.predict(mean, cov)
    np.testing.assert_allclose(mean1, mean, atol=KALMAN_ATOL)  # zero velocity
    # P_xx' = P_xx + P_vv + Q_xx = 64 + 25 + (80/20)^2; P_x,vx' = P_vv = 25
    # P_vv' = 25 + (80/160)^2
    assert abs(cov1[0, 0, 0] - 105.0) < KALMAN_ATOL
    assert abs(cov1[0, 0, 4] - 25.0) < KALMAN_ATOL
    assert abs(cov1[0, 4, 4] - 25.25) < KALMAN_ATOL
    assert abs(cov1[0, 2, 2] - (1e-4 + 1e-10 + 1e-4)) < KALMAN_ATOL


def test_predict_known_motion() -> None:
    mean = np.array([[100.0, 50.0, 0.5, 80.0, 2.0, -1.0, 0.0, 0.5]])
    cov = np.eye(8)[None]
    for _ in range(3):
        mean, cov = kf.predict(mean, cov)
    np.testing.assert_allclose(mean[0], [106, 47, 0.5, 81.5, 2, -1, 0, 0.5], atol=KALMAN_ATOL)
    np.testing.assert_allclose(cov[0], cov[0].T, atol=KALMAN_ATOL)


def test_update_scalar_gains_by_hand() -> None:
    mean, cov = kf.initiate(np.array([[100.0, 50.0, 0.5, 80.0]]))
    # straight after initiate: P_xx = 64, R_xx = (80 / 20)^2 = 16 -> gain 0.8, no velocity gain
    m1, c1 = kf.update(mean, cov, np.array([[110.0, 50.0, 0.5, 80.0]]))
    assert abs(m1[0, 0] - 108.0) < KALMAN_ATOL
    assert abs(m1[0, 4]) < KALMAN_ATOL
    assert abs(c1[0, 0, 0] - 64 * 16 / 80) < KALMAN_ATOL
    # after one predict: S = 105 + 16 = 121, gains 105/121 (x) and 25/121 (vx)
    mean, cov = kf.predict(mean, cov)
    m2, c2 = kf.update(mean, cov, np.array([[110.0, 50.0, 0.5, 80.0]]))
    assert abs(m2[0, 0] - (100 + 1050 / 121)) < KALMAN_ATOL
    assert abs(m2[0, 4] - 250 / 121) < KALMAN_ATOL
    np.testing.assert_allclose(c2[0], c2[0].T, atol=KALMAN_ATOL)
    assert np.all(np.linalg.eigvalsh(c2[0]) > 0)


def test_vectorised_equals_one_by_one(rng: np.random.Generator) -> None:
    z = rng.uniform([0, 0, 0.3, 40], [500, 500, 0.7, 200], (5, 4))
    mean, cov = kf.predict(*kf.initiate(z))
    meas = z + rng.normal(0, 2, z.shape)
    mb, cb = kf.update(mean, cov, meas)
    for i in range(5):
        mi, ci = kf.update(mean[i : i + 1], cov[i : i + 1], meas[i : i + 1])
        np.testing.assert_allclose(mb[i], mi[0], atol=KALMAN_ATOL)
        np.testing.assert_allclose(cb[i], ci[0], atol=KALMAN_ATOL)


def test_update_equals_the_textbook_formula(rng: np.random.Generator) -> None:
    """update() uses S being diagonal; check against K = P H^T S^-1 with a full solve."""
    z = rng.uniform([0, 0, 0.3, 40], [500, 500, 0.7, 200], (6, 4))
    mean, cov = kf.initiate(z)
    for _ in range(4):  # a few cycles build cross-covariances position <-> velocity
        mean, cov = kf.predict(mean, cov)
        meas = mean[:, :4] + rng.normal(0, 2, (6, 4))
        expected = []
        h_mat = np.eye(4, 8)
        for m, p, y in zip(mean, cov, meas, strict=True):
            h = m[3]
            r = np.diag([(h / 20) ** 2, (h / 20) ** 2, 1e-2, (h / 20) ** 2])
            s = h_mat @ p @ h_mat.T + r
            k = np.linalg.solve(s, h_mat @ p).T
            expected.append((m + k @ (y - h_mat @ m), p - k @ s @ k.T))
        mean, cov = kf.update(mean, cov, meas)
        for (m_ref, p_ref), m, p in zip(expected, mean, cov, strict=True):
            np.testing.assert_allclose(m, m_ref, atol=KALMAN_ATOL, rtol=1e-12)
            np.testing.assert_allclose(p, p_ref, atol=KALMAN_ATOL, rtol=1e-12)
    # the coordinates never couple: entries linking different coordinates stay exactly 0
    coord = np.arange(8) % 4
    assert np.all(cov[:, coord[:, None] != coord[None, :]] == 0.0)
