"""Convex-hull timestamp de-jitter (thermokit.calib.dejitter_timestamps)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.tolerances import DEJITTER_HULL_S, DEJITTER_Z_MAX, TRANSFORM_ATOL
from thermokit._errors import InvalidInputError
from thermokit.calib import dejitter_timestamps, least_squares_timestamps


def _arrivals(seed: int, n: int = 600, drop: float = 0.05, tail: float = 1.5):
    """True capture + minimal latency, and arrivals with positive heavy-tailed (Pareto) jitter."""
    rng = np.random.default_rng(seed)
    idx = np.arange(n)
    idx = idx[rng.random(n) >= drop]
    period, t0, latency = 1 / 29.97, 100.0 + rng.uniform(0, 1), 0.004
    true = t0 + idx * period + latency
    arrival = true + rng.pareto(tail, len(idx)) * 0.003
    return idx, arrival, true, period


def test_exact_line_is_recovered_when_some_frames_have_no_delay() -> None:
    i = np.arange(50)
    delay = np.where(i % 9 == 0, 0.0, 0.002 + 0.001 * (i % 4))
    delay[-1] = 0.0
    d = dejitter_timestamps(5.0 + 0.04 * i + delay)
    assert d.period_s == pytest.approx(0.04, abs=TRANSFORM_ATOL)
    assert d.offset_s == pytest.approx(5.0, abs=TRANSFORM_ATOL)
    assert np.all(d.delay_s >= 0)
    assert d.dropped == 0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_heavy_tailed_jitter_with_drops_beats_least_squares(seed: int) -> None:
    idx, arrival, true, period = _arrivals(seed)
    hull = dejitter_timestamps(arrival, idx)
    ols = least_squares_timestamps(arrival, idx)
    err_hull = np.abs(hull.timestamps_s - true).max()
    err_ols = np.abs(ols.timestamps_s - true).max()
    assert err_hull < DEJITTER_HULL_S
    assert err_hull < err_ols / 10
    assert hull.dropped == idx[-1] + 1 - len(idx)
    # uncertainty is of the right size: the true values are within a few σ
    assert abs(hull.period_s - period) / hull.period_sigma_s < DEJITTER_Z_MAX
    assert np.isfinite(hull.offset_sigma_s) and hull.offset_sigma_s > 0


def test_hull_vertices_lie_on_or_below_every_point() -> None:
    idx, arrival, _, _ = _arrivals(7, n=200)
    d = dejitter_timestamps(arrival, idx)
    assert np.all(arrival - d.timestamps_s >= -1e-12)
    assert len(d.hull_vertices) >= 2


def test_three_frames_are_enough_and_two_are_refused() -> None:
    d = dejitter_timestamps([0.0, 1.0, 2.0])
    assert d.period_s == pytest.approx(1.0)
    assert np.isnan(d.period_sigma_s)  # too few frames to subsample
    with pytest.raises(InvalidInputError, match="at least 3 frames"):
        dejitter_timestamps([0.0, 1.0])


def test_bad_indices_and_times_are_refused() -> None:
    t = [0.0, 0.1, 0.2, 0.3]
    with pytest.raises(InvalidInputError, match="appears twice"):
        dejitter_timestamps(t, [0, 1, 1, 2])
    with pytest.raises(InvalidInputError, match="out of order"):
        dejitter_timestamps(t, [0, 2, 1, 3])
    with pytest.raises(InvalidInputError, match="one index per arrival"):
        dejitter_timestamps(t, [0, 1, 2])
    with pytest.raises(InvalidInputError, match="non-finite"):
        dejitter_timestamps([0.0, np.nan, 0.2, 0.3])
    with pytest.raises(InvalidInputError, match="1-D"):
        dejitter_timestamps(np.zeros((3, 2)))
    with pytest.raises(InvalidInputError, match="do not increase"):
        dejitter_timestamps([0.3, 0.2, 0.1, 0.0])
    with pytest.raises(InvalidInputError, match="whole numbers"):
        dejitter_timestamps(t, [0.0, 1.5, 2.0, 3.0])
