"""The probe: a tracked 3D point → the temperature of the nearest surface point, highlighted."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.camera import PinholeCamera
from thermokit.geometry import check_transform
from thermokit.sar._projection import SarFrame

_CSV_COLUMNS = ("time_s", "x_m", "y_m", "z_m")


@dataclass(frozen=True)
class ProbePose:
    """One tracker sample: time (tracker clock, seconds) and the tip, tracker frame (metres)."""

    time_s: float
    point: tuple[float, float, float]


@dataclass(frozen=True)
class ProbeReading:
    """What the probe reads.

    Attributes
    ----------
    found : a cloud point lies within the tolerance of the probe tip
    query_depth : (3,) the probe tip, depth camera frame, metres
    point_depth : (3,) the nearest cloud point (NaN when not found)
    distance_m : tip → nearest point (inf when not found)
    temperature_c : mean temperature of the points within ``radius_m`` of the nearest point
        (NaN when not found or when none has a temperature)
    spread_c : their standard deviation, °C
    min_c, max_c : their range, °C
    n_points : how many points were averaged
    message : ``"23.4 °C ± 0.1 (57 points)"``, ``"no data here"`` or ``"no temperature here"``
    """

    found: bool
    query_depth: np.ndarray
    point_depth: np.ndarray
    distance_m: float
    temperature_c: float
    spread_c: float
    min_c: float
    max_c: float
    n_points: int
    message: str


def read_probe_csv(path: str | Path) -> list[ProbePose]:
    """Tracker poses from a CSV with the columns ``time_s,x_m,y_m,z_m[,…]`` (header row).

    Extra columns (e.g. an orientation) are ignored.

    Raises
    ------
    ThermokitIOError
        Missing file or columns, or a row that is not numeric (its line number is named).
    """
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise ThermokitIOError(f"probe pose file {p} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ThermokitIOError(f"cannot read probe pose file {p}: {exc}") from exc
    if not rows:
        raise ThermokitIOError(
            f"probe pose file {p} is empty: it needs a header time_s,x_m,y_m,z_m"
        )
    header = [h.strip() for h in rows[0]]
    missing = [c for c in _CSV_COLUMNS if c not in header]
    if missing:
        raise ThermokitIOError(
            f"probe pose file {p} lacks the column(s) {', '.join(missing)} (header: "
            f"{','.join(header)}): write time_s,x_m,y_m,z_m[,…]"
        )
    cols = [header.index(c) for c in _CSV_COLUMNS]
    out = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or not any(v.strip() for v in row):
            continue
        try:
            t, x, y, z = (float(row[c]) for c in cols)
        except (IndexError, ValueError):
            raise ThermokitIOError(
                f"{p} line {line}: {row!r} is not four numbers time_s,x_m,y_m,z_m"
            ) from None
        if not all(math.isfinite(v) for v in (t, x, y, z)):
            raise ThermokitIOError(f"{p} line {line}: values must be finite, got {row!r}")
        out.append(ProbePose(t, (x, y, z)))
    return out


class Probe:
    """Reads the temperature at a tracked 3D point and draws a ring around it.

    Parameters
    ----------
    depth : the depth camera (its organised cloud is searched around the tip's pixel).
    projector : the projector camera and ``projector_from_depth`` (for the ring).
    projector_from_depth : (4, 4) float64.
    tolerance_m : the nearest cloud point must lie this close to the tip.
    radius_m : the neighbourhood averaged around the nearest point (and the ring's radius).
    depth_from_tracker : (4, 4) float64, the tracker's frame in the depth camera's
        (identity: the tracker reports depth-camera coordinates).
    """

    def __init__(
        self,
        depth: PinholeCamera,
        projector: PinholeCamera,
        projector_from_depth: np.ndarray,
        *,
        tolerance_m: float = 0.02,
        radius_m: float = 0.01,
        depth_from_tracker: np.ndarray | None = None,
    ) -> None:
        for name, v in (("tolerance_m", tolerance_m), ("radius_m", radius_m)):
            if not (np.isfinite(v) and v > 0):
                raise InvalidInputError(f"probe {name} must be > 0 metres, got {v!r}")
        self.depth = depth
        self.projector = projector
        self.projector_from_depth = check_transform(projector_from_depth, "projector_from_depth")
        self.tolerance_m = float(tolerance_m)
        self.radius_m = float(radius_m)
        self.depth_from_tracker = (
            np.eye(4) if depth_from_tracker is None
            else check_transform(depth_from_tracker, "depth_from_tracker")
        )  # fmt: skip

    def read(self, frame: SarFrame, point_tracker: object) -> ProbeReading:
        """The reading at ``point_tracker`` ((3,) metres, tracker frame) in ``frame``."""
        q_t = np.asarray(point_tracker, dtype=np.float64)
        if q_t.shape != (3,) or not np.all(np.isfinite(q_t)):
            raise InvalidInputError(f"the probe point must be 3 finite metres, got {q_t!r}")
        q = self.depth_from_tracker[:3, :3] @ q_t + self.depth_from_tracker[:3, 3]
        pts = frame.points_depth
        h, w = pts.shape[:2]
        none = ProbeReading(False, q, np.full(3, np.nan), math.inf, math.nan, math.nan,
                            math.nan, math.nan, 0, "no data here")  # fmt: skip
        near_z = q[2] - self.tolerance_m
        if q[2] + self.tolerance_m <= 0:
            return none
        # the window of depth pixels that can hold a point within the tolerance
        uv, ok = self.depth.project(np.array([[q[0], q[1], max(q[2], 1e-6)]]), return_valid=True)
        if not ok[0]:
            return none
        f = max(self.depth.fx, self.depth.fy)
        half = math.ceil(self.tolerance_m * f / max(near_z, 0.05)) + 1
        c0, r0 = round(uv[0, 0]), round(uv[0, 1])
        rs, re = max(r0 - half, 0), min(r0 + half + 1, h)
        cs, ce = max(c0 - half, 0), min(c0 + half + 1, w)
        if rs >= re or cs >= ce:
            return none
        win = pts[rs:re, cs:ce].reshape(-1, 3).astype(np.float64)
        temps = frame.point_temperature_c[rs:re, cs:ce].ravel()
        d = np.linalg.norm(win - q, axis=1)
        d[np.isnan(d)] = np.inf
        k = int(np.argmin(d))
        if not d[k] <= self.tolerance_m:
            return none
        nearest = win[k]
        near = np.linalg.norm(win - nearest, axis=1) <= self.radius_m
        vals = temps[near & ~np.isnan(temps)]
        if len(vals) == 0:
            return ProbeReading(True, q, nearest, float(d[k]), math.nan, math.nan, math.nan,
                                math.nan, 0, "no temperature here (hidden from the thermal "
                                "camera)")  # fmt: skip
        mean, std = float(vals.mean()), float(vals.std())
        return ProbeReading(True, q, nearest, float(d[k]), mean, std, float(vals.min()),
                            float(vals.max()), len(vals),
                            f"{mean:.1f} °C ± {std:.1f} ({len(vals)} points)")  # fmt: skip

    def highlight(self, image_rgb: np.ndarray, reading: ProbeReading) -> np.ndarray:
        """A copy of the projector image with a ring around the read spot (unchanged if none)."""
        out = np.array(image_rgb, copy=True)
        if not reading.found:
            return out
        p = (
            self.projector_from_depth[:3, :3] @ reading.point_depth
            + self.projector_from_depth[:3, 3]
        )
        uv, ok = self.projector.project(p[None], return_valid=True)
        if not ok[0]:
            return out
        radius_px = max(6.0, self.projector.fx * self.radius_m / p[2])
        return draw_ring(out, uv[0], radius_px)


def draw_ring(
    image_rgb: np.ndarray,
    uv: object,
    radius_px: float,
    colour: tuple[int, int, int] = (255, 255, 255),
) -> np.ndarray:
    """Draw (in place) a ring of ``radius_px`` around ``uv``: white with a black outline."""
    u, v = (float(x) for x in np.asarray(uv, dtype=np.float64).ravel()[:2])
    centre = (round(u * 16), round(v * 16))  # 4 fractional bits
    r = round(radius_px * 16)
    thick = max(2, round(radius_px / 6))
    cv2.circle(image_rgb, centre, r, (0, 0, 0), thick + 4, cv2.LINE_AA, 4)
    cv2.circle(image_rgb, centre, r, colour, thick, cv2.LINE_AA, 4)
    return image_rgb


class ZmqProbeSource:
    """Probe poses from a ZeroMQ SUB socket (JSON ``{"time_s", "x_m", "y_m", "z_m"}``).

    ``poll()`` drains what arrived and returns the newest pose (None: nothing new);
    malformed messages are counted in ``bad_messages``, never raised. Needs ``pyzmq``.
    """

    def __init__(self, endpoint: str, topic: str = "", *, context: Any = None) -> None:
        try:
            import zmq
        except ImportError as exc:  # pragma: no cover - pyzmq is installed with the extras
            raise InvalidInputError(
                "the ZeroMQ probe source needs pyzmq: pip install 'thermokit[node]'"
            ) from exc
        self._zmq = zmq
        self._own = context is None
        self._ctx = context or zmq.Context()
        self._sock = self._ctx.socket(zmq.SUB)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt_string(zmq.SUBSCRIBE, topic)
        self._topic = topic
        try:
            self._sock.connect(endpoint)
        except zmq.ZMQError as exc:
            self._sock.close()
            raise InvalidInputError(
                f"cannot connect the probe source to {endpoint!r}: {exc}"
            ) from exc
        self.received = 0
        self.bad_messages = 0

    def poll(self, timeout_ms: int = 0) -> ProbePose | None:
        zmq = self._zmq
        newest = None
        if not self._sock.poll(timeout_ms):
            return None
        while True:
            try:
                raw = self._sock.recv(zmq.NOBLOCK)
            except zmq.Again:
                break
            self.received += 1
            try:
                text = raw.decode("utf-8")[len(self._topic) :].strip()
                msg = json.loads(text)
                pose = ProbePose(
                    float(msg["time_s"]), (float(msg["x_m"]), float(msg["y_m"]), float(msg["z_m"]))
                )
                if not all(math.isfinite(v) for v in (pose.time_s, *pose.point)):
                    raise ValueError("non-finite")
            except (UnicodeDecodeError, ValueError, KeyError, TypeError):
                self.bad_messages += 1
                continue
            newest = pose
        return newest

    def close(self) -> None:
        self._sock.close()
        if self._own:
            self._ctx.term()
