"""Latency compensation: the thermal image that shows the scene at a depth frame's time."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from thermokit._errors import InvalidInputError

#: How a depth frame's thermal image is chosen.
SYNC_MODES = ("nearest", "interpolate")


@dataclass(frozen=True, eq=False)
class ThermalSyncResult:
    """The thermal image for one depth frame.

    Attributes
    ----------
    image_c : (h, w) float32 °C
    target_s : the thermal-clock time wanted (depth time − latency)
    used_s : the thermal time of the image (interpolated: ``target_s``)
    offset_s : ``used_s − target_s`` of the nearest frame used (0 when interpolated)
    """

    image_c: np.ndarray
    target_s: float
    used_s: float
    offset_s: float


class ThermalSync:
    """Keeps the last thermal frames and serves the one matching a depth frame.

    Parameters
    ----------
    latency_s : how much later the depth stream stamps the same instant than the thermal
        stream (seconds; may be negative). The thermal image wanted for a depth frame at
        ``t`` is the one at ``t − latency_s``.
    mode : ``nearest`` (the thermal frame nearest to that time) or ``interpolate`` (linear
        between the two frames around it; the nearest when only one side is there).
    max_gap_s : a thermal frame farther than this from the wanted time is not used (the
        depth frame then gets no temperatures and is counted).
    history : thermal frames kept.
    """

    def __init__(
        self, latency_s: float = 0.0, mode: str = "nearest", max_gap_s: float = 0.1,
        history: int = 32,
    ) -> None:  # fmt: skip
        if mode not in SYNC_MODES:
            raise InvalidInputError(f"thermal sync mode must be one of {SYNC_MODES}, got {mode!r}")
        if not np.isfinite(latency_s) or abs(latency_s) > 10:
            raise InvalidInputError(f"latency_s must be finite and within ±10 s, got {latency_s!r}")
        if not (np.isfinite(max_gap_s) and max_gap_s > 0):
            raise InvalidInputError(f"max_gap_s must be > 0 seconds, got {max_gap_s!r}")
        if isinstance(history, bool) or not isinstance(history, int) or history < 2:
            raise InvalidInputError(f"history must be an int >= 2, got {history!r}")
        self.latency_s = float(latency_s)
        self.mode = mode
        self.max_gap_s = float(max_gap_s)
        self._frames: deque[tuple[float, np.ndarray]] = deque(maxlen=history)
        self.skipped_nuc = 0

    def add(self, timestamp_s: float, image_c: np.ndarray, nuc: bool = False) -> None:
        """Add a thermal frame (in time order; NUC frames are not radiometric: skipped)."""
        if nuc:
            self.skipped_nuc += 1
            return
        if self._frames and timestamp_s < self._frames[-1][0]:
            raise InvalidInputError(
                f"thermal frames must arrive in time order: {timestamp_s} after "
                f"{self._frames[-1][0]}"
            )
        self._frames.append((float(timestamp_s), np.asarray(image_c, np.float32)))

    def target(self, depth_time_s: float) -> float:
        """The thermal-clock time that matches a depth frame's time."""
        return float(depth_time_s) - self.latency_s

    def at(self, depth_time_s: float) -> ThermalSyncResult | None:
        """The thermal image for a depth frame at ``depth_time_s`` (None: none close enough)."""
        if not self._frames:
            return None
        target = self.target(depth_time_s)
        times = np.array([t for t, _ in self._frames])
        k = int(np.argmin(np.abs(times - target)))
        gap = float(times[k] - target)
        if abs(gap) > self.max_gap_s:
            return None
        if self.mode == "interpolate":
            after = int(np.searchsorted(times, target, side="left"))
            if 0 < after < len(times):
                t0, img0 = self._frames[after - 1]
                t1, img1 = self._frames[after]
                if t1 > t0 and t1 - t0 <= 2 * self.max_gap_s:
                    a = np.float32((target - t0) / (t1 - t0))
                    return ThermalSyncResult((1 - a) * img0 + a * img1, target, target, 0.0)
        return ThermalSyncResult(self._frames[k][1], target, float(times[k]), gap)
