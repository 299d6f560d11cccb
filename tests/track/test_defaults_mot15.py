"""The library defaults on the four real MOT15 sequences vs the peer (Roboflow trackers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from thermokit.detect import Detections, read_mot
from thermokit.track import ByteTrack, evaluate_mot, track_sequence

SEQUENCES = ("TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1", "ADL-Rundle-6")


def _mota(folder: Path, make) -> float:
    rate_file = folder / "frame_rate.txt"
    rate = float(rate_file.read_text().split()[0]) if rate_file.exists() else 25.0
    det, gt = read_mot(folder / "det.txt"), read_mot(folder / "gt.txt")
    pred = track_sequence(det, make(rate), num_frames=max(gt))
    return float(evaluate_mot(gt, pred, num_frames=max(gt))["MOTA"])


class _Peer:
    """Roboflow ``trackers`` ByteTrack (defaults) behind the thermokit tracker interface."""

    def __init__(self, rate: float) -> None:
        import supervision as sv
        from trackers import ByteTrackTracker

        self.sv, self.tracker = sv, ByteTrackTracker(frame_rate=rate)

    def update(self, dets: Detections, frame: object = None) -> Detections:
        out = self.tracker.update(
            self.sv.Detections(
                xyxy=dets.xyxy.astype(np.float64),
                confidence=dets.confidence.astype(np.float64),
                class_id=np.zeros(len(dets), int),
            )
        )
        ids = np.asarray(out.tracker_id if out.tracker_id is not None else [], np.int64)
        keep = ids >= 0
        return Detections(
            np.asarray(out.xyxy, np.float32).reshape(-1, 4)[keep], tracker_id=ids[keep]
        )


@pytest.mark.slow
@pytest.mark.parametrize("name", SEQUENCES)
def test_defaults_beat_the_peer(shared_data: Path, name: str) -> None:
    pytest.importorskip("trackers")
    folder = shared_data / "mot15" / name
    ours = _mota(folder, lambda r: ByteTrack(frame_rate=r))
    assert ours >= _mota(folder, _Peer)


def test_panotherm_keeps_the_reference_constants() -> None:
    """PanoTherm was tuned on the reference constants: new library defaults must not leak in."""
    from thermokit.apps.panotherm._defaults import default_tracker
    from thermokit.track import BYTETRACK_REFERENCE

    tracker = default_tracker(776.0)
    for name, value in BYTETRACK_REFERENCE.items():
        expected = 0.9 if name == "match_thresh" else value
        assert getattr(tracker, name) == expected, name
    assert tracker.wrap_width == 776.0
