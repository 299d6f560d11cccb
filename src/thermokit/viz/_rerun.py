"""Optional Rerun (``rerun-sdk``) recording of a PanoTherm run: open the .rrd in the viewer."""

from __future__ import annotations

from collections.abc import Collection, Sequence
from pathlib import Path
from types import ModuleType, TracebackType

import numpy as np

from thermokit._check import check_points
from thermokit._errors import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.detect import Detections
from thermokit.viz._panorama import default_labels
from thermokit.viz._radar import ZoneLike
from thermokit.viz._style import ALERT_RGB, track_rgb

_INSTALL_HINT = 'pip install "thermokit[viz]"  (or: pip install rerun-sdk)'
_ZONE_FREE_RGB = (255, 190, 0)


def _import_rerun() -> ModuleType:
    try:
        import rerun
    except ImportError as exc:
        raise ThermokitError(
            f"Rerun logging needs the optional extra 'viz' (rerun-sdk), which is not installed: "
            f"{_INSTALL_HINT}; or remove 'rerun' from the outputs"
        ) from exc
    return rerun


class RerunLogger:
    """Log panoramas, detections, tracks and zones of a run to a Rerun ``.rrd`` file.

    Entities: ``panorama`` (image), ``panorama/detections`` (boxes, pixels), ``radar``
    (image), ``vehicle/tracks`` (points, metres, vehicle frame on the ground z = 0),
    ``vehicle/zones`` (closed line strips; red when occupied). Timelines: ``frame``
    (sequence) and ``time`` (seconds).

    Parameters
    ----------
    path_rrd : str or Path
        Output file; its folder must exist.
    application_id : str
        Shown by the Rerun viewer.

    Raises
    ------
    ThermokitError
        ``rerun-sdk`` is not installed (the message gives the pip command).
    ThermokitIOError
        The output folder does not exist.
    """

    def __init__(
        self, path_rrd: str | Path, *, application_id: str = "thermokit-panotherm"
    ) -> None:
        self.path = Path(path_rrd)
        if not self.path.parent.is_dir():
            raise ThermokitIOError(
                f"cannot write {self.path}: folder {self.path.parent} does not exist; create it"
            )
        self._rr = _import_rerun()
        self._rec = self._rr.RecordingStream(application_id=application_id)
        self._rec.save(str(self.path))
        self._closed = False

    def log(
        self,
        frame_index: int,
        time_s: float,
        *,
        panorama_rgb: np.ndarray | None = None,
        detections: Detections | None = None,
        labels: Sequence[str] | None = None,
        tracks_xy_m: np.ndarray | None = None,
        ids: np.ndarray | None = None,
        zones: Sequence[ZoneLike] = (),
        occupied: Collection[str] = (),
        radar_rgb: np.ndarray | None = None,
    ) -> None:
        """Log one frame set's worth of results (every argument but the time is optional).

        Parameters
        ----------
        frame_index : int
            Frame-set index (timeline ``frame``).
        time_s : float
            Seconds (timeline ``time``).
        panorama_rgb, radar_rgb : (H, W, 3) uint8 RGB, optional
        detections : Detections, optional
            Boxes in panorama pixels (``uv``: pixel centres at integers; logged shifted by ½ px
            to Rerun's corner convention); a box wrapping past the seam is logged as two when
            ``panorama_rgb`` gives the width.
        labels : sequence of str, optional
            One per detection; default ``#id d.d m``.
        tracks_xy_m : (N, 2) float64, metres, vehicle frame; ids : (N,) int
        zones : sequence of Zone; occupied : names of the occupied zones
        """
        if self._closed:
            raise ThermokitError(f"RerunLogger for {self.path} is closed: open a new one")
        rr, rec = self._rr, self._rec
        rec.set_time("frame", sequence=int(frame_index))
        rec.set_time("time", duration=float(time_s))
        if panorama_rgb is not None:
            rec.log("panorama", rr.Image(_rgb(panorama_rgb, "panorama_rgb")))
        if radar_rgb is not None:
            rec.log("radar", rr.Image(_rgb(radar_rgb, "radar_rgb")))
        if detections is not None:
            self._log_boxes(detections, labels, panorama_rgb)
        if tracks_xy_m is not None:
            xy = check_points(tracks_xy_m, "tracks_xy_m", 2)
            tid = np.asarray(ids if ids is not None else np.full(len(xy), -1), dtype=np.int64)
            if tid.shape != (len(xy),):
                raise InvalidInputError(f"ids must have shape ({len(xy)},), got {tid.shape}")
            points = np.column_stack([xy, np.zeros(len(xy))])
            rec.log(
                "vehicle/tracks",
                rr.Points3D(
                    points,
                    colors=[track_rgb(int(t)) for t in tid],
                    labels=[f"#{int(t)}" for t in tid],
                    radii=0.15,
                ),
            )
        if zones:
            strips, colours = [], []
            for zone in zones:
                poly = np.asarray(zone.polygon_xy_m, dtype=np.float64)
                ring = np.vstack([poly, poly[:1]])
                strips.append(np.column_stack([ring, np.zeros(len(ring))]))
                colours.append(ALERT_RGB if zone.name in occupied else _ZONE_FREE_RGB)
            rec.log(
                "vehicle/zones",
                rr.LineStrips3D(strips, colors=colours, labels=[z.name for z in zones]),
            )

    def _log_boxes(
        self,
        detections: Detections,
        labels: Sequence[str] | None,
        panorama_rgb: np.ndarray | None,
    ) -> None:
        rr = self._rr
        texts = default_labels(detections) if labels is None else list(labels)
        if len(texts) != len(detections):
            raise InvalidInputError(
                f"labels must have one entry per detection ({len(detections)}), got {len(texts)}"
            )
        boxes, box_labels, colours = [], [], []
        width = None if panorama_rgb is None else panorama_rgb.shape[1]
        for xyxy, tid, text in zip(detections.xyxy, detections.tracker_id, texts, strict=True):
            # Rerun puts pixel corners at integers, thermokit (OpenCV) pixel centres: shift ½ px
            x1, y1, x2, y2 = xyxy.astype(np.float64) + 0.5
            parts = [np.array([x1, y1, x2, y2])]
            if width is not None and x2 > width:  # wraps past the seam
                parts = [np.array([x1, y1, width, y2]), np.array([0.0, y1, x2 - width, y2])]
            for part in parts:
                boxes.append(part)
                box_labels.append(text)
                colours.append(track_rgb(int(tid)))
        self._rec.log(
            "panorama/detections",
            rr.Boxes2D(
                array=np.array(boxes, dtype=np.float64).reshape(-1, 4),
                array_format=rr.Box2DFormat.XYXY,
                labels=box_labels,
                colors=colours,
            ),
        )

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if not self._closed:
            self._rec.flush()
            self._rec.disconnect()
            self._closed = True

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _rgb(image: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise InvalidInputError(f"{name} must be (H, W, 3) uint8 RGB, got {arr.shape} {arr.dtype}")
    return arr
