"""MOTChallenge read / write: known values, malformed files, round trip."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.tolerances import MOT_ROUND_TRIP_CONF, MOT_ROUND_TRIP_PX
from thermokit import InvalidInputError, ThermokitIOError
from thermokit.detect import Detections, MotReadWarning, read_mot, read_mot_report, write_mot


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "f.txt"
    path.write_text(text)
    return path


def test_read_known_values(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        "1,-1,10.5,20,30,40,0.9,-1,-1,-1\n1,-1,0,0,5,5,0.4,-1,-1,-1\n\n3,7,1,2,3,4,1,-1,-1,-1\n",
    )
    frames = read_mot(path)
    assert sorted(frames) == [1, 3]
    np.testing.assert_allclose(frames[1].xyxy[0], [10.5, 20, 40.5, 60])
    np.testing.assert_allclose(frames[1].confidence, [0.9, 0.4], rtol=1e-6)
    np.testing.assert_array_equal(frames[1].tracker_id, [-1, -1])
    assert frames[3].tracker_id[0] == 7
    np.testing.assert_allclose(frames[3].xyxy[0], [1, 2, 4, 6])


def test_whitespace_separated_and_seven_columns(tmp_path: Path) -> None:
    frames = read_mot(_write(tmp_path, "2 4 1 1 2 2 0.5\n"))
    np.testing.assert_allclose(frames[2].xyxy[0], [1, 1, 3, 3])


def test_skips_are_counted_and_warned(tmp_path: Path) -> None:
    text = "\n".join(
        [
            "1,1,0,0,10,10,1,-1,-1,-1",  # ok
            "1,2,0,0,0,10,1,-1,-1,-1",  # zero width
            "1,3,0,0,10,-2,1,-1,-1,-1",  # negative height
            "1,4,0,0,10",  # too few fields
            "x,5,0,0,10,10,1,-1,-1,-1",  # non-numeric
            "0,6,0,0,10,10,1,-1,-1,-1",  # frame 0 (files are 1-based)
            "1.5,7,0,0,10,10,1,-1,-1,-1",  # non-integer frame
            "1,1,5,5,10,10,1,-1,-1,-1",  # duplicate id in frame 1
            "3,1,0,0,10,10,nan,-1,-1,-1",  # NaN
            "2,8,0,0,10,10,1,-1,-1,-1",  # ok
        ]
    )
    path = _write(tmp_path, text)
    frames, report = read_mot_report(path)
    assert (report.lines, report.rows_used) == (10, 2)
    assert report.malformed == 5
    assert report.nonpositive_size == 2
    assert report.duplicate_ids == 1
    assert report.skipped == 8
    assert sorted(frames) == [1, 2]
    assert any("line 2" in e for e in report.examples)
    with pytest.warns(MotReadWarning, match="5 malformed skipped"):
        read_mot(path)


def test_out_of_order_sort_or_skip(tmp_path: Path) -> None:
    path = _write(tmp_path, "2,1,0,0,1,1,1\n1,1,0,0,2,2,1\n2,2,0,0,3,3,1\n")
    frames, report = read_mot_report(path)  # default: keep and sort (MOT16+ gt is by id)
    assert report.out_of_order == 1 and report.skipped == 0
    assert sorted(frames) == [1, 2] and len(frames[2]) == 2
    frames, report = read_mot_report(path, out_of_order="skip")
    assert report.skipped == 1 and sorted(frames) == [2]
    with pytest.raises(InvalidInputError, match="out_of_order"):
        read_mot_report(path, out_of_order="drop")  # type: ignore[arg-type]


def test_no_warning_for_a_clean_file(tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_mot(_write(tmp_path, "1,1,0,0,1,1,1\n"))


def test_nothing_usable_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match=r"no usable MOTChallenge line.*line 1"):
        read_mot(_write(tmp_path, "garbage\n1,2,3\n"))
    with pytest.raises(ThermokitIOError, match="the file is empty"):
        read_mot(_write(tmp_path, ""))
    assert read_mot(_write(tmp_path, ""), allow_empty=True) == {}


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match="cannot read MOT file"):
        read_mot(tmp_path / "absent.txt")


def test_write_known_line_and_errors(tmp_path: Path) -> None:
    d = Detections([[10, 20, 40.5, 60]], confidence=[0.5], tracker_id=[4])
    path = tmp_path / "sub" / "out.txt"
    assert write_mot(path, {2: d, 1: Detections.empty()}) == 1
    assert path.read_text() == "2,4,10.000,20.000,30.500,40.000,0.500000,-1,-1,-1\n"
    with pytest.raises(InvalidInputError, match="integers >= 1"):
        write_mot(path, {0: d})
    with pytest.raises(InvalidInputError, match="must be Detections"):
        write_mot(path, {1: "boxes"})  # type: ignore[dict-item]


_box = st.tuples(st.floats(0, 4000), st.floats(0, 4000), st.floats(0.5, 500), st.floats(0.5, 500))


@settings(max_examples=40, deadline=None)
@given(
    st.dictionaries(
        st.integers(1, 500),
        st.lists(st.tuples(_box, st.floats(0, 1)), min_size=1, max_size=6),
        min_size=1,
        max_size=6,
    )
)
def test_round_trip(tmp_path_factory: pytest.TempPathFactory, content: dict) -> None:
    frames = {}
    for f, rows in content.items():
        xywh = np.array([b for b, _ in rows])
        xyxy = np.c_[xywh[:, :2], xywh[:, :2] + xywh[:, 2:]]
        frames[f] = Detections(
            xyxy, confidence=[c for _, c in rows], tracker_id=np.arange(len(rows))
        )
    path = tmp_path_factory.mktemp("mot") / "rt.txt"
    write_mot(path, frames)
    back = read_mot(path)
    assert sorted(back) == sorted(frames)
    for f, d in frames.items():
        np.testing.assert_allclose(back[f].xyxy, d.xyxy, atol=MOT_ROUND_TRIP_PX, rtol=0)
        np.testing.assert_allclose(back[f].confidence, d.confidence, atol=MOT_ROUND_TRIP_CONF)
        np.testing.assert_array_equal(back[f].tracker_id, d.tracker_id)


def test_real_mot15_files(shared_data: Path) -> None:
    frames, report = read_mot_report(shared_data / "mot15" / "TUD-Campus" / "det.txt")
    assert report.skipped == 0 and report.rows_used == 321
    assert min(frames) == 1 and max(frames) == 71
    scores = np.concatenate([d.confidence for d in frames.values()])
    assert scores.min() >= 0.5 and scores.max() <= 1.0
    gt = read_mot(shared_data / "mot15" / "TUD-Campus" / "gt.txt")
    assert sum(len(d) for d in gt.values()) == 359
    assert len({int(i) for d in gt.values() for i in d.tracker_id}) == 8
