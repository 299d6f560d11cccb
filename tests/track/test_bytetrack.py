"""ByteTrack: life cycle, BYTE's low-score association, the panorama seam, real MOT15 data."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.detect import Detections, read_mot
from thermokit.track import ByteTrack, evaluate_mot, track_sequence


def _box(cx: float, cy: float = 100.0, w: float = 30.0, h: float = 80.0) -> list[float]:
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


def _dets(boxes: list[list[float]], scores: list[float] | None = None, **data) -> Detections:
    return Detections(np.array(boxes).reshape(-1, 4), confidence=scores, data=data)


def test_zero_detections_never_crash() -> None:
    out = ByteTrack().update(Detections.empty())
    assert len(out) == 0 and out.xyxy.shape == (0, 4)
    tracker = ByteTrack()
    tracker.update(_dets([_box(100)], [0.9]))
    for _ in range(3):
        assert len(tracker.update(Detections.empty())) == 0
    assert tracker.num_tracks == 1  # kept as lost
    assert len(tracker.update(Detections(np.zeros((0, 4))))) == 0
    # degenerate boxes are legal Detections but cannot be tracked: ignored (even on frame 1,
    # where new tracks are confirmed at once)
    fresh = ByteTrack()
    assert len(fresh.update(_dets([[5, 5, 5, 40], [10, 10, 30, 10]], [0.9, 0.9]))) == 0
    assert fresh.num_tracks == 0


def test_first_frame_confirms_later_tracks_need_two_frames() -> None:
    tracker = ByteTrack()
    out = tracker.update(_dets([_box(100)], [0.9]))
    np.testing.assert_array_equal(out.tracker_id, [1])  # frame 1: activated at once
    out = tracker.update(_dets([_box(102), _box(400)], [0.9, 0.9]))
    np.testing.assert_array_equal(out.tracker_id, [1])  # the new one is unconfirmed
    out = tracker.update(_dets([_box(104), _box(402)], [0.9, 0.9]))
    np.testing.assert_array_equal(out.tracker_id, [1, 2])


def test_constant_motion_keeps_one_id_and_data_follow() -> None:
    tracker = ByteTrack(output_boxes="detection")
    ids = []
    for t in range(40):
        out = tracker.update(
            _dets([_box(50 + 5 * t)], [0.95], temperature_max_c=np.array([33.0 + t]))
        )
        ids.append(int(out.tracker_id[0]))
        assert out.data["temperature_max_c"][0] == pytest.approx(33.0 + t)
        np.testing.assert_allclose(out.xyxy[0], _box(50 + 5 * t))  # the detection's box
    assert set(ids) == {1}


def test_low_score_detections_continue_but_never_start_tracks() -> None:
    tracker = ByteTrack()
    tracker.update(_dets([_box(100)], [0.9]))
    for t in range(1, 6):  # occlusion: the detector is unsure, score 0.3
        out = tracker.update(_dets([_box(100 + 3 * t), _box(600)], [0.3, 0.3]))
        np.testing.assert_array_equal(out.tracker_id, [1])
    # a new high-but-not-confident detection (0.55 < track_thresh + 0.1) starts nothing
    tracker.update(_dets([_box(118), _box(300)], [0.9, 0.55]))
    out = tracker.update(_dets([_box(121), _box(300)], [0.9, 0.55]))
    np.testing.assert_array_equal(out.tracker_id, [1])


def test_lost_track_is_refound_within_the_buffer_only() -> None:
    tracker = ByteTrack(track_buffer=10, frame_rate=30)
    tracker.update(_dets([_box(100)], [0.9]))
    for _ in range(5):
        tracker.update(Detections.empty())
    out = tracker.update(_dets([_box(100)], [0.9]))
    np.testing.assert_array_equal(out.tracker_id, [1])
    for _ in range(15):
        tracker.update(Detections.empty())
    tracker.update(_dets([_box(100)], [0.9]))
    out = tracker.update(_dets([_box(100)], [0.9]))
    assert out.tracker_id[0] != 1  # the old track has been removed: a new id


def test_lost_tracks_expose_their_prediction_without_changing_the_tracker() -> None:
    def run(peek: bool) -> tuple[list, list]:
        tracker = ByteTrack(track_buffer=10, frame_rate=30, wrap_width=400.0)
        ids, lost = [], []
        for f in range(12):
            cx = (380.0 + 4.0 * f) % 400  # moving right, across the seam
            dets = _dets([_box(cx, w=10)], [0.9]) if f < 6 or f >= 9 else Detections.empty()
            ids.append(tracker.update(dets).tracker_id.tolist())
            if peek:
                lost.append(tracker.lost_xyxy())
        return ids, lost

    ids, lost = run(peek=True)
    assert ids == run(peek=False)[0]  # read only
    assert ids[:6] == [[1]] * 6 and ids[6:9] == [[]] * 3 and ids[9:] == [[1]] * 3
    for f in range(6, 9):
        track_id, xyxy, frames_lost = lost[f]
        assert track_id.tolist() == [1] and frames_lost.tolist() == [f - 5]
        cx = 0.5 * (xyxy[0, 0] + xyxy[0, 2])
        assert 0 <= cx < 400 and abs(cx - (380.0 + 4.0 * f) % 400) < 3.0  # constant velocity
    assert all(len(lost[f][0]) == 0 for f in (0, 5, 9, 11))


def test_forecast_is_what_the_next_update_predicts() -> None:
    tracker = ByteTrack(frame_rate=30, wrap_width=400.0)
    for f in range(6):
        tracker.update(_dets([_box((390.0 + 3.0 * f) % 400, w=10), _box(200.0)], [0.9, 0.9]))
    tracker.update(_dets([_box(200.0)], [0.9]))  # the first one is lost from here
    ids, forecast = tracker.forecast_xyxy()
    tracker.update(_dets([_box(200.0)], [0.9]))
    lost_ids, lost_boxes, _ = tracker.lost_xyxy()
    assert sorted(ids.tolist()) == [1, 2] and lost_ids.tolist() == [1]
    np.testing.assert_allclose(forecast[ids == 1], lost_boxes, atol=1e-9)
    cx = 0.5 * (forecast[ids == 1, 0] + forecast[ids == 1, 2])
    assert 0 <= cx[0] < 400 and abs(cx[0] - (390.0 + 3.0 * 7) % 400) < 2.0


def test_buffer_scales_with_frame_rate() -> None:
    assert ByteTrack(frame_rate=25).max_time_lost == 25
    assert ByteTrack(frame_rate=60, track_buffer=30).max_time_lost == 60


def test_two_targets_crossing_keep_their_ids() -> None:
    tracker = ByteTrack()
    for t in range(60):
        a, b = 100 + 6 * t, 460 - 6 * t  # they pass each other around t = 30
        out = tracker.update(_dets([_box(a, cy=100), _box(b, cy=130)], [0.9, 0.9]))
        np.testing.assert_array_equal(out.tracker_id, [1, 2])  # in input order: a, b


def _seam_run(tracker: ByteTrack, w: float, steps: int = 30) -> list[int]:
    """A person walking right across the seam of a W-wide panorama, 4 px per frame."""
    ids = []
    for t in range(steps):
        cx = (w - 60 + 4 * t) % w
        x1 = cx - 15
        box = [x1 % w, 80, x1 % w + 30, 160]  # x1 in [0, W), x2 may exceed W
        out = tracker.update(_dets([box], [0.9]))
        ids.extend(int(i) for i in out.tracker_id)
    return ids


def test_track_crossing_the_seam_keeps_its_id() -> None:
    w = 770.0
    assert set(_seam_run(ByteTrack(wrap_width=w), w)) == {1}
    # without the cylinder the same scene breaks the track
    assert len(set(_seam_run(ByteTrack(), w))) > 1


def test_wrap_state_boxes_stay_on_the_panorama() -> None:
    w = 770.0
    tracker = ByteTrack(wrap_width=w, output_boxes="state")
    for t in range(30):
        cx = (w - 60 + 4 * t) % w
        out = tracker.update(_dets([[cx - 15, 80, cx + 15, 160]], [0.9]))
        assert np.all(out.xyxy[:, 0] >= 0) and np.all(out.xyxy[:, 0] < w)
        # the state follows the person's centre (nearest copy on the cylinder)
        cx_out = (out.xyxy[:, 0] + out.xyxy[:, 2]) / 2
        assert np.all(np.abs((cx_out - cx + w / 2) % w - w / 2) < 3.0)
    ids, boxes = tracker.predicted_xyxy()
    np.testing.assert_array_equal(ids, [1])
    assert 0 <= (boxes[0, 0] + boxes[0, 2]) / 2 < w


def test_errors() -> None:
    with pytest.raises(InvalidInputError, match=r"track_thresh must be in \[0, 1\]"):
        ByteTrack(track_thresh=5)
    with pytest.raises(InvalidInputError, match="must not exceed track_thresh"):
        ByteTrack(track_thresh=0.3, low_thresh=0.4)
    with pytest.raises(InvalidInputError, match="frame_rate"):
        ByteTrack(frame_rate=0)
    with pytest.raises(InvalidInputError, match="output_boxes"):
        ByteTrack(output_boxes="kalman")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match=r"takes thermokit\.detect\.Detections"):
        ByteTrack().update(np.zeros((1, 4)))  # type: ignore[arg-type]


def test_track_sequence_feeds_gaps() -> None:
    frames = {1: _dets([_box(100)], [0.9]), 4: _dets([_box(100)], [0.9])}
    out = track_sequence(frames, ByteTrack(), num_frames=6)
    assert sorted(out) == [1, 4]  # frames 2, 3 were fed empty (the track coasted)
    assert out[4].tracker_id[0] == 1
    with pytest.raises(InvalidInputError, match=r"numbered 1\.\.num_frames"):
        track_sequence(frames, ByteTrack(), num_frames=2)


def test_real_mot15_tud_campus_beats_sort(shared_data: Path) -> None:
    """The library defaults vs SORT's published 62.7 MOTA (README, MOT devkit)."""
    seq = shared_data / "mot15" / "TUD-Campus"
    det, gt = read_mot(seq / "det.txt"), read_mot(seq / "gt.txt")
    t0 = time.perf_counter()
    pred = track_sequence(det, ByteTrack(frame_rate=25), num_frames=max(gt))
    metrics = evaluate_mot(gt, pred)
    assert time.perf_counter() - t0 < 10.0
    assert metrics["MOTA"] >= 62.7
    assert metrics["IDSW"] <= 6  # SORT: 6
