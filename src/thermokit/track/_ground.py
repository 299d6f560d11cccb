"""Tracking fused detections on the ground plane: constant-velocity Kalman filter in metres."""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from thermokit._check import check_array, check_positive
from thermokit._errors import InvalidInputError
from thermokit.thermal import FrameInfo, require_frame_info
from thermokit.track._tracks import Tracks, TrackState

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


class GroundTracker:
    """Multi-target tracker for positions on the ground plane (metres).

    State per track: ``(x, y, vx, vy)`` (m, m/s) with a constant-velocity model driven by
    white acceleration noise. Each update predicts all tracks to the new timestamp, computes
    the squared Mahalanobis distance of every detection to every track's predicted position,
    gates pairs at the chi-square quantile ``gate_probability`` (2 degrees of freedom),
    assigns with ``scipy.optimize.linear_sum_assignment`` and corrects the matched tracks.
    Unmatched detections start tentative tracks; a tentative track is confirmed after
    ``confirm_hits`` consecutive hits and dropped at its first miss; a confirmed track coasts
    on prediction and is deleted after more than ``max_misses`` consecutive misses.

    Parameters
    ----------
    measurement_std_m : float
        Position noise of a detection when no per-detection covariance is given, metres.
    accel_std_mps2 : float
        Standard deviation of the (white) acceleration, m/s²: how fast people manoeuvre.
    initial_speed_std_mps : float
        Velocity uncertainty of a new track, m/s (walking is ~1.4 m/s).
    gate_probability : float
        Probability mass of the validation gate (0.99 -> d² <= 9.21).
    confirm_hits : int
    max_misses : int
    history_length : int
        Past positions kept per track (``Tracks.history``).
    """

    def __init__(
        self,
        *,
        measurement_std_m: float = 0.3,
        accel_std_mps2: float = 1.0,
        initial_speed_std_mps: float = 1.5,
        gate_probability: float = 0.99,
        confirm_hits: int = 3,
        max_misses: int = 5,
        history_length: int = 50,
    ) -> None:
        self.measurement_std_m = check_positive(measurement_std_m, "measurement_std_m")
        self.accel_std_mps2 = check_positive(accel_std_mps2, "accel_std_mps2")
        self.initial_speed_std_mps = check_positive(initial_speed_std_mps, "initial_speed_std_mps")
        if not 0.0 < gate_probability < 1.0:
            raise InvalidInputError(f"gate_probability must be in (0, 1), got {gate_probability}")
        if int(confirm_hits) < 1 or int(max_misses) < 0 or int(history_length) < 0:
            raise InvalidInputError("need confirm_hits >= 1, max_misses >= 0, history_length >= 0")
        self.gate_probability = float(gate_probability)
        self.gate_d2 = float(chi2.ppf(gate_probability, df=2))
        self.confirm_hits = int(confirm_hits)
        self.max_misses = int(max_misses)
        self.history_length = int(history_length)
        self.reset()

    def reset(self) -> None:
        """Forget all tracks; ids restart at 1."""
        self._time: float | None = None
        self._next_id = 1
        self._x = np.zeros((0, 4))
        self._p = np.zeros((0, 4, 4))
        self._id = np.zeros(0, np.int64)
        self._state = np.zeros(0, np.int8)
        self._hits = np.zeros(0, np.int64)
        self._misses = np.zeros(0, np.int64)
        self._history: dict[int, deque[tuple[float, float, float]]] = {}

    def update(
        self,
        positions_xy_m: np.ndarray,
        frame: FrameInfo | None = None,
        *,
        covariances_m2: np.ndarray | None = None,
        include_tentative: bool = False,
    ) -> Tracks:
        """Advance to ``frame.time_s`` and take this time's detections.

        Parameters
        ----------
        positions_xy_m : (N, 2) float64, metres
            Fused detections on the ground plane (N may be 0).
        frame : FrameInfo
            Required: ``time_s`` is the time of the detections, seconds, never earlier than
            the previous call's (``index`` and ``blind_columns`` are not used).
        covariances_m2 : (N, 2, 2) float64, m², optional
            Per-detection position covariance (default ``measurement_std_m²·I``).
        include_tentative : bool
            Also return tentative tracks.

        Returns
        -------
        Tracks
            Confirmed tracks (updated or coasting) at ``frame.time_s``.

        Raises
        ------
        InvalidInputError
            No ``frame``, a time earlier than the previous one, or arrays of the wrong shape.
        """
        frame = require_frame_info(
            frame, "GroundTracker.update()", "the detections' time", "index, time_s"
        )
        z = check_array(positions_xy_m, "positions_xy_m", (None, 2))
        n = len(z)
        if covariances_m2 is None:
            r = np.broadcast_to(np.eye(2) * self.measurement_std_m**2, (n, 2, 2))
        else:
            r = check_array(covariances_m2, "covariances_m2", (n, 2, 2))
            if np.any(np.linalg.eigvalsh(0.5 * (r + r.transpose(0, 2, 1)))[:, 0] <= 0):
                raise InvalidInputError("covariances_m2 must be symmetric positive definite")
        t = frame.time_s  # finite (FrameInfo checks it)
        if self._time is not None and t < self._time:
            raise InvalidInputError(
                f"frame.time_s {t} is earlier than the previous update ({self._time}): feed "
                "detections in time order"
            )
        dt = 0.0 if self._time is None else t - self._time
        self._time = t
        self._predict(dt)

        rows, cols = self._associate(z, r)
        matched = np.zeros(len(self._id), bool)
        matched[rows] = True
        if rows.size:
            self._correct(rows, z[cols], r[cols])
            self._hits[rows] += 1
            self._misses[rows] = 0
            promote = rows[
                (self._state[rows] == TrackState.TENTATIVE)
                & (self._hits[rows] >= self.confirm_hits)
            ]
            self._state[promote] = TrackState.CONFIRMED
        self._misses[~matched] += 1
        dead = (~matched & (self._state == TrackState.TENTATIVE)) | (self._misses > self.max_misses)
        for tid in self._id[dead]:
            self._history.pop(int(tid), None)
        self._keep(~dead)

        new = np.ones(n, bool)
        new[cols] = False
        self._start(z[new], r[new])
        if self.history_length:  # history holds the corrected positions of hits only
            for i in np.flatnonzero(self._misses == 0):
                x_m, y_m = self._x[i, :2]
                self._history[int(self._id[i])].append((t, float(x_m), float(y_m)))
        return self._snapshot(include_tentative)

    # -- filter steps ----------------------------------------------------------------------

    def _predict(self, dt: float) -> None:
        if dt == 0.0 or len(self._id) == 0:
            return
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q1 = self.accel_std_mps2**2 * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
        q = np.zeros((4, 4))
        q[np.ix_([0, 2], [0, 2])] = q1
        q[np.ix_([1, 3], [1, 3])] = q1
        self._x = self._x @ f.T
        self._p = f @ self._p @ f.T + q

    def _associate(self, z: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gated minimum-Mahalanobis assignment: track rows, detection columns."""
        if len(self._id) == 0 or len(z) == 0:
            return np.zeros(0, np.intp), np.zeros(0, np.intp)
        nu = z[None, :, :] - self._x[:, None, :2]  # (T, N, 2)
        s = self._p[:, None, :2, :2] + r[None, :, :, :]  # (T, N, 2, 2)
        d2 = np.einsum("tni,tni->tn", nu, np.linalg.solve(s, nu[..., None])[..., 0])
        cost = np.where(d2 <= self.gate_d2, d2, self.gate_d2 * 1e3)
        rows, cols = linear_sum_assignment(cost)
        ok = d2[rows, cols] <= self.gate_d2
        return rows[ok], cols[ok]

    def _correct(self, rows: np.ndarray, z: np.ndarray, r: np.ndarray) -> None:
        x, p = self._x[rows], self._p[rows]
        s = p[:, :2, :2] + r
        pht = p[:, :, :2]  # (M, 4, 2)
        gain = np.linalg.solve(s, pht.transpose(0, 2, 1)).transpose(0, 2, 1)
        nu = z - x[:, :2]
        self._x[rows] = x + (gain @ nu[:, :, None])[:, :, 0]
        ikh = np.eye(4)[None] - gain @ _H[None]
        # Joseph form: stays symmetric positive definite
        self._p[rows] = ikh @ p @ ikh.transpose(0, 2, 1) + gain @ r @ gain.transpose(0, 2, 1)

    def _start(self, z: np.ndarray, r: np.ndarray) -> None:
        m = len(z)
        if m == 0:
            return
        x = np.zeros((m, 4))
        x[:, :2] = z
        p = np.zeros((m, 4, 4))
        p[:, :2, :2] = r
        p[:, 2, 2] = p[:, 3, 3] = self.initial_speed_std_mps**2
        ids = np.arange(self._next_id, self._next_id + m)
        self._next_id += m
        state = TrackState.CONFIRMED if self.confirm_hits <= 1 else TrackState.TENTATIVE
        self._x = np.concatenate([self._x, x])
        self._p = np.concatenate([self._p, p])
        self._id = np.concatenate([self._id, ids])
        self._state = np.concatenate([self._state, np.full(m, state, np.int8)])
        self._hits = np.concatenate([self._hits, np.ones(m, np.int64)])
        self._misses = np.concatenate([self._misses, np.zeros(m, np.int64)])
        for tid in ids:
            self._history[int(tid)] = deque(maxlen=self.history_length)

    def _keep(self, keep: np.ndarray) -> None:
        self._x, self._p, self._id = self._x[keep], self._p[keep], self._id[keep]
        self._state, self._hits, self._misses = (
            self._state[keep],
            self._hits[keep],
            self._misses[keep],
        )

    def _snapshot(self, include_tentative: bool) -> Tracks:
        sel = (
            np.ones(len(self._id), bool)
            if include_tentative
            else self._state == TrackState.CONFIRMED
        )
        idx = np.flatnonzero(sel)
        return Tracks(
            self._time if self._time is not None else 0.0,
            self._id[idx].copy(),
            self._state[idx].copy(),
            self._x[idx, :2].copy(),
            self._x[idx, 2:].copy(),
            self._p[idx].copy(),
            self._hits[idx].copy(),
            self._misses[idx].copy(),
            [
                np.array(self._history.get(int(i), ()), dtype=np.float64).reshape(-1, 3)
                for i in self._id[idx]
            ],
        )
