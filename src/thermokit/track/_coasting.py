"""One tracking stage for a sensor with blind spells: box tracker + id bridging + coasting.

A 360° rig loses sight of a sector now and then (a camera's NUC freeze, a dropped camera).
:class:`CoastingTracker` runs, per frame set, the whole sequence an app would otherwise
glue together by hand:

1. **forecast** — where the box tracker will predict its confirmed tracks
   (:meth:`ByteTrack.forecast_xyxy`, read before the update); those whose centre falls in a
   blind column are the ones that may have to be shown;
2. **update** — the box tracker on this frame set's detections;
3. **reacquire** — :class:`~thermokit.track.Reacquirer` gives a new track the id of the
   person it lost (optional);
4. **coast** — of the tracker's lost tracks (:meth:`ByteTrack.lost_xyxy`), those that
   vanished in a blind sector and are still predicted inside it are added on their forecast
   box (:meth:`Reacquirer.coast`), localised by the injected ``localize`` callable, with
   ``data["coasted"]`` True.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.detect import Detections
from thermokit.thermal import FrameInfo
from thermokit.track._bytetrack import ByteTrack
from thermokit.track._reacquire import Reacquirer, checked_frame


class CoastingTracker:
    """Stage: ``update(detections, frame) -> tracked`` — track, bridge ids, coast when blind.

    Parameters
    ----------
    tracker : ByteTrack
        The box tracker (on a panorama: with ``wrap_width`` = W). Any tracker with
        ``update``, ``forecast_xyxy`` and ``lost_xyxy`` like :class:`ByteTrack` works.
    reacquirer : Reacquirer, optional
        Bridges ids and decides which lost tracks coast. Without it the stage is the box
        tracker plus ``data["coasted"]`` (all False), and ``frame`` is not needed.
    localize : callable ``(Detections) -> Detections``, optional
        Adds the metric columns to the coasting tracks' forecast boxes, the same way the
        detections given to :meth:`update` were localised (e.g.
        :meth:`thermokit.localize.Localizer.update`): one row out per row in, the same
        ``data`` keys as those detections. Default: coasting rows keep NaN / 0 there.

    Attributes
    ----------
    tracker, reacquirer, localize
        As given.

    Notes
    -----
    The output is the tracker's (then bridged) rows in their order, followed by the
    coasting rows. A coasting row has the forecast box (``x1`` in [−0.5, W − 0.5), ``x2``
    may pass W), ``confidence`` 0, ``class_id`` 0, the output id, NaN / 0 in every ``data``
    column the localiser does not fill (detector statistics) and ``coasted`` True.
    """

    def __init__(
        self,
        tracker: ByteTrack,
        reacquirer: Reacquirer | None = None,
        *,
        localize: Callable[[Detections], Detections] | None = None,
    ) -> None:
        for name in ("update", "forecast_xyxy", "lost_xyxy"):
            if not callable(getattr(tracker, name, None)):
                raise InvalidInputError(
                    f"tracker must have a {name}() method like thermokit.track.ByteTrack, got "
                    f"{type(tracker).__name__}"
                )
        if reacquirer is not None and not isinstance(reacquirer, Reacquirer):
            raise InvalidInputError(
                f"reacquirer must be a thermokit.track.Reacquirer or None, got "
                f"{type(reacquirer).__name__}"
            )
        if localize is not None and not callable(localize):
            raise InvalidInputError(
                "localize must be a callable (Detections) -> Detections such as "
                f"Localizer(...).update, got {type(localize).__name__}"
            )
        self.tracker = tracker
        self.reacquirer = reacquirer
        self.localize = localize

    def reset(self) -> None:
        """Forget every track (the tracker's and the reacquirer's)."""
        self.tracker.reset()
        if self.reacquirer is not None:
            self.reacquirer.reset()

    def update(self, detections: Detections, frame: FrameInfo | None = None) -> Detections:
        """Advance one frame set.

        Parameters
        ----------
        detections : Detections
            This frame set's detections (any N, including 0), already localised when a
            ``localize`` is given (the reacquirer uses ``data["ground_xy_m"]`` when present).
        frame : FrameInfo
            Required with a reacquirer: ``index`` (increasing frame-set counter) and
            ``blind_columns`` ((W,) bool, None = nothing blind). Ignored without one.

        Returns
        -------
        Detections
            One row per confirmed track shown in this frame set, ``tracker_id`` ≥ 1 (the
            bridged id), ``data`` of the detections plus ``coasted`` (N,) bool: True for a
            track shown on its forecast box while its sector is blind.

        Raises
        ------
        InvalidInputError
            Not Detections; with a reacquirer: no FrameInfo, or blind columns not W wide.
        """
        if not isinstance(detections, Detections):
            raise InvalidInputError(
                f"update() takes thermokit.detect.Detections, got {type(detections).__name__}"
            )
        n = len(detections)
        data = {**detections.data, "coasted": np.zeros(n, bool)}
        dets = Detections._trusted(
            detections.xyxy, detections.confidence, detections.class_id, detections.tracker_id, data
        )
        re = self.reacquirer
        if re is None:
            return self.tracker.update(dets, frame)
        info = checked_frame(frame, re.width, "CoastingTracker.update()")
        blind = info.blind_columns
        ahead = None if blind is None else self._forecast_in(blind, data)
        tracked = re.update(self.tracker.update(dets, info), info)
        if ahead is None:
            return tracked
        lost_ids, _, _ = self.tracker.lost_xyxy()
        ahead = ahead[np.isin(ahead.tracker_id, lost_ids)]
        ids, index = re.coast(ahead.tracker_id, ahead.xyxy, info, tracked.tracker_id)
        if not len(ids):
            return tracked
        shown = ahead[index].with_tracker_id(ids)
        if self.localize is not None:
            shown = self.localize(shown)
        return Detections.merge([tracked, shown])

    def _forecast_in(self, blind: np.ndarray, data: dict[str, np.ndarray]) -> Detections | None:
        """The tracker's forecast boxes whose centre column is blind, or None.

        ``tracker_id`` = the tracker's own id, ``data`` NaN / 0 with ``coasted`` True.
        """
        if not blind.any():
            return None
        ids, xyxy = self.tracker.forecast_xyxy()
        w = len(blind)
        centre = np.floor(0.5 * (xyxy[:, 0] + xyxy[:, 2]) + 0.5).astype(np.int64) % w
        keep = blind[centre]
        if not keep.any():
            return None
        xyxy = xyxy[keep]
        xyxy[:, [0, 2]] -= (np.floor((xyxy[:, 0] + 0.5) / w) * w)[:, None]
        m = len(xyxy)
        fill = {
            k: np.full((m, *v.shape[1:]), np.nan if v.dtype.kind == "f" else 0, v.dtype)
            for k, v in data.items()
        }
        fill["coasted"] = np.ones(m, bool)
        return Detections._trusted(
            xyxy.astype(np.float32), np.zeros(m, np.float32), np.zeros(m, np.int64), ids[keep], fill
        )

    def coasting(self) -> tuple[np.ndarray, np.ndarray]:
        """Tracks that vanished in a blind sector and may still be re-found.

        Returns
        -------
        ids : (K,) int64
            Their output ids (none without a reacquirer).
        xy_m : (K, 2) float64, metres
            Their last ground position (NaN when it was not localised).
        """
        if self.reacquirer is None:
            return np.zeros(0, np.int64), np.zeros((0, 2))
        return self.reacquirer.coasting()

    def __repr__(self) -> str:
        parts = [type(self.tracker).__name__]
        if self.reacquirer is not None:
            parts.append("Reacquirer")
        if self.localize is not None:
            parts.append("localize")
        return f"CoastingTracker({' + '.join(parts)})"
