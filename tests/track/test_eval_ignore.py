"""evaluate_mot ignore handling: conf-0 ground truth, DontCare regions, class filters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from thermokit import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.detect import Detections, read_mot, write_mot
from thermokit.track import evaluate_mot, read_ignore_regions


def _frame(boxes, ids, conf=None, cls=None) -> Detections:
    return Detections(
        np.array(boxes, float).reshape(-1, 4), confidence=conf, class_id=cls, tracker_id=ids
    )


A = [0, 0, 10, 20]
B = [50, 0, 60, 20]
B_OFF = [56, 0, 66, 20]  # IoU with B = 4 * 20 / (16 * 20) = 0.25 < 0.5
R = [95, 95, 130, 130]  # a DontCare region
C = [100, 100, 110, 120]  # fully inside R
D = [125, 100, 135, 120]  # exactly half inside R (x 125..130 of 125..135)
E = [127, 100, 137, 120]  # 30 % inside R


def test_prediction_on_a_zero_marked_box_is_no_longer_a_false_positive() -> None:
    gt = {f: _frame([A, B], [1, 2], conf=[1.0, 0.0]) for f in (1, 2)}  # B: ignore, 2 targets
    pred = {1: _frame([A, B], [7, 8]), 2: _frame([A, B_OFF], [7, 8])}
    old = evaluate_mot(gt, pred, zero_marked="drop")  # trackeval's MOT15 path, the old result
    # MOTA = 1 - (FN + FP + IDSW) / GT = 1 - (0 + 2 + 0) / 2
    assert (old["FP"], old["TP"], old["MOTA"], old["pred_removed"]) == (2, 2, 0.0, 0)
    new = evaluate_mot(gt, pred)
    # the prediction on B in frame 1 is removed; B_OFF (IoU 0.25) stays an FP: 1 - 1 / 2
    assert (new["FP"], new["FN"], new["TP"], new["IDSW"]) == (1, 0, 2, 0)
    assert new["MOTA"] == pytest.approx(50.0)
    assert (new["pred_removed"], new["pred_removed_zero_marked"]) == (1, 1)
    assert (new["gt_ignored"], new["gt_ignored_zero_marked"], new["num_gt_dets"]) == (2, 2, 2)
    assert new["num_pred_dets"] == 3


def test_prediction_on_a_target_next_to_an_ignored_box_is_kept() -> None:
    # one prediction, a target and an overlapping conf-0 box: Hungarian on all gt rows gives
    # it to the target (IoU 1 vs 0.82), so it stays a true positive
    gt = {1: _frame([A, [0, 0, 10, 18]], [1, 2], conf=[1.0, 0.0])}
    m = evaluate_mot(gt, {1: _frame([A], [5])})
    assert (m["TP"], m["FP"], m["pred_removed"], m["MOTA"]) == (1, 0, 0, 100.0)


def test_dontcare_region_removes_unmatched_predictions_at_least_half_inside() -> None:
    gt = {1: _frame([A], [1]), 2: _frame([A, C], [1, 2])}  # 3 targets
    pred = {1: _frame([A, C, D, E], [7, 8, 9, 10]), 2: _frame([A, C], [7, 8])}
    plain = evaluate_mot(gt, pred)
    assert (plain["FP"], plain["MOTA"]) == (3, 0.0)  # C, D, E in frame 1
    regions = [(1, R), (2, R)]
    m = evaluate_mot(gt, pred, ignore_regions=regions)
    # frame 1: C (100 %) and D (50 %) removed, E (30 %) stays FP; frame 2: C matches a
    # target inside the region and stays a TP. MOTA = 1 - 1 / 3
    assert (m["FP"], m["TP"], m["FN"]) == (1, 3, 0)
    assert m["MOTA"] == pytest.approx(100 * (1 - 1 / 3))
    assert (m["pred_removed"], m["pred_removed_dontcare"], m["gt_ignored"]) == (2, 2, 0)
    as_mapping = {1: np.array([R], float), 2: _frame([R], [-1])}
    assert evaluate_mot(gt, pred, ignore_regions=as_mapping) == m


def test_class_filter_makes_other_classes_distractors() -> None:
    gt = {f: _frame([A, B], [1, 2], cls=[1, 7]) for f in (1, 2)}  # 7: static person
    pred = {f: _frame([A, B, E], [7, 8, 9]) for f in (1, 2)}
    every = evaluate_mot(gt, pred)
    assert (every["num_gt_dets"], every["FP"], every["TP"]) == (4, 2, 4)
    m = evaluate_mot(gt, pred, classes=[1])
    # B is a distractor: its rows and the predictions on it go; E stays FP: 1 - 2 / 2
    assert (m["num_gt_dets"], m["TP"], m["FP"], m["FN"], m["MOTA"]) == (2, 2, 2, 0, 0.0)
    assert (m["pred_removed_class"], m["gt_ignored_class"]) == (2, 2)
    assert (m["pred_removed"], m["gt_ignored"]) == (2, 2)
    swapped = evaluate_mot(gt, pred, classes={7})
    assert (swapped["TP"], swapped["FP"], swapped["pred_removed_class"]) == (2, 2, 2)
    with pytest.raises(InvalidInputError, match="needs ground-truth class ids"):
        evaluate_mot({1: _frame([A], [1])}, {}, classes=[1])


def test_no_predictions_and_no_targets() -> None:
    gt = {1: _frame([A, B], [1, 2], conf=[1.0, 0.0])}
    m = evaluate_mot(gt, {}, ignore_regions=[(1, R)])
    assert (m["FN"], m["FP"], m["pred_removed"], m["gt_ignored"], m["MOTA"]) == (1, 0, 0, 1, 0.0)
    only_ignored = {1: _frame([B], [2], conf=[0.0])}
    m = evaluate_mot(only_ignored, {1: _frame([B], [3])})
    assert (m["num_gt_dets"], m["num_pred_dets"], m["FP"], m["pred_removed"]) == (0, 0, 0, 1)
    assert evaluate_mot({}, {}, ignore_regions=[])["num_frames"] == 0


def test_bad_ignore_regions_are_thermokit_errors(tmp_path: Path) -> None:
    bad = tmp_path / "dontcare.txt"
    bad.write_text("1,-1,95,95,35,35,1\nbroken line\n")
    with pytest.raises(ThermokitError, match=r"ignore-region file .*line 2"):
        read_ignore_regions(bad)
    bad.write_text("1,-1,95,95,0,35,1\n2,-1,95,95,35,35,1\n")
    with pytest.raises(ThermokitError, match="nonpositive size"):
        read_ignore_regions(bad)
    bad.write_text("")
    with pytest.raises(ThermokitIOError, match="no usable MOTChallenge line"):
        read_ignore_regions(bad)
    gt = {1: _frame([A], [1])}
    with pytest.raises(InvalidInputError, match="x2 > x1"):
        evaluate_mot(gt, {}, ignore_regions=[(1, [10, 0, 5, 20])])
    with pytest.raises(InvalidInputError, match="integer >= 1"):
        evaluate_mot(gt, {}, ignore_regions=[(0, R)])
    with pytest.raises(InvalidInputError, match="is not"):
        evaluate_mot(gt, {}, ignore_regions=[R])
    with pytest.raises(InvalidInputError, match="xyxy array"):
        evaluate_mot(gt, {}, ignore_regions={1: "R"})
    with pytest.raises(InvalidInputError, match="zero_marked"):
        evaluate_mot(gt, {}, zero_marked="count")  # type: ignore[arg-type]


def test_ignore_file_and_class_column_are_read(tmp_path: Path) -> None:
    regions = tmp_path / "dontcare.txt"
    regions.write_text("1,-1,95,95,35,35,1,-1,-1,-1\n1,-1,0,0,5,5,1\n")
    boxes = read_ignore_regions(regions)
    assert list(boxes) == [1] and boxes[1].shape == (2, 4)
    np.testing.assert_allclose(boxes[1][0], R)
    gt = tmp_path / "gt.txt"
    gt.write_text("1,1,0,0,10,20,1,1,1.0\n1,2,50,0,10,20,1,7,0.5\n1,3,0,0,4,4,1,-0.25,1\n")
    with pytest.warns(UserWarning, match="1 malformed"):
        frames = read_mot(gt, class_column=True)
    assert frames[1].class_id.tolist() == [1, 7]
    assert read_mot(gt)[1].class_id.tolist() == [0, 0, 0]


def test_pets09_gt_as_prediction_has_no_false_positive_from_zero_marked_rows(
    shared_data: Path, tmp_path: Path
) -> None:
    """PETS09-S2L1's 174 conf-0 rows, fed back as predictions, are ignored, not FP."""
    gt_file = shared_data / "mot15" / "PETS09-S2L1" / "gt.txt"
    gt = read_mot(gt_file)
    m = evaluate_mot(gt, gt)
    assert (m["FP"], m["FN"], m["IDSW"], m["MOTA"]) == (0, 0, 0, 100.0)
    assert (m["pred_removed_zero_marked"], m["gt_ignored_zero_marked"]) == (174, 174)
    assert (m["num_gt_dets"], m["num_pred_dets"]) == (4650 - 174, 4650 - 174)
    old = evaluate_mot(gt, gt, zero_marked="drop")
    assert (old["FP"], old["pred_removed"], old["num_pred_dets"]) == (174, 0, 4650)
    # "drop" is trackeval's MOT15 path: the same 174 FP from trackeval itself
    trackeval = pytest.importorskip("trackeval")
    seq = "PETS09-S2L1"
    (tmp_path / "gt" / seq / "gt").mkdir(parents=True)
    (tmp_path / "gt" / seq / "gt" / "gt.txt").write_text(gt_file.read_text())
    # written by write_mot: trackeval reads column 8 of a result as a class, PETS has world x
    write_mot(tmp_path / "trackers" / "gt" / "data" / f"{seq}.txt", gt, decimals=6)
    dataset = trackeval.datasets.MotChallenge2DBox(
        {
            "GT_FOLDER": str(tmp_path / "gt"),
            "TRACKERS_FOLDER": str(tmp_path / "trackers"),
            "BENCHMARK": "MOT15",
            "SKIP_SPLIT_FOL": True,
            "SEQ_INFO": {seq: old["num_frames"]},
            "TRACKERS_TO_EVAL": ["gt"],
            "PRINT_CONFIG": False,
        }
    )
    data = dataset.get_preprocessed_seq_data(dataset.get_raw_seq_data("gt", seq), "pedestrian")
    clear = trackeval.metrics.CLEAR({"PRINT_CONFIG": False}).eval_sequence(data)
    assert (clear["CLR_FP"], clear["CLR_FN"]) == (old["FP"], old["FN"])
    assert 100 * clear["MOTA"] == pytest.approx(old["MOTA"], abs=1e-9)


@pytest.mark.parametrize("mode", ["classes", "zero_marked"])
def test_parity_with_trackeval_mot17_distractor_preprocessing(
    shared_data: Path, tmp_path: Path, mode: str
) -> None:
    """Same numbers as trackeval's MOT17 path (Hungarian, distractor removal) on real data.

    ``classes``: every 5th row static person (7), every 11th distractor (8), every 7th conf 0
    -> ``classes=[1], zero_marked="drop"``. ``zero_marked``: the conf-0 rows are distractors
    (8) in trackeval's file and plain conf-0 rows for thermokit's default ``"ignore"``.
    """
    trackeval = pytest.importorskip("trackeval")
    from thermokit.track import ByteTrack, track_sequence

    seq = "TUD-Campus"
    src = shared_data / "mot15" / seq
    rows = [line.split(",") for line in (src / "gt.txt").read_text().splitlines()]
    for i, r in enumerate(rows):
        r[6] = "0" if i % 7 == 0 else "1"
        if mode == "classes":
            r[7] = "7" if i % 5 == 0 else ("8" if i % 11 == 0 else "1")
        else:
            r[7] = "8" if i % 7 == 0 else "1"
        r[8] = "1"  # visibility
    gt_file = tmp_path / "gt" / seq / "gt" / "gt.txt"
    gt_file.parent.mkdir(parents=True)
    gt_file.write_text("".join(",".join(r) + "\n" for r in rows))
    pred = track_sequence(read_mot(src / "det.txt"), ByteTrack(frame_rate=25), num_frames=71)
    pred_file = tmp_path / "trackers" / "ours" / "data" / f"{seq}.txt"
    write_mot(pred_file, pred, decimals=6)
    dataset = trackeval.datasets.MotChallenge2DBox(
        {
            "GT_FOLDER": str(tmp_path / "gt"),
            "TRACKERS_FOLDER": str(tmp_path / "trackers"),
            "BENCHMARK": "MOT17",
            "SKIP_SPLIT_FOL": True,
            "SEQ_INFO": {seq: 71},
            "TRACKERS_TO_EVAL": ["ours"],
            "PRINT_CONFIG": False,
        }
    )
    data = dataset.get_preprocessed_seq_data(dataset.get_raw_seq_data("ours", seq), "pedestrian")
    clear = trackeval.metrics.CLEAR({"PRINT_CONFIG": False}).eval_sequence(data)
    if mode == "classes":
        ours = evaluate_mot(
            read_mot(gt_file, class_column=True),
            read_mot(pred_file),
            classes=[1],
            zero_marked="drop",
        )
    else:
        ours = evaluate_mot(read_mot(gt_file), read_mot(pred_file))
    assert ours["pred_removed"] > 0
    assert ours["MOTA"] == pytest.approx(100 * clear["MOTA"], abs=1e-9)
    assert (ours["FP"], ours["FN"], ours["IDSW"], ours["num_pred_dets"]) == (
        clear["CLR_FP"],
        clear["CLR_FN"],
        clear["IDSW"],
        data["num_tracker_dets"],
    )
