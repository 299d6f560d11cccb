"""Scoring a run against ground truth (:class:`RunEvaluation`): seam passages, id switches."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit.apps.panotherm.demo import RunEvaluation
from thermokit.detect import Detections


def _walk_through_seam(switch_at: int | None, width: int = 100) -> tuple[int, int, float]:
    """Ground truth and predictions of one person crossing column 0.

    The predicted id changes at frame ``switch_at`` (None: never). Returns seam (crossings,
    switches) and IDF1.
    """
    ev = RunEvaluation(width)
    for f in range(1, 41):
        centre = (30.0 - 1.5 * f) % width
        box = np.array([[centre - 3, 40.0, centre + 3, 70.0]], np.float32)
        box[:, [0, 2]] -= np.floor((box[:, 0] + 0.5) / width) * width  # x1 in [-0.5, W)
        truth = {"ground_xy_m": np.array([[5.0, 0.0]]), "distance_m": np.array([5.0])}
        gt = Detections(box, np.ones(1, np.float32), None, [5], truth)
        tid = 1 if switch_at is None or f < switch_at else 2
        ev.add(f, gt, Detections(box.copy(), None, None, [tid]))
    crossings, switched = ev.seam_crossings()
    return crossings, switched, float(ev.summary(40)["IDF1"])


def test_seam_passages_and_their_id_switches_are_counted() -> None:
    assert _walk_through_seam(None) == (1, 0, pytest.approx(100.0))
    crossings, switched, idf1 = _walk_through_seam(switch_at=21)  # the box straddles then
    assert (crossings, switched) == (1, 1) and idf1 < 80.0
    assert _walk_through_seam(switch_at=3)[:2] == (1, 0)  # a switch far from the seam
