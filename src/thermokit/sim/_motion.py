"""Trajectories: where an object is at time t (ground plane, world frame, metres, seconds).

Every trajectory has ``state(t_s) -> (x_m, y_m, heading_rad, speed_mps)`` and
``pose(t_s) -> (4, 4) world_from_object`` (object frame: x forward along the heading, y left,
z up, origin on the ground).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from thermokit._errors import InvalidInputError


def _pose(x: float, y: float, z: float, heading: float) -> np.ndarray:
    c, s = np.cos(heading), np.sin(heading)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:3, 3] = (x, y, z)
    return out


@dataclass(frozen=True)
class Stationary:
    """An object standing still at ``(x_m, y_m)`` facing ``heading_rad``."""

    x_m: float
    y_m: float
    heading_rad: float = 0.0
    z_m: float = 0.0

    def state(self, t_s: float) -> tuple[float, float, float, float]:
        return self.x_m, self.y_m, self.heading_rad, 0.0

    def pose(self, t_s: float) -> np.ndarray:
        return _pose(self.x_m, self.y_m, self.z_m, self.heading_rad)


@dataclass(frozen=True, init=False)
class WaypointPath:
    """Walk / drive through waypoints at constant speeds, optionally waiting at each one.

    Parameters
    ----------
    points_xy : (K, 2) float64, metres, world frame, K ≥ 2.
    speed_mps : one speed > 0 for every segment, or K − 1 speeds.
    dwell_s : time spent standing at each waypoint (one value or K values), ≥ 0; the first
        entry delays the start.
    start_s : when the object is at the first waypoint.

    Before ``start_s`` the object waits at the first point, after the end at the last one.
    """

    # ``speed_mps`` may be one value in ``__init__``; once built it holds the K − 1 speeds.
    points_xy: np.ndarray
    speed_mps: tuple[float, ...]
    dwell_s: float | tuple[float, ...]
    start_s: float
    z_m: float
    _times: np.ndarray = field(init=False, repr=False)
    _heading: np.ndarray = field(init=False, repr=False)

    def __init__(
        self,
        points_xy: np.ndarray,
        speed_mps: float | tuple[float, ...] = 1.4,
        dwell_s: float | tuple[float, ...] = 0.0,
        start_s: float = 0.0,
        z_m: float = 0.0,
    ) -> None:
        object.__setattr__(self, "dwell_s", dwell_s)
        object.__setattr__(self, "start_s", start_s)
        object.__setattr__(self, "z_m", z_m)
        pts = np.asarray(points_xy, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise InvalidInputError(
                f"points_xy must be (K, 2) finite metres with K >= 2, got shape {pts.shape}"
            )
        k = len(pts)
        speeds = np.broadcast_to(np.asarray(speed_mps, dtype=np.float64), (k - 1,))
        dwell = np.broadcast_to(np.asarray(dwell_s, dtype=np.float64), (k,))
        if not np.all(speeds > 0) or not np.all(np.isfinite(speeds)):
            raise InvalidInputError(f"speed_mps must be > 0, got {speed_mps!r}")
        if not np.all(dwell >= 0):
            raise InvalidInputError(f"dwell_s must be >= 0, got {dwell_s!r}")
        seg = np.diff(pts, axis=0)
        length = np.linalg.norm(seg, axis=1)
        if np.any(length == 0):
            raise InvalidInputError("consecutive waypoints must differ (a zero-length segment)")
        # times: arrive[i], leave[i] at waypoint i
        arrive, leave = np.empty(k), np.empty(k)
        t = float(self.start_s)
        for i in range(k):
            arrive[i] = t
            t += dwell[i]
            leave[i] = t
            if i < k - 1:
                t += length[i] / speeds[i]
        object.__setattr__(self, "points_xy", pts)
        object.__setattr__(self, "_times", np.stack([arrive, leave], 1))
        object.__setattr__(self, "_heading", np.arctan2(seg[:, 1], seg[:, 0]))
        object.__setattr__(self, "speed_mps", tuple(float(s) for s in speeds))

    @property
    def end_s(self) -> float:
        """When the object reaches the last waypoint."""
        return float(self._times[-1, 0])

    def state(self, t_s: float) -> tuple[float, float, float, float]:
        arrive, leave = self._times[:, 0], self._times[:, 1]
        pts = self.points_xy
        if t_s <= leave[0]:
            return float(pts[0, 0]), float(pts[0, 1]), float(self._heading[0]), 0.0
        i = int(np.searchsorted(leave, t_s, side="right")) - 1  # last waypoint left
        if i >= len(pts) - 1:
            return float(pts[-1, 0]), float(pts[-1, 1]), float(self._heading[-1]), 0.0
        if t_s <= arrive[i + 1]:  # moving along segment i
            f = (t_s - leave[i]) / (arrive[i + 1] - leave[i])
            p = pts[i] + f * (pts[i + 1] - pts[i])
            return float(p[0]), float(p[1]), float(self._heading[i]), self.speed_mps[i]
        return float(pts[i + 1, 0]), float(pts[i + 1, 1]), float(self._heading[i]), 0.0

    def pose(self, t_s: float) -> np.ndarray:
        x, y, heading, _ = self.state(t_s)
        return _pose(x, y, self.z_m, heading)


@dataclass(frozen=True)
class WindShake:
    """Small rotations of a mast-mounted camera in the wind.

    Per axis a sum of three sinusoids (0.3 … 3 Hz) with random phases, ``amplitude_rad`` RMS
    per axis.

    ``rotation(t_s)`` is a (3, 3) ``nominal_from_shaken`` rotation applied in the camera frame.
    """

    amplitude_rad: float = np.deg2rad(0.15)
    seed: int = 0
    _terms: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not np.isfinite(self.amplitude_rad) or self.amplitude_rad < 0:
            raise InvalidInputError(f"amplitude_rad must be >= 0, got {self.amplitude_rad}")
        rng = np.random.default_rng(self.seed)
        freq = rng.uniform(0.3, 3.0, (3, 3))
        phase = rng.uniform(0, 2 * np.pi, (3, 3))
        object.__setattr__(self, "_terms", np.stack([freq, phase], -1))

    def rotvec(self, t_s: float) -> np.ndarray:
        """(3,) rotation vector (radians, camera frame) at ``t_s``."""
        freq, phase = self._terms[..., 0], self._terms[..., 1]
        waves = np.sin(2 * np.pi * freq * t_s + phase).sum(axis=1)
        return self.amplitude_rad * np.sqrt(2.0 / 3.0) * waves

    def rotation(self, t_s: float) -> np.ndarray:
        return Rotation.from_rotvec(self.rotvec(t_s)).as_matrix()


@dataclass(frozen=True)
class KeyframePoses:
    """Piecewise-constant 6-DoF poses: ``poses[k]`` from ``times_s[k]`` until the next key.

    A calibration board held still for each view. Before the first key: the first pose.
    """

    times_s: np.ndarray
    poses: np.ndarray  # (K, 4, 4) world_from_object

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, float)
        p = np.asarray(self.poses, float)
        if t.ndim != 1 or len(t) == 0 or p.shape != (len(t), 4, 4) or np.any(np.diff(t) <= 0):
            raise InvalidInputError(
                "KeyframePoses needs K increasing times and (K, 4, 4) poses, got "
                f"{t.shape} and {p.shape}"
            )
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "poses", p)

    def index(self, t_s: float) -> int:
        return max(0, int(np.searchsorted(self.times_s, t_s, side="right")) - 1)

    def pose(self, t_s: float) -> np.ndarray:
        return self.poses[self.index(t_s)]

    def state(self, t_s: float) -> tuple[float, float, float, float]:
        p = self.pose(t_s)
        return float(p[0, 3]), float(p[1, 3]), float(np.arctan2(p[1, 0], p[0, 0])), 0.0


Trajectory = Stationary | WaypointPath | KeyframePoses
