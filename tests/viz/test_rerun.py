"""RerunLogger: clear error without the extra; a small .rrd when rerun-sdk is installed."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from thermokit import ThermokitError, ThermokitIOError
from thermokit.apps.panotherm import default_zones
from thermokit.detect import Detections
from thermokit.viz import RerunLogger

HAVE_RERUN = importlib.util.find_spec("rerun") is not None


def test_missing_extra_gives_the_pip_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(ThermokitError, match=r'pip install "thermokit\[viz\]"'):
        RerunLogger(tmp_path / "run.rrd")


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match="does not exist"):
        RerunLogger(tmp_path / "nowhere" / "run.rrd")


@pytest.mark.skipif(not HAVE_RERUN, reason="rerun-sdk (optional extra 'viz') is not installed")
def test_writes_a_small_recording(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    dets = Detections(
        np.array([[10, 5, 30, 40], [350, 5, 370, 40]], np.float32),  # the second wraps (W = 360)
        tracker_id=np.array([1, 2]),
        data={"distance_m": np.array([4.0, 6.5])},
    )
    with RerunLogger(path) as rec:
        for k in range(3):
            rec.log(
                k,
                k / 27.0,
                panorama_rgb=np.zeros((60, 360, 3), np.uint8),
                detections=dets,
                tracks_xy_m=np.array([[4.0, 0.0], [-2.0, 6.0]]),
                ids=np.array([1, 2]),
                zones=default_zones(4.5, 1.8),
                occupied={"front"},
                radar_rgb=np.zeros((64, 64, 3), np.uint8),
            )
    data = path.read_bytes()
    assert data[:3] == b"RRF" and len(data) > 1000
    chunk = pytest.importorskip("rerun.chunk")
    if hasattr(chunk, "RrdReader"):  # rerun >= 0.30 can read a file back
        entities = {c.entity_path for c in chunk.RrdReader(path).stream()}
        assert {"/panorama", "/panorama/detections", "/radar", "/vehicle/tracks"} <= entities
        assert "/vehicle/zones" in entities
    with pytest.raises(ThermokitError, match="closed"):
        rec.log(3, 0.2)
