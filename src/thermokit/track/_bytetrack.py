"""ByteTrack (Zhang et al., ECCV 2022), written to the official algorithm and constants.

Reference: ``yolox/tracker/byte_tracker.py`` of github.com/ifzhang/ByteTrack. Tracks are
kept as stacked arrays (struct of arrays) so that prediction, IoU and the Kalman update run
once per frame for all tracks. Extensions, all off by default except the birth rule's
reference value:

- ``wrap_width``: on a 360° panorama the boxes live on a cylinder, IoU is measured to the
  nearest copy across the seam, the centre x of every state is kept in ``[0, W)``, and a
  track that crosses the seam keeps its id;
- ``update(..., warp=H)``: camera-motion compensation of the Kalman states (BoT-SORT's GMC;
  ``H`` from :class:`thermokit.track.CameraMotion`);
- ``buffer_ratios``: C-BIoU's buffered-IoU rematching of what plain IoU leaves unmatched;
- ``min_hits``: frames a new track needs before it is output (reference: 2).

Deliberate differences from the reference, none of which changes a decision on real data:

- IoU is continuous (area = w·h), not the legacy ``+1`` pixel convention of ``cython_bbox``;
- assignment is ``scipy.optimize.linear_sum_assignment`` on ``min(cost - thresh, 0)``, which
  has the same optimum as ``lap.lapjv(cost, extend_cost=True, cost_limit=thresh)``.
"""

from __future__ import annotations

import inspect
from typing import Any, Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError
from thermokit.detect import Detections
from thermokit.thermal import FrameInfo
from thermokit.track import _kalman as kf
from thermokit.track._iou import iou_matrix

_TRACKED = np.int8(1)
_LOST = np.int8(2)
_STATE_ARRAYS = (
    "_mean",
    "_cov",
    "_id",
    "_state",
    "_activated",
    "_last_frame",
    "_start_frame",
    "_score",
    "_hits",
)


def _assign(cost: np.ndarray, thresh: float) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-cost matching that leaves pairs with ``cost > thresh`` unmatched."""
    if cost.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    rows, cols = linear_sum_assignment(np.minimum(cost - thresh, 0.0))
    ok = cost[rows, cols] <= thresh
    return rows[ok], cols[ok]


def _where(mask: np.ndarray) -> np.ndarray:
    """Indices of the True entries of a 1-D mask (``np.flatnonzero`` without the ravel)."""
    return mask.nonzero()[0]


def _unmatched(n: int, matched: np.ndarray) -> np.ndarray:
    keep = np.ones(n, bool)
    keep[matched] = False
    return keep


class ByteTrack:
    """Multi-object tracking by associating every detection box (BYTE) with a Kalman filter.

    The defaults are the reference's constants except two, chosen by leave-one-out
    cross-validation on four real MOT15 sequences (``benchmarks/bench_tracking_cv.py``, one
    setting for all): ``track_thresh`` 0.7 (reference 0.5) and Kalman-state output boxes.
    :data:`BYTETRACK_REFERENCE` holds the reference constants.

    Parameters
    ----------
    track_thresh : float
        Detections with a score above it are *high* (first association, new tracks).
    low_thresh : float
        Detections with ``low_thresh < score < track_thresh`` are *low*: second association
        only, never a new track.
    new_track_thresh : float, optional
        Minimum score of a new track; default ``track_thresh + 0.1`` (the reference's
        ``det_thresh``).
    match_thresh : float
        Maximum IoU distance (1 - IoU, score-fused) of the first association.
    second_match_thresh : float
        Maximum IoU distance of the second (low-score) association.
    unconfirmed_match_thresh : float
        Maximum (fused) distance between a one-frame-old track and a detection.
    track_buffer : int
        Frames a lost track is kept at 30 fps; scaled by ``frame_rate / 30``.
    frame_rate : float
        Frames per second of the input.
    fuse_score : bool
        Multiply IoU by the detection score in the first and unconfirmed associations (the
        reference's default; it turns it off for MOT20 only).
    duplicate_iou_distance : float
        A tracked and a lost track closer than this IoU distance (IoU > 0.85) are duplicates:
        the younger one is dropped.
    wrap_width : float, optional
        Width W of a 360° panorama in pixels: association across the seam.
    output_boxes : {"state", "detection"}
        Boxes of the returned detections: the Kalman state after the update (default, the
        reference's output ``STrack.tlwh``: smoother, +5 MOTA on the 7 fps PETS09-S2L1) or
        the matched detection's own box (the output is then the input detections with ids).
        ``confidence``, ``class_id`` and ``data`` always come from the matched detection.
    min_hits : int
        Consecutive matched frames before a new track is output (birth rule; the
        reference: 2, its first frame plus one confirmation). Tracks born on frame 1 are
        confirmed at once.
    buffer_ratios : tuple of float
        C-BIoU (Yang et al., WACV 2023): pairs left unmatched by an IoU association are
        matched again on boxes enlarged by each ratio of their width / height on every side,
        in turn (e.g. ``(0.3, 0.5)``); for small, fast boxes whose predicted and detected
        boxes no longer overlap. Default ``()``: off (no gain on static MOT15 cameras).

    Notes
    -----
    Detector scores are assumed in [0, 1] (the thresholds above are probabilities). Rescale
    other score ranges before calling :meth:`update`.

    Examples
    --------
    One person walking across the seam of a 160 px wide panorama keeps its id:

    >>> import numpy as np
    >>> from thermokit.detect import Detections
    >>> from thermokit.track import ByteTrack
    >>> tracker = ByteTrack(wrap_width=160)
    >>> ids = []
    >>> for x1 in (148.0, 152.0, 156.0, 0.0, 4.0):  # x2 = x1 + 12 > 160: the box wraps
    ...     boxes = np.array([[x1, 40.0, x1 + 12, 80.0]], np.float32)
    ...     tracked = tracker.update(Detections(boxes, np.array([0.9], np.float32)))
    ...     ids.append(tracked.tracker_id.tolist())
    >>> ids
    [[1], [1], [1], [1], [1]]

    Without ``wrap_width`` the same walk loses the track at the seam and starts a new one:

    >>> tracker = ByteTrack()
    >>> [tracker.update(Detections(np.array([[x1, 40.0, x1 + 12, 80.0]], np.float32),
    ...                            np.array([0.9], np.float32))).tracker_id.tolist()
    ...  for x1 in (148.0, 152.0, 156.0, 0.0, 4.0)]
    [[1], [1], [1], [], [2]]
    """

    def __init__(
        self,
        *,
        track_thresh: float = 0.7,
        low_thresh: float = 0.1,
        new_track_thresh: float | None = None,
        match_thresh: float = 0.8,
        second_match_thresh: float = 0.5,
        unconfirmed_match_thresh: float = 0.7,
        track_buffer: int = 30,
        frame_rate: float = 30.0,
        fuse_score: bool = True,
        duplicate_iou_distance: float = 0.15,
        wrap_width: float | None = None,
        output_boxes: Literal["detection", "state"] = "state",
        min_hits: int = 2,
        buffer_ratios: tuple[float, ...] = (),
    ) -> None:
        for name, value in (
            ("track_thresh", track_thresh),
            ("low_thresh", low_thresh),
            ("match_thresh", match_thresh),
            ("second_match_thresh", second_match_thresh),
            ("unconfirmed_match_thresh", unconfirmed_match_thresh),
            ("duplicate_iou_distance", duplicate_iou_distance),
        ):
            if not 0.0 <= float(value) <= 1.0:
                raise InvalidInputError(f"{name} must be in [0, 1], got {value}")
        if low_thresh > track_thresh:
            raise InvalidInputError(
                f"low_thresh ({low_thresh}) must not exceed track_thresh ({track_thresh})"
            )
        if int(track_buffer) < 0:
            raise InvalidInputError(f"track_buffer must be >= 0, got {track_buffer}")
        if int(min_hits) < 1:
            raise InvalidInputError(f"min_hits must be >= 1, got {min_hits}")
        buffers = tuple(float(b) for b in buffer_ratios)
        if any(not 0.0 < b <= 2.0 for b in buffers) or list(buffers) != sorted(buffers):
            raise InvalidInputError(
                f"buffer_ratios must be increasing values in (0, 2], got {buffer_ratios!r} "
                "(C-BIoU uses (0.3, 0.5); () turns buffered matching off)"
            )
        self.track_thresh = float(track_thresh)
        self.low_thresh = float(low_thresh)
        self.new_track_thresh = (
            round(self.track_thresh + 0.1, 9)
            if new_track_thresh is None
            else float(new_track_thresh)
        )
        self.match_thresh = float(match_thresh)
        self.second_match_thresh = float(second_match_thresh)
        self.unconfirmed_match_thresh = float(unconfirmed_match_thresh)
        self.frame_rate = check_positive(frame_rate, "frame_rate")
        self.track_buffer = int(track_buffer)
        self.max_time_lost = int(self.frame_rate / 30.0 * self.track_buffer)
        self.fuse_score = bool(fuse_score)
        self.duplicate_iou_distance = float(duplicate_iou_distance)
        self.wrap_width = None if wrap_width is None else check_positive(wrap_width, "wrap_width")
        if output_boxes not in ("state", "detection"):
            raise InvalidInputError(
                f"output_boxes must be 'state' or 'detection', got {output_boxes!r}"
            )
        self.output_boxes = output_boxes
        self.min_hits = int(min_hits)
        self.buffer_ratios = buffers
        self.reset()

    def reset(self) -> None:
        """Forget all tracks and restart ids at 1."""
        self.frame_id = 0
        self._next_id = 1
        self._mean = np.zeros((0, 8))
        self._cov = np.zeros((0, 8, 8))
        self._id = np.zeros(0, np.int64)
        self._state = np.zeros(0, np.int8)
        self._activated = np.zeros(0, bool)
        self._last_frame = np.zeros(0, np.int64)
        self._start_frame = np.zeros(0, np.int64)
        self._score = np.zeros(0)
        self._hits = np.zeros(0, np.int64)

    @property
    def num_tracks(self) -> int:
        """Tracks kept (tracked, unconfirmed and lost)."""
        return len(self._id)

    def predicted_xyxy(self) -> tuple[np.ndarray, np.ndarray]:
        """Current state boxes of the confirmed, tracked tracks.

        Returns ``track_id`` (K,) int64 and ``xyxy`` (K, 4) float64 pixels (Kalman mean after
        the last update; on a panorama ``cx`` in [0, W)).
        """
        sel = (self._state == _TRACKED) & self._activated
        return self._id[sel].copy(), kf.xyxy_from_xyah(self._mean[sel])

    def forecast_xyxy(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the next :meth:`update` will predict each confirmed track (tracked or lost).

        Returns ``track_id`` (K,) int64 and ``xyxy`` (K, 4) float64 pixels: one
        constant-velocity step of the Kalman mean, exactly as :meth:`update` predicts it
        before association (lost tracks do not grow); on a panorama ``cx`` in [0, W). Read
        only. A caller that shows a track while the detector is blind there can localise
        these boxes together with the frame's detections.
        """
        sel = ((self._state == _TRACKED) & self._activated) | (self._state == _LOST)
        mean = self._mean[sel].copy()
        mean[self._state[sel] == _LOST, 7] = 0.0
        mean[:, :4] += mean[:, 4:]
        if self.wrap_width is not None:
            mean[:, 0] %= self.wrap_width
        return self._id[sel].copy(), kf.xyxy_from_xyah(mean)

    def lost_xyxy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predicted boxes of the lost tracks (unmatched, still kept for re-association).

        Returns ``track_id`` (K,) int64, ``xyxy`` (K, 4) float64 pixels (the Kalman
        prediction for the last updated frame; on a panorama ``cx`` in [0, W)) and
        ``frames_lost`` (K,) int64 (frames since the last matched detection). Read only: it
        changes nothing in the tracker (a caller may show these boxes while it knows the
        detector was blind there).
        """
        sel = self._state == _LOST
        return (
            self._id[sel].copy(),
            kf.xyxy_from_xyah(self._mean[sel]),
            self.frame_id - self._last_frame[sel],
        )

    # -- the algorithm -------------------------------------------------------------------

    def update(
        self,
        detections: Detections,
        frame: FrameInfo | None = None,
        *,
        warp: np.ndarray | None = None,
    ) -> Detections:
        """Advance one frame.

        Parameters
        ----------
        detections : Detections
            This frame's detections (any N, including 0); ``confidence`` in [0, 1].
        frame : FrameInfo, optional
            Ignored (ByteTrack counts its own frames: every call is one frame); accepted so
            that every stage has the same ``update(x, frame)`` signature.
        warp : (3, 3) or (2, 3) array, optional
            Camera motion: the map from the previous frame's pixels to this frame's (a
            homography or an affine map, e.g. from :class:`CameraMotion`). Every track's
            Kalman state is moved by it after the prediction, as BoT-SORT's camera-motion
            compensation does: centre through the map, velocity through its Jacobian there,
            height, height rate and covariance scaled by the local scale. With
            ``wrap_width`` only a translation ``[[1, 0, dx], [0, 1, dy]]`` (e.g. the vehicle's
            yaw as a cyclic horizontal shift of a 360° panorama), applied cyclically.

        Returns
        -------
        Detections
            One row per confirmed track updated in this frame, in the input order of its
            detection, with ``tracker_id`` set (ids start at 1); ``confidence``, ``class_id``
            and ``data`` come from that detection, ``xyxy`` from ``output_boxes``.
        """
        if not isinstance(detections, Detections):
            raise InvalidInputError(
                f"update() takes thermokit.detect.Detections, got {type(detections).__name__}"
            )
        warp_h = None if warp is None else self._check_warp(warp)
        self.frame_id += 1
        frame_id = self.frame_id
        wrap = self.wrap_width
        boxes = detections.xyxy.astype(np.float64)
        scores = detections.confidence.astype(np.float64)
        meas = kf.xyah_from_xyxy(boxes)
        if wrap is not None:
            meas[:, 0] %= wrap
            boxes = kf.xyxy_from_xyah(meas)  # same boxes, centre in [0, W)
        # Degenerate boxes (zero width or height) have IoU 0 with everything and a zero
        # Kalman covariance: they could only start dead tracks. Ignored like low scores.
        usable = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        hi = _where((scores > self.track_thresh) & usable)
        lo = _where((scores > self.low_thresh) & (scores < self.track_thresh) & usable)

        state, activated = self._state, self._activated
        was_lost = state == _LOST
        pool = np.concatenate([_where((state == _TRACKED) & activated), _where(was_lost)])
        unconfirmed = _where((state == _TRACKED) & ~activated)

        # Step 1: predict tracked + lost (lost tracks stop growing: height velocity = 0);
        # unconfirmed tracks only once they have a velocity (min_hits > 2).
        moving = np.concatenate([pool, unconfirmed[self._hits[unconfirmed] >= 2]])
        if moving.size:
            mean = self._mean[moving]
            mean[was_lost[moving], 7] = 0.0
            mean, cov = kf.predict(mean, self._cov[moving])
            if wrap is not None:
                mean[:, 0] %= wrap
            self._mean[moving], self._cov[moving] = mean, cov
        if warp_h is not None and len(self._id):
            if wrap is not None:  # a translation (checked): cyclic in x
                self.translate(warp_h[0, 2], warp_h[1, 2])
            else:
                self._mean, self._cov = _warp_states(self._mean, self._cov, warp_h)
        track_boxes = kf.xyxy_from_xyah(self._mean)
        det_of_track = np.full(len(self._id), -1, np.int64)

        # Step 2: high-score detections vs tracked + lost tracks.
        t_m, d_m, left_pool, left_hi = self._match(
            pool, hi, track_boxes, boxes, scores, self.match_thresh, self.fuse_score
        )
        det_of_track[t_m] = d_m

        # Step 3: low-score detections vs the still unmatched *tracked* tracks (plain IoU).
        r_tracked = left_pool[state[left_pool] == _TRACKED]
        t_m, d_m, newly_lost, _ = self._match(
            r_tracked, lo, track_boxes, boxes, scores, self.second_match_thresh, False
        )
        det_of_track[t_m] = d_m

        # Unconfirmed (one-frame-old) tracks vs the high detections left over.
        t_m, d_m, dropped, left_hi = self._match(
            unconfirmed,
            left_hi,
            track_boxes,
            boxes,
            scores,
            self.unconfirmed_match_thresh,
            self.fuse_score,
        )
        det_of_track[t_m] = d_m
        remove = np.zeros(len(self._id), bool)
        remove[dropped] = True

        # Kalman update of every matched track (tracked, re-found and confirmed ones).
        upd = _where(det_of_track >= 0)
        if upd.size:
            z = meas[det_of_track[upd]]
            mean = self._mean[upd]
            if wrap is not None:  # measure the nearest copy of the detection
                z[:, 0] += np.round((mean[:, 0] - z[:, 0]) / wrap) * wrap
            mean, cov = kf.update(mean, self._cov[upd], z)
            if wrap is not None:
                mean[:, 0] %= wrap
            self._mean[upd], self._cov[upd] = mean, cov
            state[upd] = _TRACKED
            self._hits[upd] += 1
            activated[upd] |= self._hits[upd] >= self.min_hits
            self._last_frame[upd] = frame_id
            self._score[upd] = scores[det_of_track[upd]]
        state[newly_lost] = _LOST

        # Step 4: new tracks from confident leftovers (confirmed at once only on frame 1).
        new = left_hi[scores[left_hi] >= self.new_track_thresh]
        # Step 5: lost too long -> removed. The reference marks such a track removed but
        # purges it from its lost list one frame later, so it can still be re-found in that
        # frame; ``+ 1`` reproduces that observable behaviour exactly.
        too_old = frame_id - self._last_frame > self.max_time_lost + 1
        remove |= was_lost & (state == _LOST) & too_old
        if new.size:
            self._append(new, meas, scores, frame_id)
            det_of_track = np.concatenate([det_of_track, new])
            remove = np.concatenate([remove, np.zeros(len(new), bool)])
        remove |= self._duplicates(remove)

        if remove.any():
            keep = ~remove
            for name in _STATE_ARRAYS:
                setattr(self, name, getattr(self, name)[keep])
            det_of_track = det_of_track[keep]

        out = _where((self._state == _TRACKED) & self._activated)
        det_idx = det_of_track[out]
        order = np.argsort(det_idx, kind="stable")
        rows = det_idx[order]
        xyxy = detections.xyxy[rows]
        if self.output_boxes == "state":
            xyxy = kf.xyxy_from_xyah(self._mean[out[order]])
            if wrap is not None:  # keep the detector's convention: x1 in [0, W), x2 may pass W
                shift = np.floor(xyxy[:, 0] / wrap) * wrap
                xyxy[:, [0, 2]] -= shift[:, None]
            xyxy = xyxy.astype(np.float32)
        return Detections._trusted(
            xyxy,
            detections.confidence[rows],
            detections.class_id[rows],
            self._id[out[order]],
            {k: v[rows] for k, v in detections.data.items()},
        )

    def _match(
        self,
        tracks: np.ndarray,
        dets: np.ndarray,
        track_boxes: np.ndarray,
        boxes: np.ndarray,
        scores: np.ndarray,
        thresh: float,
        fuse: bool,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """IoU-distance assignment of track indices to detection indices.

        With ``buffer_ratios`` (C-BIoU), the pairs left unmatched are matched again on the
        IoU of boxes enlarged by each buffer ratio in turn (same threshold).

        Returns matched tracks, their detections, unmatched tracks, unmatched detections.
        """
        t_all, d_all = [tracks[:0]], [dets[:0]]
        for ratio in (0.0, *self.buffer_ratios):
            if tracks.size == 0 or dets.size == 0:
                break
            a, b = track_boxes[tracks], boxes[dets]
            if ratio:
                a, b = _enlarge(a, ratio), _enlarge(b, ratio)
            sim = iou_matrix(a, b, self.wrap_width)
            if fuse:
                sim *= scores[dets]
            t_idx, d_idx = _assign(1.0 - sim, thresh)
            t_all.append(tracks[t_idx])
            d_all.append(dets[d_idx])
            tracks = tracks[_unmatched(len(tracks), t_idx)]
            dets = dets[_unmatched(len(dets), d_idx)]
        return np.concatenate(t_all), np.concatenate(d_all), tracks, dets

    def translate(self, dx_px: float, dy_px: float = 0.0) -> None:
        """Move every track (tracked, lost, unconfirmed) by ``(dx_px, dy_px)`` pixels now.

        The camera-motion compensation of a pure translation — e.g. the vehicle turning
        by Δψ shifts a 360° panorama by ``Δψ · W / 2π`` columns — applied between two
        :meth:`update` calls (the same as the next call's ``warp=[[1, 0, dx], [0, 1, dy]]``:
        a translation commutes with the constant-velocity prediction). With ``wrap_width``
        the centres wrap. Velocities and covariances are unchanged.

        Raises
        ------
        InvalidInputError
            A shift that is not finite.
        """
        dx, dy = float(dx_px), float(dy_px)
        if not (np.isfinite(dx) and np.isfinite(dy)):
            raise InvalidInputError(f"translate() needs a finite shift, got ({dx_px}, {dy_px})")
        if not len(self._id) or (dx == 0.0 and dy == 0.0):
            return
        self._mean[:, 0] += dx
        self._mean[:, 1] += dy
        if self.wrap_width is not None:
            self._mean[:, 0] %= self.wrap_width

    def _check_warp(self, warp: np.ndarray) -> np.ndarray:
        h = np.asarray(warp, dtype=np.float64)
        if h.shape == (2, 3):
            h = np.vstack([h, [0.0, 0.0, 1.0]])
        if h.shape != (3, 3) or not np.isfinite(h).all():
            raise InvalidInputError(
                f"warp must be a finite (3, 3) homography or (2, 3) affine map, got shape "
                f"{np.shape(warp)}"
            )
        h = h / h[2, 2] if h[2, 2] != 0 else h
        if self.wrap_width is not None and not np.allclose(
            h[[0, 0, 1, 1, 2, 2], [0, 1, 0, 1, 0, 1]], [1, 0, 0, 1, 0, 0], atol=1e-9
        ):
            raise InvalidInputError(
                "on a 360° panorama (wrap_width) the warp must be a translation "
                "[[1, 0, dx], [0, 1, dy]] (the cyclic shift of a yaw): a homography does not "
                "wrap; drop warp= or wrap_width"
            )
        return h

    def _append(self, det_idx: np.ndarray, meas: np.ndarray, scores: np.ndarray, frame: int):
        n = len(det_idx)
        mean, cov = kf.initiate(meas[det_idx])
        self._mean = np.concatenate([self._mean, mean])
        self._cov = np.concatenate([self._cov, cov])
        self._id = np.concatenate([self._id, np.arange(self._next_id, self._next_id + n)])
        self._next_id += n
        self._state = np.concatenate([self._state, np.full(n, _TRACKED, np.int8)])
        first = frame == 1 or self.min_hits <= 1
        self._activated = np.concatenate([self._activated, np.full(n, first)])
        self._hits = np.concatenate([self._hits, np.ones(n, np.int64)])
        self._last_frame = np.concatenate([self._last_frame, np.full(n, frame, np.int64)])
        self._start_frame = np.concatenate([self._start_frame, np.full(n, frame, np.int64)])
        self._score = np.concatenate([self._score, scores[det_idx]])

    def _duplicates(self, removed: np.ndarray) -> np.ndarray:
        """Tracked/lost pairs that overlap (IoU distance < 0.15): drop the younger one."""
        dup = np.zeros(len(self._id), bool)
        tracked = _where((self._state == _TRACKED) & ~removed)
        lost = _where((self._state == _LOST) & ~removed)
        if tracked.size == 0 or lost.size == 0:
            return dup
        boxes = kf.xyxy_from_xyah(self._mean)
        dist = 1.0 - iou_matrix(boxes[tracked], boxes[lost], self.wrap_width)
        age = self._last_frame - self._start_frame
        for p, q in zip(*np.nonzero(dist < self.duplicate_iou_distance), strict=True):
            if age[tracked[p]] > age[lost[q]]:
                dup[lost[q]] = True
            else:
                dup[tracked[p]] = True
        return dup


#: The library defaults, read from the signature (the CLI takes its defaults from here).
DEFAULTS: dict[str, Any] = {
    name: p.default
    for name, p in inspect.signature(ByteTrack.__init__).parameters.items()
    if p.default is not inspect.Parameter.empty and name not in ("frame_rate", "wrap_width")
}

#: C-BIoU's two buffer ratios (Yang et al., WACV 2023: 0.3 then 0.5), for ``buffer_ratios``.
CBIOU_BUFFERS: tuple[float, float] = (0.3, 0.5)

#: The reference implementation's constants (``BYTETracker``: high 0.5, new track 0.6, match
#: 0.8, buffer 30, two-frame birth, plain IoU), with thermokit's detection boxes as output:
#: thermokit's defaults before they were chosen by cross-validation. For callers whose own
#: settings were tuned on top of them (PanoTherm).
BYTETRACK_REFERENCE: dict[str, Any] = {
    "track_thresh": 0.5,
    "low_thresh": 0.1,
    "new_track_thresh": 0.6,
    "match_thresh": 0.8,
    "second_match_thresh": 0.5,
    "unconfirmed_match_thresh": 0.7,
    "track_buffer": 30,
    "fuse_score": True,
    "duplicate_iou_distance": 0.15,
    "output_boxes": "detection",
    "min_hits": 2,
    "buffer_ratios": (),
}


def _enlarge(xyxy: np.ndarray, ratio: float) -> np.ndarray:
    """Boxes grown by ``ratio`` of their width / height on every side (C-BIoU's buffer)."""
    pad = (xyxy[:, 2:] - xyxy[:, :2]) * ratio
    return np.concatenate([xyxy[:, :2] - pad, xyxy[:, 2:] + pad], axis=1)


def _warp_states(
    mean: np.ndarray, cov: np.ndarray, warp: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Move (T, 8) Kalman states by the (3, 3) map ``warp`` (previous -> current pixels).

    Centre through the map; velocity through its Jacobian J at the centre; height and height
    rate by the local scale ``s = sqrt(|det J|)``, aspect unchanged. The covariance is
    scaled by ``s`` on every pixel entry: its (cx, cy) blocks are isotropic (equal x and y
    noise), so the rotation part of J leaves them unchanged and the block structure that
    :func:`thermokit.track._kalman.update` relies on is kept.
    """
    mean, cov = mean.copy(), cov.copy()
    x, y = mean[:, 0], mean[:, 1]
    den = warp[2, 0] * x + warp[2, 1] * y + warp[2, 2]
    ok = den > 1e-9  # a centre mapped to or beyond the horizon keeps its state
    den = np.where(ok, den, 1.0)
    nx = (warp[0, 0] * x + warp[0, 1] * y + warp[0, 2]) / den
    ny = (warp[1, 0] * x + warp[1, 1] * y + warp[1, 2]) / den
    new_xy = np.stack([nx, ny], axis=1)
    jac = (warp[None, :2, :2] - new_xy[:, :, None] * warp[None, 2, :2][:, None, :]) / den[
        :, None, None
    ]
    vel = np.einsum("tij,tj->ti", jac, mean[:, 4:6])
    scale = np.sqrt(np.abs(np.linalg.det(jac)))
    scale = np.where(ok & np.isfinite(scale) & (scale > 0), scale, 1.0)
    mean[ok, 0:2] = new_xy[ok]
    mean[ok, 4:6] = vel[ok]
    mean[:, 3] *= scale
    mean[:, 7] *= scale
    d = np.ones((len(mean), 8))
    d[:, [0, 1, 3, 4, 5, 7]] = scale[:, None]
    cov *= d[:, :, None] * d[:, None, :]
    return mean, cov
