"""The Detections currency: validation, indexing, empty, merge."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.detect import Detections


def _three() -> Detections:
    return Detections(
        np.array([[0, 0, 10, 20], [5, 5, 6, 8], [100, 50, 130, 120]]),
        confidence=np.array([0.9, 0.2, 0.6]),
        class_id=[0, 1, 0],
        tracker_id=[3, -1, 7],
        data={"temperature_max_c": np.array([33.0, 25.0, 31.5], np.float32)},
    )


def test_defaults_and_dtypes() -> None:
    d = Detections([[1, 2, 3, 4]])
    assert len(d) == 1
    assert d.xyxy.dtype == np.float32
    assert d.confidence.dtype == np.float32 and d.confidence[0] == 1.0
    assert d.class_id.dtype == np.int64 and d.class_id[0] == 0
    assert d.tracker_id.dtype == np.int64 and d.tracker_id[0] == -1
    assert d.data == {}


def test_xywh_known_values() -> None:
    d = _three()
    np.testing.assert_array_equal(d.xywh[2], [100, 50, 30, 70])


def test_boolean_mask_and_index_array() -> None:
    d = _three()
    sub = d[d.confidence > 0.5]
    assert len(sub) == 2
    np.testing.assert_array_equal(sub.tracker_id, [3, 7])
    np.testing.assert_array_equal(sub.data["temperature_max_c"], [33.0, 31.5])
    picked = d[np.array([2, 0])]
    np.testing.assert_array_equal(picked.class_id, [0, 0])
    np.testing.assert_array_equal(picked.xyxy[0], [100, 50, 130, 120])
    assert len(d[1]) == 1 and d[1].tracker_id[0] == -1
    assert len(d[[]]) == 0
    assert len(d[1:]) == 2


def test_empty_and_merge() -> None:
    e = Detections.empty({"temperature_max_c": ((), np.dtype(np.float32))})
    assert len(e) == 0 and e.xyxy.shape == (0, 4)
    assert e.data["temperature_max_c"].shape == (0,)
    m = Detections.merge([_three(), e, _three()])
    assert len(m) == 6
    np.testing.assert_array_equal(m.tracker_id, [3, -1, 7, 3, -1, 7])
    assert len(Detections.merge([])) == 0
    zero = Detections(np.zeros((0, 4)))
    assert len(zero[zero.confidence > 0]) == 0


def test_merge_rejects_different_keys() -> None:
    with pytest.raises(InvalidInputError, match="different data keys"):
        Detections.merge([_three(), Detections([[0, 0, 1, 1]])])


def test_with_tracker_id() -> None:
    d = _three().with_tracker_id(np.array([1, 2, 3]))
    np.testing.assert_array_equal(d.tracker_id, [1, 2, 3])
    with pytest.raises(InvalidInputError, match=r"tracker_id must have shape \(3,\)"):
        _three().with_tracker_id(np.array([1, 2]))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"xyxy": np.zeros((2, 3))}, r"xyxy must have shape \(N, 4\)"),
        ({"xyxy": [[0, 0, np.nan, 1]]}, "non-finite"),
        ({"xyxy": [[5, 0, 1, 1]]}, "x2 < x1"),
        ({"xyxy": [[0, 0, 1, 1]], "confidence": [0.5, 0.5]}, r"confidence must have shape \(1"),
        ({"xyxy": [[0, 0, 1, 1]], "tracker_id": [0.5]}, "integers"),
        ({"xyxy": [[0, 0, 1, 1]], "data": {"t": np.zeros(2)}}, r"data\['t'\]"),
        ({"xyxy": [[0, 0, 1, 1]], "data": [1]}, "dict of arrays"),
    ],
)
def test_validation_errors(kwargs: dict, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Detections(**kwargs)


def test_bad_indexing() -> None:
    d = _three()
    with pytest.raises(InvalidInputError, match=r"boolean mask must have shape \(3,\)"):
        d[np.array([True, False])]
    with pytest.raises(InvalidInputError, match="out of range"):
        d[np.array([5])]
    with pytest.raises(InvalidInputError, match="boolean mask, integer indices"):
        d[np.array([0.5])]
