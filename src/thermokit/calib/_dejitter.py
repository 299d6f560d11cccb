"""Timestamp de-jitter: the lower convex hull of arrival times vs frame index.

A camera that runs from its own crystal captures frame ``i`` at ``t0 + i·P``; the host stamps
it on arrival, ``a_i = t0 + i·P + d_i``, with a delivery delay ``d_i ≥ d_min`` that is always
positive and often heavy-tailed (USB bursts, a busy CPU). A least-squares line through
``(i, a_i)`` is pulled up by the tail; the line that stays *below* every point and touches the
fastest deliveries is not. That line is an edge of the lower convex hull of the points
(Olson 2010, "A passive solution to the sensor synchronization problem"; used for RGB-D +
thermal by Vidas et al.): among the lines through two consecutive lower-hull vertices, the one
with the least total vertical distance to all points (all of which lie on or above it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from thermokit._errors import InvalidInputError

_MIN_FRAMES = 3


@dataclass(frozen=True)
class Dejittered:
    """Result of :func:`dejitter_timestamps`.

    Attributes
    ----------
    timestamps_s : (N,) float64, seconds — corrected timestamps ``offset_s + period_s·index``
        (the arrival clock's time of the fastest delivery; a constant latency remains and is
        what :func:`estimate_time_offset` measures).
    frame_indices : (N,) int64 — the frame indices used (gaps = dropped frames).
    period_s, offset_s : float — frame period and the line's time at frame index 0.
    period_sigma_s, offset_sigma_s : float — 1-σ uncertainties (subsampling, see Notes of
        :func:`dejitter_timestamps`).
    delay_s : (N,) float64 — each frame's arrival delay above the line (≥ 0).
    hull_vertices : (K,) int64 — positions (into the input) of the lower-hull vertices.
    dropped : int — frames missing between the first and last index.
    """

    timestamps_s: np.ndarray
    frame_indices: np.ndarray
    period_s: float
    offset_s: float
    period_sigma_s: float
    offset_sigma_s: float
    delay_s: np.ndarray
    hull_vertices: np.ndarray
    dropped: int

    @property
    def rate_hz(self) -> float:
        """Frame rate, 1 / period."""
        return 1.0 / self.period_s


def _lower_hull(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the lower convex hull of points with strictly increasing x (monotone chain)."""
    hull: list[int] = []
    for i in range(len(x)):
        while len(hull) >= 2:
            o, a = hull[-2], hull[-1]
            cross = (x[a] - x[o]) * (y[i] - y[o]) - (y[a] - y[o]) * (x[i] - x[o])
            if cross > 0:  # counter-clockwise turn: a stays on the lower hull
                break
            hull.pop()
        hull.append(i)
    return np.asarray(hull, dtype=np.int64)


def _hull_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(slope, intercept, hull) of the lower-hull edge with the least total distance to all points.

    ``x`` is centred by the caller; the total distance of a supporting line ``y = m x + b`` is
    ``Σy − m Σx − n b``, evaluated for every hull edge.
    """
    hull = _lower_hull(x, y)
    x0, x1 = x[hull[:-1]], x[hull[1:]]
    y0, y1 = y[hull[:-1]], y[hull[1:]]
    slope = (y1 - y0) / (x1 - x0)
    intercept = y0 - slope * x0
    total = y.sum() - slope * x.sum() - len(x) * intercept
    best = int(np.argmin(total))
    return float(slope[best]), float(intercept[best]), hull


def _check(arrival_times: object, frame_indices: object | None) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(arrival_times, dtype=np.float64)
    if t.ndim != 1:
        raise InvalidInputError(
            f"arrival_times must be a 1-D array of seconds, got shape {t.shape}"
        )
    if len(t) < _MIN_FRAMES:
        raise InvalidInputError(
            f"de-jitter needs at least {_MIN_FRAMES} frames, got {len(t)}: record longer"
        )
    if not np.all(np.isfinite(t)):
        raise InvalidInputError(
            f"arrival_times has {int(np.sum(~np.isfinite(t)))} non-finite values: drop those frames"
        )
    if frame_indices is None:
        idx = np.arange(len(t), dtype=np.int64)
    else:
        raw = np.asarray(frame_indices)
        if raw.shape != t.shape:
            raise InvalidInputError(
                f"frame_indices has shape {raw.shape}, arrival_times {t.shape}: give one index "
                "per arrival time"
            )
        if raw.dtype.kind == "f" and not np.all(raw == np.round(raw)):
            raise InvalidInputError(
                "frame_indices must be whole numbers (the sensor's frame counter)"
            )
        idx = raw.astype(np.int64)
        step = np.diff(idx)
        if np.any(step == 0):
            k = int(np.flatnonzero(step == 0)[0])
            raise InvalidInputError(
                f"frame index {idx[k]} appears twice (positions {k} and {k + 1}): remove the "
                "duplicated frame before de-jittering"
            )
        if np.any(step < 0):
            k = int(np.flatnonzero(step < 0)[0])
            raise InvalidInputError(
                f"frame indices are out of order ({idx[k]} then {idx[k + 1]} at position {k}): "
                "sort the frames by frame index first"
            )
    return t, idx


def dejitter_timestamps(
    arrival_times: object,
    frame_indices: object | None = None,
    *,
    n_subsets: int = 64,
    rng: np.random.Generator | int | None = 0,
) -> Dejittered:
    """Remove positive delivery jitter from arrival timestamps (lower convex hull method).

    Parameters
    ----------
    arrival_times : (N,) float64, seconds — host arrival times, in frame-index order.
    frame_indices : (N,) int, optional — the sensor's frame counter, strictly increasing; gaps
        are dropped frames. Default: ``0 … N-1`` (no drops).
    n_subsets : number of random half-size subsets for the uncertainty (0: no uncertainty).
    rng : seed or generator for the subsets (the estimate itself is deterministic).

    Returns
    -------
    Dejittered
        corrected timestamps, period and offset with 1-σ uncertainties, per-frame delays.

    Raises
    ------
    InvalidInputError
        Fewer than 3 frames, non-finite times, duplicated or out-of-order frame indices.

    Notes
    -----
    The estimator is not regular (its error shrinks like 1/N, not 1/√N), so the usual
    standard errors do not apply. The uncertainty comes from subsampling: the fit is repeated
    on ``n_subsets`` random subsets of half the frames and the spread of the results is scaled
    by ``m/N`` (= 1/2), the 1/N rate of a support-line estimator.

    Examples
    --------
    >>> import numpy as np
    >>> i = np.arange(100)
    >>> arrival = 2.0 + i / 30.0 + np.where(i % 7 == 0, 0.0, 0.004 + (i % 5) * 0.003)
    >>> d = dejitter_timestamps(arrival)
    >>> round(d.period_s * 30.0, 9), round(d.offset_s, 9)
    (1.0, 2.0)
    """
    t, idx = _check(arrival_times, frame_indices)
    # Centre both axes: the hull and the line are computed in well-conditioned numbers.
    i_ref = float(idx[0])
    t_ref = float(t[0])
    x = (idx - i_ref).astype(np.float64)
    y = t - t_ref
    slope, intercept, hull = _hull_line(x, y)
    if not slope > 0:
        raise InvalidInputError(
            f"arrival times do not increase with frame index (fitted period {slope:.3g} s): "
            "check that frame_indices belong to these arrival times"
        )
    offset = t_ref + intercept - slope * i_ref
    period_sigma = offset_sigma = float("nan")
    n = len(t)
    if n_subsets > 0 and n >= 2 * _MIN_FRAMES:
        gen = np.random.default_rng(rng)
        m = n // 2
        slopes = np.empty(n_subsets)
        offsets = np.empty(n_subsets)
        xm = float(x.mean())
        for k in range(n_subsets):
            sel = np.sort(gen.choice(n, size=m, replace=False))
            s_k, b_k, _ = _hull_line(x[sel], y[sel])
            slopes[k] = s_k
            offsets[k] = b_k + s_k * xm  # compare at the centre of the data
        centre_full = intercept + slope * xm
        scale = m / n
        period_sigma = float(np.sqrt(np.mean((slopes - slope) ** 2)) * scale)
        centre_sigma = float(np.sqrt(np.mean((offsets - centre_full) ** 2)) * scale)
        # offset at index 0 = centre value − slope·(centre index): propagate both.
        lever = xm + i_ref
        offset_sigma = float(np.hypot(centre_sigma, lever * period_sigma))
    corrected = offset + slope * idx.astype(np.float64)
    dropped = int(idx[-1] - idx[0] + 1 - n)
    return Dejittered(
        timestamps_s=corrected,
        frame_indices=idx,
        period_s=float(slope),
        offset_s=float(offset),
        period_sigma_s=period_sigma,
        offset_sigma_s=offset_sigma,
        delay_s=np.maximum(t - corrected, 0.0),
        hull_vertices=hull,
        dropped=dropped,
    )


def least_squares_timestamps(
    arrival_times: object, frame_indices: object | None = None
) -> Dejittered:
    """Baseline: an ordinary least-squares line through (frame index, arrival time).

    Same input checks and result type as :func:`dejitter_timestamps` (σ from the OLS
    covariance; ``hull_vertices`` empty). Biased by the mean delay and pulled by its tail.
    """
    t, idx = _check(arrival_times, frame_indices)
    x = idx.astype(np.float64)
    a = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(a, t, rcond=None)
    resid = t - a @ coef
    dof = max(len(t) - 2, 1)
    cov = np.linalg.inv(a.T @ a) * float(resid @ resid) / dof
    corrected = a @ coef
    return Dejittered(
        timestamps_s=corrected,
        frame_indices=idx,
        period_s=float(coef[0]),
        offset_s=float(coef[1]),
        period_sigma_s=float(np.sqrt(cov[0, 0])),
        offset_sigma_s=float(np.sqrt(cov[1, 1])),
        delay_s=t - corrected,
        hull_vertices=np.zeros(0, dtype=np.int64),
        dropped=int(idx[-1] - idx[0] + 1 - len(t)),
    )
