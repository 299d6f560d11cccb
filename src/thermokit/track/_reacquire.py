"""Keeping a person's id when the tracker loses them for a moment and starts a new track.

ByteTrack re-associates a lost track only by IoU with its Kalman prediction. For the small
boxes of a 360° panorama that fails whenever the motion in the panorama changes while the
person is not detected: a camera's NUC freeze (≈ 0.5 s, its pixels are ignored) while the
car starts to drive, a person hidden behind another or merged with a passing cyclist into one
blob. :class:`Reacquirer` bridges that case: a track that vanished and a track that is born
within ``max_gap_s`` near where it vanished — within the distance a person can cover in the
gap, on the ground (metres, when both were localised) and in panorama columns, with a box
height that agrees — are the same person, and the new track keeps the old id
(``blind_only=True`` restricts this to tracks that vanished in a blind sector). While a
track that vanished in a blind sector is predicted inside it, :meth:`Reacquirer.coast`
gives its predicted box, so that it does not blink out while the sensor cannot see it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError
from thermokit.detect import Detections
from thermokit.thermal import FrameInfo, require_frame_info

#: Output ids given to a ByteTrack id that reappears after its id was handed to another
#: track (rare); far above ByteTrack's own counter.
_FRESH_ID_BASE = 1_000_000
_PERSON_HEIGHT_M = 1.7  # turns a box height into pixels per metre at the person's distance


def checked_frame(frame: FrameInfo | None, width: int, who: str) -> FrameInfo:
    """``frame``, checked: a FrameInfo whose blind columns (if any) are ``width`` wide."""
    frame = require_frame_info(
        frame, who, "the frame set's counter and blind columns", "index, time_s, blind_columns"
    )
    cols = frame.blind_columns
    if cols is not None and cols.shape != (width,):
        raise InvalidInputError(
            f"frame.blind_columns must have shape ({width},) (the panorama width), got {cols.shape}"
        )
    return frame


@dataclass
class _Last:
    frame: int
    box: np.ndarray  # (4,) float64 xyxy
    xy_m: np.ndarray | None  # (2,) float64 or None
    sigma_m: float = 0.0  # 1σ of xy_m
    raw: int = -1  # the tracker's id of this observation
    blind: bool = False  # vanished in a blind sector (set when it vanishes)


class Reacquirer:
    """Stage: ``update(tracked, frame) -> tracked`` with bridged ids.

    Usually run inside :class:`~thermokit.track.CoastingTracker`, right after the box
    tracker; ``frame`` (:class:`~thermokit.thermal.FrameInfo`) gives the frame-set counter
    (``index``) and the columns nobody saw (``blind_columns``, None = none).

    Parameters
    ----------
    width_px : int
        Panorama width W (columns wrap).
    frame_rate_hz : float
        Frame sets per second (turns the gap into seconds).
    max_gap_s : float
        A vanished track is kept this long, seconds.
    max_speed_mps : float
        Fastest relative motion between a person and the vehicle, m/s (walking plus the
        vehicle's own speed). In panorama columns it is scaled by the box height (one box
        height ≈ 1.7 m at the person's distance).
    gate_m : float
        Position uncertainty added to the reachable ground distance, metres.
    blind_only : bool
        Bridge only tracks that vanished in a blind sector (NUC, dropped camera); by default
        any vanished track is a candidate (a person hidden behind another, or merged with a
        passing cyclist into one blob, comes back as a new ByteTrack track too).
    max_coast_s : float
        :meth:`coast` shows a track's predicted box at most this long after it vanished in a
        blind sector, seconds (a NUC freeze lasts ≈ 0.5 s).
    """

    def __init__(
        self,
        width_px: int,
        frame_rate_hz: float,
        *,
        max_gap_s: float = 1.5,
        max_speed_mps: float = 3.0,
        gate_m: float = 0.5,
        max_coast_s: float = 1.0,
        blind_only: bool = False,
    ) -> None:
        self.width = int(check_positive(width_px, "width_px"))
        self.frame_rate_hz = check_positive(frame_rate_hz, "frame_rate_hz")
        self.max_gap_frames = int(np.ceil(check_positive(max_gap_s, "max_gap_s") * frame_rate_hz))
        self.max_speed_mps = check_positive(max_speed_mps, "max_speed_mps")
        self.gate_m = check_positive(gate_m, "gate_m")
        self.blind_only = bool(blind_only)
        self.max_coast_frames = int(
            np.ceil(check_positive(max_coast_s, "max_coast_s") * frame_rate_hz)
        )
        self.reset()

    def reset(self) -> None:
        """Forget every track and alias."""
        self._last: dict[int, _Last] = {}  # raw id -> last observation
        self._prev: set[int] = set()  # raw ids of the previous frame set
        self._alias: dict[int, int] = {}  # raw id -> output id
        self._orphans: dict[int, _Last] = {}  # output id -> where it vanished (not re-found)
        self._next_fresh = _FRESH_ID_BASE
        self.bridged = 0

    def _blind_at(self, box: np.ndarray, blind_columns: np.ndarray | None) -> bool:
        """Whether the box (with a margin of half its width) reaches into a blind column."""
        if blind_columns is None:
            return False
        w = box[2] - box[0]
        cols = np.arange(np.floor(box[0] - w / 2), np.ceil(box[2] + w / 2) + 1).astype(np.int64)
        return bool(blind_columns[np.mod(cols, self.width)].any())

    def _distance(
        self,
        last: _Last,
        box: np.ndarray,
        xy: np.ndarray | None,
        sigma_m: float,
        gap: int,
        slack: float = 1.0,
    ) -> float:
        """Cost of ``last`` becoming the new observation: inf when not reachable.

        The column distance must be within what a person can cover in ``gap`` frames (times
        ``slack``). With ``slack`` 1 (bridging two tracks) the box heights must also agree
        within a factor of 2 and, when both were localised, the ground distance must be
        reachable too (3σ of both positions added). Among reachable candidates the cost
        prefers the likeliest: it is the negative log-likelihood of the column offset under
        a spread that grows with the gap (``0.5 (du / reach)² + log reach``), so a track lost
        long ago, whose reach covers everything near, does not win over one lost just now
        right next to the new box.
        """
        dt = gap / self.frame_rate_hz
        c0, c1 = 0.5 * (last.box[0] + last.box[2]), 0.5 * (box[0] + box[2])
        du = abs((c1 - c0 + self.width / 2) % self.width - self.width / 2)
        # a person's box height is about one person height (≈ 1.7 m) at its distance
        h_px = max(box[3] - box[1], last.box[3] - last.box[1])
        px_per_s = self.max_speed_mps * h_px / _PERSON_HEIGHT_M
        gate_px = 1.5 * max(box[2] - box[0], last.box[2] - last.box[0]) + px_per_s * dt
        score = du / gate_px
        if slack <= 1.0 and last.xy_m is not None and xy is not None:
            d = float(np.hypot(*(xy - last.xy_m)))
            spread = 3.0 * (last.sigma_m + sigma_m)
            score = max(score, d / (self.gate_m + spread + self.max_speed_mps * dt))
        h0, h1 = last.box[3] - last.box[1], box[3] - box[1]
        if score > slack or (slack <= 1.0 and not 0.5 <= h1 / max(h0, 1e-6) <= 2.0):
            return np.inf
        return 0.5 * (du / gate_px) ** 2 + float(np.log(gate_px))

    def update(self, tracked: Detections, frame: FrameInfo | None = None) -> Detections:
        """Advance one frame set.

        Parameters
        ----------
        tracked : Detections
            The tracker's output (``tracker_id`` ≥ 1; ``data["ground_xy_m"]`` optional).
        frame : FrameInfo
            Required. ``index``: increasing frame-set counter (gaps count as frames);
            ``blind_columns``: (W,) bool, panorama columns the detector could not search in
            this frame set (None = none).

        Returns
        -------
        Detections
            ``tracked`` with ``tracker_id`` replaced by the bridged ids.

        Raises
        ------
        InvalidInputError
            No ``frame``, or ``blind_columns`` that is not W wide.

        Notes
        -----
        A track appears when its raw id is new or returns after a gap. A returning track
        that is still within twice the reach of where it was last seen keeps its id (the
        tracker's own re-association). Otherwise it takes
        the id of the nearest reachable candidate: a track that vanished in this very frame
        set (the tracker replaced a track by a duplicate) or earlier, within ``max_gap_s``
        (only in a blind sector with ``blind_only``); with none, a new track keeps its own id
        and an implausible return gets a fresh one.
        """
        frame = checked_frame(frame, self.width, "Reacquirer.update()")
        blind_columns, now = frame.blind_columns, frame.index
        raw = tracked.tracker_id
        xy_all = tracked.data.get("ground_xy_m")
        sig_all = tracked.data.get("position_sigma_m")
        current: dict[int, _Last] = {}
        for i, tid in enumerate(raw):
            xy = None if xy_all is None or not np.all(np.isfinite(xy_all[i])) else xy_all[i]
            sig = 0.0 if sig_all is None or not np.isfinite(sig_all[i]) else float(sig_all[i])
            current[int(tid)] = _Last(now, tracked.xyxy[i].astype(np.float64), xy, sig, int(tid))
        vanished = {self._alias.get(t, t): self._last[t] for t in self._prev if t not in current}
        for out, last in vanished.items():
            last.blind = self._blind_at(last.box, blind_columns)
            if last.blind or not self.blind_only:
                self._orphans[out] = last
        out_ids = np.empty(len(raw), np.int64)
        taken: set[int] = set()
        for i, tid in enumerate(raw):
            tid = int(tid)
            obs = current[tid]
            if tid not in self._prev:  # appears: new, or back after a gap
                own = self._last.get(tid)
                back = own is not None and np.isfinite(
                    self._distance(own, obs.box, obs.xy_m, obs.sigma_m, now - own.frame, slack=2.0)
                )
                if back:
                    self._orphans.pop(self._alias.get(tid, tid), None)
                else:
                    candidates = {**self._orphans, **vanished}
                    candidates = {k: v for k, v in candidates.items() if k not in taken}
                    scores = {
                        k: self._distance(v, obs.box, obs.xy_m, obs.sigma_m, max(now - v.frame, 1))
                        for k, v in candidates.items()
                    }
                    best = min(scores, key=scores.__getitem__, default=None)
                    if best is not None and np.isfinite(scores[best]):
                        self._alias[tid] = best
                        self._orphans.pop(best, None)
                        vanished.pop(best, None)
                        self.bridged += 1
                    elif own is not None:
                        self._alias[tid] = self._fresh()
            out = self._alias.get(tid, tid)
            if out in taken:
                out = self._alias[tid] = self._fresh()
            taken.add(out)
            out_ids[i] = out
        self._last.update(current)
        self._last = {k: v for k, v in self._last.items() if now - v.frame <= self.max_gap_frames}
        self._orphans = {
            k: v for k, v in self._orphans.items() if now - v.frame <= self.max_gap_frames
        }
        self._prev = set(current)
        return tracked.with_tracker_id(out_ids)

    def coasting(self) -> tuple[np.ndarray, np.ndarray]:
        """Tracks that vanished in a blind sector and may still be re-found.

        Returns
        -------
        ids : (K,) int64
            Their output ids.
        xy_m : (K, 2) float64, metres, vehicle frame
            Their last ground position (NaN when it was not localised).
        """
        ids = np.array(sorted(k for k, v in self._orphans.items() if v.blind), dtype=np.int64)
        xy = np.full((len(ids), 2), np.nan)
        for k, tid in enumerate(ids):
            last = self._orphans[int(tid)].xy_m
            if last is not None:
                xy[k] = last
        return ids, xy

    def coast(
        self,
        lost_ids: np.ndarray,
        lost_xyxy: np.ndarray,
        frame: FrameInfo,
        taken: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Which of the tracker's lost tracks to show while they coast through a blind spell.

        A track that vanished in a blind sector (NUC freeze, dropped camera) is not gone:
        the tracker keeps predicting it. While the centre of that prediction is still in a
        blind column and the track vanished at most ``max_coast_s`` ago, it is shown on its
        predicted box with its output id, so that it does not blink out while the sensor
        cannot see it.

        Parameters
        ----------
        lost_ids, lost_xyxy : (K,) int, (K, 4) float
            The tracker's lost tracks and their predicted boxes for this frame set (e.g.
            :meth:`thermokit.track.ByteTrack.lost_xyxy`, after this frame set's update).
        frame : FrameInfo
            This frame set's, as given to :meth:`update` (required).
        taken : (N,) int
            Output ids already shown in this frame set (never repeated).

        Returns
        -------
        ids : (M,) int64
            Output ids of the tracks to show.
        index : (M,) intp
            Their rows in ``lost_ids`` / ``lost_xyxy``.
        """
        frame = checked_frame(frame, self.width, "Reacquirer.coast()")
        blind_columns, now = frame.blind_columns, frame.index
        if blind_columns is None:  # nothing blind: nothing coasts
            return np.zeros(0, np.int64), np.zeros(0, np.intp)
        rows = {int(t): k for k, t in enumerate(lost_ids)}
        busy = {int(t) for t in taken}
        ids, index = [], []
        for out, last in self._orphans.items():
            k = rows.get(last.raw)
            if (
                k is None
                or not last.blind
                or out in busy
                or now - last.frame > self.max_coast_frames
            ):
                continue
            x1, _, x2, _ = lost_xyxy[k]
            if blind_columns[int(np.floor(0.5 * (x1 + x2) + 0.5)) % self.width]:
                ids.append(out)
                index.append(k)
        return np.array(ids, dtype=np.int64), np.array(index, dtype=np.intp)

    def _fresh(self) -> int:
        self._next_fresh += 1
        return self._next_fresh
