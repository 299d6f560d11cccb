"""Are people at a seam doubled or cut? Scored against the simulator's ground-truth boxes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.detect import Detections
from thermokit.track import box_iou

#: Outcomes per ground-truth person box, in :meth:`SeamDoubling.summary` order.
OUTCOMES = ("whole", "doubled", "cut", "missed")
#: A single detection with at least this IoU with the person's true box is "whole".
WHOLE_IOU = 0.5


@dataclass
class SeamDoubling:
    """Detector boxes per true person standing in an overlap strip near the car.

    Per ground-truth person box (evaluated people only, ``confidence`` ≠ 0) whose centre
    column lies in an overlap strip (where two cameras are blended) and whose true distance
    is within ``distance_range_m``: the detector boxes whose centre column lies inside the
    person's box, grown by a quarter of its width on each side (cyclic), and whose rows
    overlap it, are that person's. None: *missed*; two or more: *doubled* (the seam shows
    the person twice); one with IoU < :data:`WHOLE_IOU` with the true box: *cut* (the seam
    tore it or left a ghost that widened it); else *whole*.

    Parameters
    ----------
    width : panorama width W, pixels.
    strips : overlap strips, ``[(first column, end column), …]`` (``Stitcher.overlap_columns()``).
    distance_range_m : true distances scored, metres.

    Examples
    --------
    One person in a strip, seen as two boxes:

    >>> import numpy as np
    >>> from thermokit.detect import Detections
    >>> s = SeamDoubling(100, [(40, 60)])
    >>> gt = Detections(np.array([[45.0, 10, 55, 40]], np.float32), np.ones(1), None,
    ...                 np.array([7]), {"distance_m": np.array([3.0])})
    >>> s.add(gt, Detections(np.array([[44.0, 10, 49, 40], [51, 10, 56, 40]], np.float32)))
    >>> s.summary()["doubled"]
    1
    """

    width: float
    strips: Sequence[tuple[int, int]]
    distance_range_m: tuple[float, float] = (2.0, 5.0)
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(OUTCOMES, 0))
    _ious: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        w = round(self.width)
        if w <= 0:
            raise InvalidInputError(f"width must be a positive number of pixels, got {self.width}")
        self._in_strip = np.zeros(w, bool)
        for c0, c1 in self.strips:
            self._in_strip[np.arange(int(c0), int(c1)) % w] = True

    def add(self, gt: Detections, detected: Detections) -> None:
        """One frame set: the ground truth (``data["distance_m"]``) and the detector's boxes."""
        if "distance_m" not in gt.data:
            raise InvalidInputError(
                "ground truth needs data['distance_m'] (GroundTruthBoxes.for_frame_set)"
            )
        w = len(self._in_strip)
        lo, hi = self.distance_range_m
        keep = gt.confidence != 0
        dist = gt.data["distance_m"]
        boxes = gt.xyxy.astype(np.float64)
        centre = np.mod((boxes[:, 0] + boxes[:, 2]) / 2, w)
        col = np.mod(np.floor(centre + 0.5).astype(np.int64), w)
        scored = np.flatnonzero(keep & (dist >= lo) & (dist <= hi) & self._in_strip[col])
        if not len(scored):
            return
        d = detected.xyxy.astype(np.float64)
        d_centre = np.mod((d[:, 0] + d[:, 2]) / 2, w)
        for i in scored:
            x1, y1, x2, y2 = boxes[i]
            grow = 0.25 * (x2 - x1)
            off = np.mod(d_centre - (x1 - grow), w)  # columns right of the grown box's start
            mine = (off <= (x2 - x1) + 2 * grow) & (d[:, 1] < y2) & (d[:, 3] > y1)
            n = int(mine.sum())
            if n == 0:
                self.counts["missed"] += 1
                continue
            if n >= 2:
                self.counts["doubled"] += 1
                continue
            iou = float(box_iou(boxes[i : i + 1], d[mine], wrap_width=float(w))[0, 0])
            self._ious.append(iou)
            self.counts["whole" if iou >= WHOLE_IOU else "cut"] += 1

    def summary(self) -> dict[str, float | int]:
        """Counts per outcome, ``people`` (boxes scored), percentages and the mean IoU."""
        n = sum(self.counts.values())
        out: dict[str, float | int] = {"people": n, **self.counts}
        for k in OUTCOMES:
            out[f"{k}_pct"] = 100.0 * self.counts[k] / n if n else float("nan")
        out["mean_iou_single"] = float(np.mean(self._ious)) if self._ious else float("nan")
        return out
