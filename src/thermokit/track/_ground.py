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


def cv_predict(
    x: np.ndarray, p: np.ndarray, dt: np.ndarray, accel_std_mps2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity prediction of stacked states ``(x, y, vx, vy)``.

    ``x`` (T, 4), ``p`` (T, 4, 4), ``dt`` (T,) seconds per track; white acceleration noise
    of ``accel_std_mps2`` (the discrete ``Q = q·[[dt⁴/4, dt³/2], [dt³/2, dt²]]`` per axis).
    """
    t = len(x)
    f = np.broadcast_to(np.eye(4), (t, 4, 4)).copy()
    f[:, 0, 2] = f[:, 1, 3] = dt
    q = np.zeros((t, 4, 4))
    a2 = accel_std_mps2**2
    for i, j in ((0, 2), (1, 3)):
        q[:, i, i] = a2 * dt**4 / 4
        q[:, i, j] = q[:, j, i] = a2 * dt**3 / 2
        q[:, j, j] = a2 * dt**2
    x_new = np.einsum("tij,tj->ti", f, x)
    p_new = f @ p @ f.transpose(0, 2, 1) + q
    return x_new, p_new


def cv_correct(
    x: np.ndarray, p: np.ndarray, z: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman correction of stacked states (M, 4) / (M, 4, 4) with positions ``z`` (M, 2).

    ``r`` (M, 2, 2) is the measurement covariance; Joseph form (stays symmetric positive
    definite).
    """
    s = p[:, :2, :2] + r
    pht = p[:, :, :2]  # (M, 4, 2)
    gain = np.linalg.solve(s, pht.transpose(0, 2, 1)).transpose(0, 2, 1)
    nu = z - x[:, :2]
    x_new = x + (gain @ nu[:, :, None])[:, :, 0]
    ikh = np.eye(4)[None] - gain @ _H[None]
    p_new = ikh @ p @ ikh.transpose(0, 2, 1) + gain @ r @ gain.transpose(0, 2, 1)
    return x_new, p_new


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
        self._x, self._p = cv_predict(
            self._x, self._p, np.full(len(self._id), dt), self.accel_std_mps2
        )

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
        self._x[rows], self._p[rows] = cv_correct(self._x[rows], self._p[rows], z, r)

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


class GroundFilter:
    """Constant-velocity Kalman filter in metres for tracks whose ids another tracker assigns.

    :class:`GroundTracker` associates detections itself; here the association is given (a
    box tracker's ids, e.g. PanoTherm's ByteTrack in the panorama) and only each track's
    ground position is filtered: state ``(x, y, vx, vy)`` per id, the same model and
    equations as :class:`GroundTracker` (:func:`cv_predict`, :func:`cv_correct`), each
    measurement with its own covariance (the Localizer's ``position_cov_m2``: a position
    from hidden feet counts for less than one from visible feet).

    A measurement whose squared Mahalanobis distance to the prediction exceeds the
    chi-square quantile ``gate_probability`` (2 degrees of freedom) is not used; after
    ``max_rejections`` such measurements in a row the track restarts from the latest one
    (the prediction, not the measurements, was wrong). A track not measured for
    ``forget_after_s`` is forgotten.

    Parameters
    ----------
    accel_std_mps2 : float
        White acceleration noise, m/s² (process noise; how fast people manoeuvre, plus
        the vehicle's own acceleration in its frame). 2.0 was chosen on simulated drives
        (``benchmarks/bench_panotherm_metric.py``, seeds 0 and 1) over 0.5 and 1.0.
    initial_speed_std_mps : float
        Velocity uncertainty of a new track, m/s.
    gate_probability : float
        Validation gate; 0.9999 → d² ≤ 18.4.
    max_rejections : int
        Gated-out measurements in a row after which the track restarts.
    forget_after_s : float
        Seconds without a measurement after which a track is dropped.
    history_length : int
        Filtered positions kept per track (``Tracks.history``; 0 = none, the default: the
        conversion per call costs more than the filter).
    """

    def __init__(
        self,
        *,
        accel_std_mps2: float = 2.0,
        initial_speed_std_mps: float = 1.5,
        gate_probability: float = 0.9999,
        max_rejections: int = 3,
        forget_after_s: float = 3.0,
        history_length: int = 0,
    ) -> None:
        self.accel_std_mps2 = check_positive(accel_std_mps2, "accel_std_mps2")
        self.initial_speed_std_mps = check_positive(initial_speed_std_mps, "initial_speed_std_mps")
        if not 0.0 < gate_probability < 1.0:
            raise InvalidInputError(f"gate_probability must be in (0, 1), got {gate_probability}")
        if int(max_rejections) < 1 or int(history_length) < 0:
            raise InvalidInputError("need max_rejections >= 1 and history_length >= 0")
        self.gate_d2 = float(chi2.ppf(gate_probability, df=2))
        self.max_rejections = int(max_rejections)
        self.forget_after_s = check_positive(forget_after_s, "forget_after_s")
        self.history_length = int(history_length)
        self.reset()

    def reset(self) -> None:
        """Forget every track."""
        self._state: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}  # x, P, time
        self._seen: dict[int, float] = {}  # time of the last measurement used
        self._hits: dict[int, int] = {}
        self._rejected: dict[int, int] = {}
        self._history: dict[int, deque[tuple[float, float, float]]] = {}
        self._time: float | None = None

    def update(
        self,
        track_ids: np.ndarray,
        positions_xy_m: np.ndarray,
        covariances_m2: np.ndarray,
        frame: FrameInfo | None = None,
    ) -> Tracks:
        """Predict every given track to ``frame.time_s`` and correct it with its measurement.

        Parameters
        ----------
        track_ids : (N,) int
            Distinct track ids (≥ 0).
        positions_xy_m : (N, 2) float64, metres
            Measured positions; a row with NaN means "no measurement" (the track is only
            predicted, e.g. it coasts through a blind sector or could not be localised).
        covariances_m2 : (N, 2, 2) float64, m²
            Their covariances; a row that is not finite and positive definite is "no
            measurement" too.
        frame : FrameInfo
            Required: ``time_s``, never earlier than the previous call's.

        Returns
        -------
        Tracks
            One entry per given id that has a state (in the order given; an id first seen
            without a measurement has none): filtered position, velocity, 4×4 covariance,
            ``hits`` (measurements used), ``misses`` (1 if this call's measurement was
            missing or gated out) and the filtered positions of past calls in ``history``.

        Raises
        ------
        InvalidInputError
            No ``frame``, a time earlier than the previous one, arrays of the wrong shape,
            negative or repeated ids.
        """
        frame = require_frame_info(
            frame, "GroundFilter.update()", "the measurements' time", "index, time_s"
        )
        ids = np.asarray(track_ids)
        if ids.ndim != 1 or (ids.size and ids.dtype.kind not in "iu"):
            raise InvalidInputError(f"track_ids must be (N,) int, got {ids.dtype} {ids.shape}")
        n = len(ids)
        if n and (ids.min() < 0 or len(np.unique(ids)) != n):
            raise InvalidInputError("track_ids must be distinct and >= 0 (one row per track)")
        z = check_array(positions_xy_m, "positions_xy_m", (n, 2), finite=False)
        r = check_array(covariances_m2, "covariances_m2", (n, 2, 2), finite=False)
        t = frame.time_s
        if self._time is not None and t < self._time:
            raise InvalidInputError(
                f"frame.time_s {t} is earlier than the previous update ({self._time}): feed "
                "measurements in time order"
            )
        self._time = t
        for tid in [k for k, seen in self._seen.items() if t - seen > self.forget_after_s]:
            for table in (self._state, self._seen, self._hits, self._rejected, self._history):
                table.pop(tid, None)
        usable = np.all(np.isfinite(z), axis=1) & np.all(np.isfinite(r), axis=(1, 2))
        sym = 0.5 * (r + r.transpose(0, 2, 1))
        with np.errstate(invalid="ignore"):  # 2×2 positive definite: a > 0 and det > 0
            usable &= (sym[:, 0, 0] > 0) & (sym[:, 0, 0] * sym[:, 1, 1] - sym[:, 0, 1] ** 2 > 0)
        known = np.array([int(i) in self._state for i in ids], bool)
        rows = np.flatnonzero(known)
        out_x = np.full((n, 4), np.nan)
        out_p = np.full((n, 4, 4), np.nan)
        missed = np.ones(n, np.int64)
        if rows.size:
            x = np.stack([self._state[int(ids[i])][0] for i in rows])
            p = np.stack([self._state[int(ids[i])][1] for i in rows])
            dt = np.array([t - self._state[int(ids[i])][2] for i in rows])
            x, p = cv_predict(x, p, dt, self.accel_std_mps2)
            meas = usable[rows]
            if meas.any():
                m = np.flatnonzero(meas)
                nu = z[rows[m]] - x[m, :2]
                s = p[m, :2, :2] + sym[rows[m]]
                d2 = np.einsum("ni,ni->n", nu, np.linalg.solve(s, nu[..., None])[..., 0])
                inside = d2 <= self.gate_d2
                take = m[inside]
                if take.size:
                    x[take], p[take] = cv_correct(x[take], p[take], z[rows[take]], sym[rows[take]])
                for k, ok in zip(m, inside, strict=True):
                    tid = int(ids[rows[k]])
                    if ok:
                        self._rejected[tid] = 0
                        continue
                    self._rejected[tid] = self._rejected.get(tid, 0) + 1
                    if self._rejected[tid] >= self.max_rejections:  # restart from the data
                        x[k], p[k] = self._initial(z[rows[k]], sym[rows[k]])
                        self._rejected[tid] = 0
                        self._history[tid].clear()
                        inside[list(m).index(k)] = True
                missed[rows[m[inside]]] = 0
            out_x[rows], out_p[rows] = x, p
        new = np.flatnonzero(~known & usable)
        for i in new:
            out_x[i], out_p[i] = self._initial(z[i], sym[i])
            missed[i] = 0
        have = np.flatnonzero(known | usable)
        for i in have:
            tid = int(ids[i])
            self._state[tid] = (out_x[i].copy(), out_p[i].copy(), t)
            if missed[i] == 0:
                self._seen[tid] = t
                self._hits[tid] = self._hits.get(tid, 0) + 1
            self._seen.setdefault(tid, t)
            hist = self._history.setdefault(tid, deque(maxlen=self.history_length))
            if self.history_length:
                hist.append((t, float(out_x[i, 0]), float(out_x[i, 1])))
        return Tracks(
            t,
            ids[have].astype(np.int64),
            np.full(len(have), TrackState.CONFIRMED, np.int8),
            out_x[have, :2],
            out_x[have, 2:],
            out_p[have],
            np.array([self._hits.get(int(ids[i]), 0) for i in have], np.int64),
            missed[have],
            [np.array(self._history[int(ids[i])], np.float64).reshape(-1, 3) for i in have],
        )

    def rotate(self, yaw_change_rad: float) -> None:
        """The vehicle turned by ``yaw_change_rad`` (+ = left) since the last update.

        Every track's state is moved into the new vehicle frame: position, velocity and
        covariance rotated by −``yaw_change_rad`` about the vehicle origin (ego-motion
        compensation; the vehicle's translation stays in the constant-velocity model).

        Raises
        ------
        InvalidInputError
            A yaw change that is not finite.
        """
        a = float(yaw_change_rad)
        if not np.isfinite(a):
            raise InvalidInputError(f"rotate() needs a finite yaw change, got {yaw_change_rad}")
        if a == 0.0 or not self._state:
            return
        c, s = np.cos(-a), np.sin(-a)
        rot = np.zeros((4, 4))
        rot[:2, :2] = rot[2:, 2:] = [[c, -s], [s, c]]
        for tid, (x, p, t) in self._state.items():
            self._state[tid] = (rot @ x, rot @ p @ rot.T, t)

    def _initial(self, z: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.zeros(4)
        x[:2] = z
        p = np.zeros((4, 4))
        p[:2, :2] = r
        p[2, 2] = p[3, 3] = self.initial_speed_std_mps**2
        return x, p
