"""evaluate_mot: hand-counted CLEAR / identity values and parity with trackeval's MOT15 path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.tolerances import MOT_PARITY
from thermokit import InvalidInputError
from thermokit.detect import Detections, read_mot, write_mot
from thermokit.track import ByteTrack, evaluate_mot, track_sequence


def _frame(boxes: list[list[float]], ids: list[int], conf: list[float] | None = None):
    return Detections(np.array(boxes, float).reshape(-1, 4), confidence=conf, tracker_id=ids)


A = [0, 0, 10, 20]
B = [50, 0, 60, 20]


def _gt() -> dict[int, Detections]:
    return {f: _frame([A, B], [1, 2]) for f in range(1, 5)}  # 2 objects, 4 frames: 8 gt boxes


def test_perfect_result() -> None:
    m = evaluate_mot(_gt(), _gt())
    assert (m["MOTA"], m["IDF1"], m["HOTA"], m["MOTP"]) == (100.0, 100.0, 100.0, 100.0)
    assert (m["FP"], m["FN"], m["IDSW"], m["num_frames"]) == (0, 0, 0, 4)


def test_hand_counted_errors() -> None:
    pred = {
        1: _frame([A, B], [7, 8]),
        2: _frame([A, B, [200, 200, 210, 220]], [7, 8, 9]),  # one false positive
        3: _frame([A], [7]),  # B missed
        4: _frame([A, B], [7, 5]),  # B comes back with another id: one switch
    }
    m = evaluate_mot(_gt(), pred)
    # MOTA = 1 - (FN + FP + IDSW) / GT = 1 - (1 + 1 + 1) / 8
    assert (m["FP"], m["FN"], m["IDSW"], m["TP"]) == (1, 1, 1, 7)
    assert m["MOTA"] == pytest.approx(100 * (1 - 3 / 8))
    # IDF1: best id mapping 1<->7 (4 frames), 2<->8 (2 frames): IDTP 6 of 8 gt and 8 pred
    assert m["IDF1"] == pytest.approx(100 * 2 * 6 / (8 + 8))


def test_zero_marked_ground_truth_is_ignored() -> None:
    gt = {f: _frame([A, B], [1, 2], conf=[1.0, 0.0]) for f in range(1, 3)}
    m = evaluate_mot(gt, {f: _frame([A], [3]) for f in range(1, 3)})
    assert (m["num_gt_dets"], m["FN"], m["FP"], m["MOTA"]) == (2, 0, 0, 100.0)


def test_empty_prediction_and_errors() -> None:
    m = evaluate_mot(_gt(), {})
    assert (m["FN"], m["TP"], m["MOTA"]) == (8, 0, 0.0)
    with pytest.raises(InvalidInputError, match="without a track id"):
        evaluate_mot(_gt(), {1: Detections(np.array([A], float))})
    with pytest.raises(InvalidInputError, match="same id twice"):
        evaluate_mot(_gt(), {1: _frame([A, B], [3, 3])})
    with pytest.raises(InvalidInputError, match="integers >= 1"):
        evaluate_mot({0: _frame([A], [1])}, {})
    with pytest.raises(InvalidInputError, match="num_frames = 2"):
        evaluate_mot(_gt(), {}, num_frames=2)


def test_parity_with_trackeval_mot15_pipeline(shared_data: Path, tmp_path: Path) -> None:
    """Same numbers as trackeval's own file reader + MOT15 preprocessing on real data."""
    trackeval = pytest.importorskip("trackeval")
    seq = "TUD-Campus"
    src = shared_data / "mot15" / seq
    # mark every 7th ground-truth row "ignore" (conf 0) to exercise the MOT15 rule too
    rows = [line.split(",") for line in (src / "gt.txt").read_text().splitlines()]
    for i in range(0, len(rows), 7):
        rows[i][6] = "0"
    gt_file = tmp_path / "gt" / seq / "gt" / "gt.txt"
    gt_file.parent.mkdir(parents=True)
    gt_file.write_text("".join(",".join(r) + "\n" for r in rows))
    gt = read_mot(gt_file)
    pred = track_sequence(read_mot(src / "det.txt"), ByteTrack(frame_rate=25), num_frames=71)
    write_mot(tmp_path / "trackers" / "ours" / "data" / f"{seq}.txt", pred, decimals=6)
    dataset = trackeval.datasets.MotChallenge2DBox(
        {
            "GT_FOLDER": str(tmp_path / "gt"),
            "TRACKERS_FOLDER": str(tmp_path / "trackers"),
            "BENCHMARK": "MOT15",
            "SKIP_SPLIT_FOL": True,
            "SEQ_INFO": {seq: 71},
            "TRACKERS_TO_EVAL": ["ours"],
            "PRINT_CONFIG": False,
        }
    )
    data = dataset.get_preprocessed_seq_data(dataset.get_raw_seq_data("ours", seq), "pedestrian")
    quiet = {"PRINT_CONFIG": False}
    clear = trackeval.metrics.CLEAR(quiet).eval_sequence(data)
    ident = trackeval.metrics.Identity(quiet).eval_sequence(data)
    hota = trackeval.metrics.HOTA().eval_sequence(data)
    ours_file = tmp_path / "trackers" / "ours" / "data" / f"{seq}.txt"
    ours = evaluate_mot(gt, read_mot(ours_file), zero_marked="drop")  # trackeval's MOT15 rule
    assert ours["MOTA"] == pytest.approx(100 * clear["MOTA"], abs=MOT_PARITY)
    assert ours["IDF1"] == pytest.approx(100 * ident["IDF1"], abs=MOT_PARITY)
    assert ours["HOTA"] == pytest.approx(100 * np.mean(hota["HOTA"]), abs=MOT_PARITY)
    assert ours["num_gt_dets"] == 359 - len(range(0, 359, 7))
    assert (ours["IDSW"], ours["FP"], ours["FN"]) == (
        clear["IDSW"],
        clear["CLR_FP"],
        clear["CLR_FN"],
    )
