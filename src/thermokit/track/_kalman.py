"""The ByteTrack / DeepSORT Kalman filter on boxes: state (cx, cy, a, h) and their velocities.

Vectorised over tracks: every function takes stacked means (T, 8) and covariances
(T, 8, 8). Internal to :mod:`thermokit.track` (its callers check their input).
"""

from __future__ import annotations

import numpy as np

#: Noise weights relative to the box height (ByteTrack / DeepSORT ``kalman_filter.py``).
STD_WEIGHT_POSITION = 1.0 / 20.0
STD_WEIGHT_VELOCITY = 1.0 / 160.0


def xyah_from_xyxy(xyxy: np.ndarray) -> np.ndarray:
    """(N, 4) ``x1, y1, x2, y2`` -> (N, 4) ``cx, cy, aspect = w / h, h`` (float64, pixels)."""
    xyxy = np.asarray(xyxy, dtype=np.float64)
    w = xyxy[:, 2] - xyxy[:, 0]
    h = xyxy[:, 3] - xyxy[:, 1]
    out = np.empty((len(xyxy), 4))
    out[:, 0] = xyxy[:, 0] + w / 2
    out[:, 1] = xyxy[:, 1] + h / 2
    out[:, 2] = w / np.maximum(h, 1e-12)
    out[:, 3] = h
    return out


def xyxy_from_xyah(xyah: np.ndarray) -> np.ndarray:
    """(N, >=4) ``cx, cy, a, h`` (the first 4 state entries) -> (N, 4) ``x1, y1, x2, y2``."""
    w = xyah[:, 2] * xyah[:, 3]
    h = xyah[:, 3]
    out = np.empty((len(xyah), 4))
    out[:, 0] = xyah[:, 0] - w / 2
    out[:, 1] = xyah[:, 1] - h / 2
    out[:, 2] = xyah[:, 0] + w / 2
    out[:, 3] = xyah[:, 1] + h / 2
    return out


def initiate(measurement: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """New tracks from (M, 4) ``cx, cy, a, h`` measurements: zero velocity, wide covariance.

    Returns mean (M, 8) and covariance (M, 8, 8); position std ``2 * h / 20``, velocity std
    ``10 * h / 160`` (aspect: 1e-2 and 1e-5).
    """
    m = len(measurement)
    mean = np.zeros((m, 8))
    mean[:, :4] = measurement
    h = measurement[:, 3]
    wp, wv = 2 * STD_WEIGHT_POSITION * h, 10 * STD_WEIGHT_VELOCITY * h
    std = np.stack([wp, wp, np.full(m, 1e-2), wp, wv, wv, np.full(m, 1e-5), wv], axis=1)
    cov = np.zeros((m, 8, 8))
    idx = np.arange(8)
    cov[:, idx, idx] = std**2
    return mean, cov


# Variances as ``h² · coefficient + constant`` (aspect entries are absolute, not per height).
_PRED_COEF = (
    np.array(
        [STD_WEIGHT_POSITION] * 2
        + [0.0, STD_WEIGHT_POSITION]
        + [STD_WEIGHT_VELOCITY] * 2
        + [0.0, STD_WEIGHT_VELOCITY]
    )
    ** 2
)
_PRED_CONST = np.array([0, 0, 1e-2, 0, 0, 0, 1e-5, 0]) ** 2
_PROJ_COEF = np.array([STD_WEIGHT_POSITION] * 2 + [0.0, STD_WEIGHT_POSITION]) ** 2
_PROJ_CONST = np.array([0, 0, 1e-1, 0]) ** 2
_DIAG8 = np.arange(8)
_DIAG4 = np.arange(4)


def predict(mean: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One frame of constant-velocity motion: ``x' = F x``, ``P' = F P F^T + Q``.

    ``Q`` is diagonal with std ``h / 20`` (position), ``h / 160`` (velocity), 1e-2 / 1e-5 for
    the aspect and its rate, ``h`` the predicted-from height of each track.
    """
    h = mean[:, 3]
    var = (h * h)[:, None] * _PRED_COEF + _PRED_CONST
    new_mean = mean.copy()
    new_mean[:, :4] += mean[:, 4:]
    # F P F^T with F = [[I, I], [0, I]]: add the velocity rows, then the velocity columns.
    new_cov = cov.copy()
    new_cov[:, :4, :] += cov[:, 4:, :]
    new_cov[:, :, :4] += new_cov[:, :, 4:]
    new_cov[:, _DIAG8, _DIAG8] += var
    return new_mean, new_cov


def project(mean: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Measurement-space mean (T, 4) and innovation covariance ``H P H^T + R`` (T, 4, 4)."""
    h = mean[:, 3]
    proj_cov = cov[:, :4, :4].copy()
    proj_cov[:, _DIAG4, _DIAG4] += (h * h)[:, None] * _PROJ_COEF + _PROJ_CONST
    return mean[:, :4].copy(), proj_cov


def update(
    mean: np.ndarray, cov: np.ndarray, measurement: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman correction with (T, 4) ``cx, cy, a, h`` measurements (one per track).

    F, Q, H and R never couple the four coordinates, so a covariance built by
    :func:`initiate` / :func:`predict` / :func:`update` is block-diagonal per coordinate and
    the innovation covariance S is diagonal: ``K = P H^T S^-1`` is a column scaling (exactly
    what the reference's Cholesky solve computes on these matrices, without a LAPACK call
    per frame).
    """
    proj_mean, proj_cov = project(mean, cov)
    s_diag = proj_cov[:, _DIAG4, _DIAG4]  # (T, 4)
    hp = cov[:, :4, :]  # H P, (T, 4, 8)
    gain = hp.transpose(0, 2, 1) / s_diag[:, None, :]  # (T, 8, 4)
    innovation = measurement - proj_mean
    new_mean = mean + (gain @ innovation[:, :, None])[:, :, 0]
    new_cov = cov - gain @ hp  # = P - K S K^T, since S K^T = H P
    return new_mean, new_cov
