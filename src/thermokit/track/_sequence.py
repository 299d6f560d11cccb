"""Running a box tracker over a whole recorded sequence (e.g. a MOTChallenge ``det.txt``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.detect import Detections
from thermokit.thermal import FrameInfo


class BoxTracker(Protocol):
    """A stage with ``update(detections, frame=None) -> detections`` (e.g. :class:`ByteTrack`).

    ``frame`` is the frame set's :class:`~thermokit.thermal.FrameInfo`; a tracker that does
    not need it ignores it, one that does raises when it is missing.
    """

    def update(self, detections: Detections, frame: FrameInfo | None = None) -> Detections: ...


def track_sequence(
    frames: Mapping[int, Detections],
    tracker: BoxTracker,
    *,
    num_frames: int | None = None,
    warps: Mapping[int, np.ndarray] | None = None,
) -> dict[int, Detections]:
    """Feed frames 1..``num_frames`` to ``tracker`` in order, empty frames included.

    Parameters
    ----------
    frames : Mapping[int, Detections]
        1-based frame -> detections (frames without detections may be absent).
    tracker : BoxTracker
        Fresh tracker; frame gaps are fed as empty Detections so lost-track ages stay right.
    num_frames : int, optional
        Default: the last frame in ``frames``.
    warps : Mapping[int, ndarray], optional
        Frame -> camera motion from the previous frame (e.g. :class:`CameraMotion`), passed
        as ``tracker.update(detections, warp=...)`` (:class:`ByteTrack`); frames without
        one get none.

    Returns
    -------
    dict[int, Detections]
        Frame -> tracked detections (``tracker_id`` >= 0); frames without tracks are absent.
    """
    last = max(frames, default=0)
    count = last if num_frames is None else int(num_frames)
    if count < last or any(int(f) != f or f < 1 for f in frames):
        raise InvalidInputError(
            f"frames must be numbered 1..num_frames ({count}); got {min(frames)}..{last}"
        )
    empty = Detections.empty()
    out: dict[int, Detections] = {}
    if warps is not None and not hasattr(tracker, "_check_warp"):
        raise InvalidInputError(
            f"warps need a tracker that takes update(..., warp=...) (ByteTrack), got "
            f"{type(tracker).__name__}"
        )
    for f in range(1, count + 1):
        warp = None if warps is None else warps.get(f)
        if warp is None:
            tracked = tracker.update(frames.get(f, empty))
        else:
            tracked = tracker.update(frames.get(f, empty), warp=warp)  # type: ignore[call-arg]
        if len(tracked):
            out[f] = tracked
    return out
