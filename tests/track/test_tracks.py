"""The Track / Tracks currency."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.track import Track, Tracks, TrackState


def _tracks(n: int = 3, t: float = 1.5) -> Tracks:
    return Tracks(
        t,
        np.arange(1, n + 1),
        np.full(n, TrackState.CONFIRMED),
        np.arange(2 * n, dtype=float).reshape(n, 2),
        np.ones((n, 2)),
        np.tile(np.eye(4), (n, 1, 1)),
        np.full(n, 4),
        np.zeros(n, int),
        [np.array([[t, float(i), 0.0]]) for i in range(n)],
    )


def test_indexing_iteration_empty_merge() -> None:
    tr = _tracks()
    assert len(tr) == 3
    sub = tr[tr.track_id > 1]
    np.testing.assert_array_equal(sub.track_id, [2, 3])
    np.testing.assert_array_equal(sub.history[0], [[1.5, 1.0, 0.0]])
    one = next(iter(tr))
    assert isinstance(one, Track) and one.track_id == 1 and one.state is TrackState.CONFIRMED
    np.testing.assert_array_equal(one.position_xy_m, [0, 1])
    assert len(Tracks.empty(2.0)) == 0 and Tracks.empty(2.0).timestamp_s == 2.0
    merged = Tracks.merge([tr, _tracks(1)])
    assert len(merged) == 4 and len(merged.history) == 4
    assert len(tr[np.array([], int)]) == 0


def test_validation() -> None:
    with pytest.raises(InvalidInputError, match=r"position_xy_m must have shape \(2, 2\)"):
        Tracks(
            0.0,
            [1, 2],
            [1, 1],
            np.zeros((3, 2)),
            np.zeros((2, 2)),
            np.zeros((2, 4, 4)),
            [1, 1],
            [0, 0],
        )
    with pytest.raises(InvalidInputError, match="different times"):
        Tracks.merge([_tracks(t=1.0), _tracks(t=2.0)])
    with pytest.raises(InvalidInputError, match="boolean mask"):
        _tracks()[np.array([True])]
