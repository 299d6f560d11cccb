"""The vehicle's own motion signals (CAN / IMU): ``vehicle.csv`` in a recording folder.

Header ``time_s,yaw_rate_rad_s,speed_mps``; one row per sample, sorted by time, on the same
clock as ``frames.csv``'s ``timestamp_s``. ``yaw_rate_rad_s`` is the vehicle's rotation rate
about its z axis (up; positive = turning left, counter-clockwise seen from above),
``speed_mps`` its forward speed (empty = unknown). Written by ``thermokit sim`` for vehicle
scenarios and by users from their CAN bus or IMU logs (see ``docs/recording-format.md``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError

#: The file's name inside a recording folder.
VEHICLE_FILE = "vehicle.csv"
_COLUMNS = ("time_s", "yaw_rate_rad_s", "speed_mps")


@dataclass(frozen=True, eq=False)
class VehicleSignals:
    """Yaw rate and speed samples of the vehicle over time.

    Parameters
    ----------
    time_s : (N,) float64, seconds, strictly increasing, N ≥ 2.
    yaw_rate_rad_s : (N,) float64, rad/s about the vehicle's z axis (+ = left turn).
    speed_mps : (N,) float64, m/s forward (NaN = unknown); default all NaN.

    Raises
    ------
    InvalidInputError
        Different lengths, fewer than 2 samples, times not finite and strictly increasing,
        or a yaw rate that is not finite.

    Examples
    --------
    A vehicle turning left at 0.5 rad/s for 2 s:

    >>> s = VehicleSignals([0.0, 1.0, 2.0], [0.5, 0.5, 0.5])
    >>> round(s.yaw_change_rad(0.5, 1.5), 6)
    0.5
    """

    time_s: np.ndarray
    yaw_rate_rad_s: np.ndarray
    speed_mps: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.time_s, dtype=np.float64).ravel()
        w = np.asarray(self.yaw_rate_rad_s, dtype=np.float64).ravel()
        v = (
            np.full(len(t), np.nan)
            if self.speed_mps is None
            else np.asarray(self.speed_mps, dtype=np.float64).ravel()
        )
        if not (len(t) == len(w) == len(v)):
            raise InvalidInputError(
                f"time_s, yaw_rate_rad_s and speed_mps must have the same length, got "
                f"{len(t)}, {len(w)} and {len(v)}"
            )
        if len(t) < 2:
            raise InvalidInputError(
                f"vehicle signals need at least 2 samples to integrate the yaw rate, got {len(t)}"
            )
        if not np.isfinite(t).all() or not (np.diff(t) > 0).all():
            raise InvalidInputError("time_s must be finite and strictly increasing: sort the rows")
        if not np.isfinite(w).all():
            raise InvalidInputError(
                "yaw_rate_rad_s must be finite everywhere: drop the rows without a yaw rate"
            )
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "yaw_rate_rad_s", w)
        object.__setattr__(self, "speed_mps", v)
        # cumulative yaw at each sample (trapezoids of the linearly interpolated rate)
        yaw = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
        object.__setattr__(self, "_yaw", yaw)

    def __len__(self) -> int:
        return len(self.time_s)

    def _yaw_at(self, t: np.ndarray) -> np.ndarray:
        """Integrated yaw (rad) at times ``t``, constant rate beyond the samples."""
        ts, w, yaw = self.time_s, self.yaw_rate_rad_s, self._yaw  # type: ignore[attr-defined]
        tc = np.clip(t, ts[0], ts[-1])
        k = np.clip(np.searchsorted(ts, tc, side="right") - 1, 0, len(ts) - 2)
        dt = tc - ts[k]
        rate = w[k] + (w[k + 1] - w[k]) * dt / (ts[k + 1] - ts[k])
        inside = yaw[k] + 0.5 * (w[k] + rate) * dt
        return (
            inside
            + np.where(t < ts[0], (t - ts[0]) * w[0], 0.0)
            + np.where(t > ts[-1], (t - ts[-1]) * w[-1], 0.0)
        )

    def covers(self, t0_s: float, t1_s: float) -> bool:
        """Whether both times lie within the samples (no extrapolation needed)."""
        lo, hi = self.time_s[0], self.time_s[-1]
        return bool(lo <= min(t0_s, t1_s) and max(t0_s, t1_s) <= hi)

    def yaw_change_rad(self, t0_s: float, t1_s: float) -> float:
        """The vehicle's yaw change from ``t0_s`` to ``t1_s``, radians (+ = turned left).

        The integral of the linearly interpolated yaw rate; outside the samples the first /
        last rate is held (check :meth:`covers` to refuse extrapolation).
        """
        a, b = self._yaw_at(np.array([float(t0_s), float(t1_s)]))
        return float(b - a)


def read_vehicle_signals(path: str | Path) -> VehicleSignals:
    """Read ``vehicle.csv`` (a file, or a recording folder holding one).

    Raises
    ------
    ThermokitIOError
        The file is missing, has no ``time_s`` / ``yaw_rate_rad_s`` column, or a value that
        is not a number; the message names the row.
    InvalidInputError
        Fewer than 2 rows, times not increasing (see :class:`VehicleSignals`).
    """
    p = Path(path)
    if p.is_dir():
        p = p / VEHICLE_FILE
    if not p.is_file():
        raise ThermokitIOError(
            f"no vehicle signals at {p}: write {VEHICLE_FILE} with the header "
            "time_s,yaw_rate_rad_s,speed_mps (docs/recording-format.md)"
        )
    cols: dict[str, list[float]] = {c: [] for c in _COLUMNS}
    with p.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        missing = [c for c in _COLUMNS[:2] if c not in (reader.fieldnames or ())]
        if missing:
            raise ThermokitIOError(
                f"{p} lacks the column(s) {', '.join(missing)}: the header must be "
                "time_s,yaw_rate_rad_s[,speed_mps]"
            )
        for line, row in enumerate(reader, start=2):
            try:
                for c in _COLUMNS:
                    text = (row.get(c) or "").strip()
                    cols[c].append(float(text) if text else math.nan)
            except ValueError as exc:
                raise ThermokitIOError(f"{p}, line {line}: not a number ({exc})") from exc
    return VehicleSignals(*(np.array(cols[c], dtype=np.float64) for c in _COLUMNS))


def write_vehicle_signals(path: str | Path, signals: VehicleSignals) -> Path:
    """Write ``signals`` as ``vehicle.csv`` (into ``path`` when a folder); returns the file."""
    if not isinstance(signals, VehicleSignals):
        raise InvalidInputError(
            f"write_vehicle_signals takes VehicleSignals, got {type(signals).__name__}"
        )
    p = Path(path)
    if p.is_dir():
        p = p / VEHICLE_FILE
    speed = signals.speed_mps if signals.speed_mps is not None else np.full(len(signals), np.nan)
    with p.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(_COLUMNS)
        for row in zip(signals.time_s, signals.yaw_rate_rad_s, speed, strict=True):
            w.writerow([repr(float(v)) if math.isfinite(v) else "" for v in row])
    return p
