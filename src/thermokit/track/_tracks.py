"""The ``Track`` / ``Tracks`` currency: ground-plane tracks in metres."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from thermokit._check import check_array
from thermokit._errors import InvalidInputError


class TrackState(IntEnum):
    """Life cycle of a track."""

    TENTATIVE = 0  # not yet enough hits to be reported as an object
    CONFIRMED = 1  # reported; updated or coasting on prediction
    DELETED = 2  # too many misses (only in the history of a tracker, never reported)


@dataclass(frozen=True, eq=False)
class Track:
    """One ground-plane track.

    Attributes
    ----------
    track_id : int
    state : TrackState
    position_xy_m : (2,) float64, metres, world / vehicle frame (x forward, y left)
    velocity_xy_mps : (2,) float64, metres per second
    covariance : (4, 4) float64
        Of the state ``(x, y, vx, vy)`` in m, m/s.
    hits : int
        Updates with a detection so far.
    misses : int
        Consecutive frames without a detection.
    history : (K, 3) float64
        ``timestamp_s, x_m, y_m`` of the last updates (oldest first).
    """

    track_id: int
    state: TrackState
    position_xy_m: np.ndarray
    velocity_xy_mps: np.ndarray
    covariance: np.ndarray
    hits: int
    misses: int
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


@dataclass(frozen=True, eq=False, init=False)
class Tracks:
    """M ground-plane tracks at one time, as parallel arrays.

    Parameters
    ----------
    timestamp_s : float
        Time of the state (sensor clock, seconds).
    track_id : (M,) int64
    state : (M,) int8
        :class:`TrackState` values.
    position_xy_m : (M, 2) float64, metres
    velocity_xy_mps : (M, 2) float64, metres per second
    covariance : (M, 4, 4) float64
        State ``(x, y, vx, vy)`` covariance.
    hits, misses : (M,) int64
    history : list of (K_i, 3) float64, optional
        Per-track ``timestamp_s, x_m, y_m`` of past updates (empty arrays when not kept).
    """

    # ``history`` is optional in ``__init__``; once built it always holds M arrays.
    timestamp_s: float
    track_id: np.ndarray
    state: np.ndarray
    position_xy_m: np.ndarray
    velocity_xy_mps: np.ndarray
    covariance: np.ndarray
    hits: np.ndarray
    misses: np.ndarray
    history: list[np.ndarray]

    def __init__(
        self,
        timestamp_s: float,
        track_id: np.ndarray,
        state: np.ndarray,
        position_xy_m: np.ndarray,
        velocity_xy_mps: np.ndarray,
        covariance: np.ndarray,
        hits: np.ndarray,
        misses: np.ndarray,
        history: Sequence[np.ndarray] | None = None,
    ) -> None:
        tid = np.asarray(track_id)
        if tid.ndim != 1 or (tid.size and tid.dtype.kind not in "iu"):
            raise InvalidInputError(f"track_id must be (M,) int, got {tid.dtype} {tid.shape}")
        m = tid.shape[0]
        object.__setattr__(self, "timestamp_s", float(timestamp_s))
        object.__setattr__(self, "track_id", tid.astype(np.int64))
        object.__setattr__(self, "state", check_array(state, "state", (m,), dtype=np.int8))
        object.__setattr__(
            self, "position_xy_m", check_array(position_xy_m, "position_xy_m", (m, 2))
        )
        object.__setattr__(
            self, "velocity_xy_mps", check_array(velocity_xy_mps, "velocity_xy_mps", (m, 2))
        )
        object.__setattr__(self, "covariance", check_array(covariance, "covariance", (m, 4, 4)))
        object.__setattr__(self, "hits", check_array(hits, "hits", (m,), dtype=np.int64))
        object.__setattr__(self, "misses", check_array(misses, "misses", (m,), dtype=np.int64))
        if history is None:
            history = [np.zeros((0, 3)) for _ in range(m)]
        if len(history) != m:
            raise InvalidInputError(f"history must have {m} entries, got {len(history)}")
        object.__setattr__(self, "history", [np.asarray(h, dtype=np.float64) for h in history])

    @classmethod
    def empty(cls, timestamp_s: float = 0.0) -> Tracks:
        """No tracks."""
        return cls(
            timestamp_s,
            np.zeros(0, np.int64),
            np.zeros(0, np.int8),
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            np.zeros((0, 4, 4)),
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
        )

    @classmethod
    def merge(cls, items: Sequence[Tracks]) -> Tracks:
        """Concatenate tracks of the same time (e.g. from several trackers)."""
        items = list(items)
        if not items:
            return cls.empty()
        times = {t.timestamp_s for t in items}
        if len(times) > 1:
            raise InvalidInputError(f"cannot merge Tracks of different times: {sorted(times)}")
        return cls(
            items[0].timestamp_s,
            np.concatenate([t.track_id for t in items]),
            np.concatenate([t.state for t in items]),
            np.concatenate([t.position_xy_m for t in items]),
            np.concatenate([t.velocity_xy_mps for t in items]),
            np.concatenate([t.covariance for t in items]),
            np.concatenate([t.hits for t in items]),
            np.concatenate([t.misses for t in items]),
            [h for t in items for h in t.history],
        )

    def __len__(self) -> int:
        return int(self.track_id.shape[0])

    def __getitem__(self, index: np.ndarray | Sequence[int] | slice) -> Tracks:
        """Select by boolean mask (M,), integer indices or a slice."""
        if not isinstance(index, slice):
            index = np.asarray(index)
            if index.dtype == bool and index.shape != (len(self),):
                raise InvalidInputError(
                    f"boolean mask must have shape ({len(self)},), got {index.shape}"
                )
            if index.size == 0:
                index = index.astype(np.intp) if index.dtype != bool else index
        positions = np.arange(len(self))[index]
        return Tracks(
            self.timestamp_s,
            self.track_id[index],
            self.state[index],
            self.position_xy_m[index],
            self.velocity_xy_mps[index],
            self.covariance[index],
            self.hits[index],
            self.misses[index],
            [self.history[i] for i in np.atleast_1d(positions)],
        )

    def __iter__(self) -> Iterator[Track]:
        for i in range(len(self)):
            yield self.track(i)

    def track(self, i: int) -> Track:
        """The i-th track as a :class:`Track`."""
        return Track(
            int(self.track_id[i]),
            TrackState(int(self.state[i])),
            self.position_xy_m[i].copy(),
            self.velocity_xy_mps[i].copy(),
            self.covariance[i].copy(),
            int(self.hits[i]),
            int(self.misses[i]),
            self.history[i].copy(),
        )

    def __repr__(self) -> str:
        return f"Tracks(n={len(self)}, t={self.timestamp_s:.3f} s)"
