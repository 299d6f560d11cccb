"""Reacquirer: a new track gets the id of the person the tracker just lost; coasting."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.detect import Detections
from thermokit.thermal import FrameInfo
from thermokit.track import Reacquirer


def _at(index: int, blind: np.ndarray | None) -> FrameInfo:
    """Frame set ``index`` of a 27 Hz stream with these blind columns."""
    return FrameInfo(index, index / 27.0, blind)


def _det(ids: list[int], boxes: list[list[float]], xy: list[list[float]] | None = None):
    data = {} if xy is None else {"ground_xy_m": np.array(xy, float).reshape(-1, 2)}
    return Detections(np.array(boxes, np.float32).reshape(-1, 4), None, None, ids, data)


def test_reacquirer_bridges_a_track_lost_in_a_blind_sector_only() -> None:
    width = 400
    blind = np.zeros(width, bool)
    re = Reacquirer(width, 27.0, blind_only=True)
    box = [100.0, 50.0, 110.0, 90.0]
    for f in range(5):
        assert re.update(_det([7], [box]), _at(f, blind)).tracker_id.tolist() == [7]
    blind[95:130] = True  # the camera freezes: the track vanishes there
    for f in range(5, 15):
        assert len(re.update(_det([], []), _at(f, blind))) == 0
    assert re.coasting()[0].tolist() == [7]
    blind[:] = False
    moved = [112.0, 50.0, 122.0, 90.0]  # re-found 12 px further under a new raw id
    assert re.update(_det([9], [moved]), _at(15, blind)).tracker_id.tolist() == [7]
    assert re.update(_det([9], [moved]), _at(16, blind)).tracker_id.tolist() == [7]
    far = [300.0, 50.0, 310.0, 90.0]  # a new person elsewhere keeps its own id
    assert re.update(_det([9, 11], [moved, far]), _at(17, blind)).tracker_id.tolist() == [7, 11]
    # lost where the camera could see, re-found 5 frame sets later: left to the tracker
    for f in range(18, 30):
        re.update(_det([11], [far]), _at(f, blind))
    for f in range(30, 35):
        re.update(_det([], []), _at(f, blind))
    again = _det([12], [[301.0, 50.0, 311.0, 90.0]])
    assert re.update(again, _at(35, blind)).tracker_id.tolist() == [12]
    # …but a track replaced by another in the same frame set keeps its id (a duplicate)
    re.update(_det([12], [[301.0, 50.0, 311.0, 90.0]]), _at(36, blind))
    assert re.update(
        _det([13], [[302.0, 50.0, 312.0, 90.0]]), _at(37, blind)
    ).tracker_id.tolist() == [12]


def test_reacquirer_bridges_a_track_lost_anywhere_by_default() -> None:
    # a person hidden behind another (or merged with a passing cyclist) comes back as a new
    # ByteTrack track where the camera could see all along
    width = 400
    blind = np.zeros(width, bool)
    re = Reacquirer(width, 27.0)
    box = [300.0, 50.0, 310.0, 90.0]
    for f in range(10):
        re.update(_det([11], [box]), _at(f, blind))
    for f in range(10, 20):
        re.update(_det([], []), _at(f, blind))
    assert re.coasting()[0].tolist() == []  # not blind: no held position for the zones
    back = _det([12], [[304.0, 50.0, 314.0, 90.0]])
    assert re.update(back, _at(20, blind)).tracker_id.tolist() == [11]
    # beyond max_gap_s it is a new person
    for f in range(21, 70):
        re.update(_det([], []), _at(f, blind))
    assert re.update(_det([13], [box]), _at(70, blind)).tracker_id.tolist() == [13]


def test_reacquirer_prefers_the_track_lost_just_now_nearby() -> None:
    # track 1 vanished 30 frame sets ago 4 px away (its reach now covers everything near),
    # track 2 vanished 3 frame sets ago 8 px away: the new track is track 2 (likelier)
    width = 400
    blind = np.zeros(width, bool)
    re = Reacquirer(width, 27.0)
    re.update(_det([1, 2], [[100.0, 50.0, 105.0, 70.0], [112.0, 50.0, 117.0, 70.0]]), _at(0, blind))
    re.update(_det([2], [[112.0, 50.0, 117.0, 70.0]]), _at(1, blind))
    for f in range(2, 28):
        re.update(_det([2], [[112.0, 50.0, 117.0, 70.0]]), _at(f, blind))
    for f in range(28, 31):
        re.update(_det([], []), _at(f, blind))
    new = _det([3], [[104.0, 50.0, 109.0, 70.0]])
    assert re.update(new, _at(31, blind)).tracker_id.tolist() == [2]


def test_reacquirer_coasts_only_while_the_prediction_is_blind() -> None:
    width = 400
    blind = np.zeros(width, bool)
    re = Reacquirer(width, 27.0, max_coast_s=0.5)
    box = [100.0, 50.0, 110.0, 90.0]
    for f in range(5):
        re.update(_det([7, 8], [box, [300.0, 50.0, 310.0, 90.0]]), _at(f, blind))
    blind[90:130] = True  # NUC freeze: both vanish, only track 7 in the blind sector
    re.update(_det([], []), _at(5, blind))
    predicted = np.array([[302.0, 50.0, 312.0, 90.0], [104.0, 50.0, 114.0, 90.0]])
    none = np.array([], int)
    ids, index = re.coast(np.array([8, 7]), predicted, _at(5, blind), none)
    assert ids.tolist() == [7] and index.tolist() == [1]
    # an id already shown in this frame set is not repeated
    assert len(re.coast(np.array([7]), predicted[1:], _at(5, blind), np.array([7]))[0]) == 0
    # a prediction that leaves the blind sector is not shown (the detector sees there)
    outside = np.array([[140.0, 50.0, 150.0, 90.0]])
    assert len(re.coast(np.array([7]), outside, _at(6, blind), none)[0]) == 0
    # at most max_coast_s after it vanished (0.5 s = 14 frame sets)
    assert len(re.coast(np.array([7]), predicted[1:], _at(4 + 14, blind), none)[0]) == 1
    assert len(re.coast(np.array([7]), predicted[1:], _at(4 + 15, blind), none)[0]) == 0
    # a prediction across the seam (centre at column 2 = 402)
    blind[:] = False
    blind[390:] = blind[:10] = True
    re2 = Reacquirer(width, 27.0)
    re2.update(_det([4], [[395.0, 50.0, 405.0, 90.0]]), _at(0, np.zeros(width, bool)))
    re2.update(_det([], []), _at(1, blind))
    assert re2.coast(np.array([4]), np.array([[397.0, 50, 407.0, 90]]), _at(1, blind), none)[0] == [
        4
    ]


def test_reacquirer_needs_a_frame_info_and_no_blind_columns_means_none_blind() -> None:
    width = 400
    re = Reacquirer(width, 27.0)
    with pytest.raises(InvalidInputError, match=r"Reacquirer.update\(\) needs .*FrameInfo"):
        re.update(_det([1], [[100.0, 50.0, 110.0, 90.0]]))
    with pytest.raises(InvalidInputError, match=r"blind_columns must have shape \(400,\)"):
        re.update(_det([1], [[100.0, 50.0, 110.0, 90.0]]), _at(0, np.zeros(399, bool)))
    with pytest.raises(InvalidInputError, match=r"Reacquirer.coast\(\) needs"):
        re.coast(np.array([1]), np.zeros((1, 4)), None, np.array([], int))  # type: ignore[arg-type]
    # None and all-False blind columns are the same thing, frame by frame
    box = [100.0, 50.0, 110.0, 90.0]
    seq = [([7], [box])] * 5 + [([], [])] * 5 + [([9], [[104.0, 50.0, 114.0, 90.0]])]
    a, b = Reacquirer(width, 27.0), Reacquirer(width, 27.0)
    for f, (ids, boxes) in enumerate(seq):
        out_a = a.update(_det(ids, boxes), _at(f, None)).tracker_id.tolist()
        out_b = b.update(_det(ids, boxes), _at(f, np.zeros(width, bool))).tracker_id.tolist()
        assert out_a == out_b
    assert out_a == [7]  # bridged (lost anywhere by default)
    assert (
        a.coasting()[0].tolist() == []
        and len(a.coast(np.array([7]), np.zeros((1, 4)), _at(11, None), np.array([], int))[0]) == 0
    )
