"""The chain processes' frame sources: paced replays of a recording and of the simulator."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from thermokit import InvalidInputError, ThermokitIOError
from thermokit.io import Recording
from thermokit.node._runtime_sources import (
    Pacing,
    RecordingFrames,
    SimulatorFrames,
    UvcFrames,
    recording_start_s,
)
from thermokit.thermal import LinearRadiometry, ThermalFrame


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from thermokit.camera import PinholeCamera

    folder = tmp_path_factory.mktemp("src") / "R"
    rad = LinearRadiometry(gain_c_per_count=0.01, offset_c=-40.0)
    cam = PinholeCamera.from_hfov((32, 24), 50.0)
    with Recording.create(folder, {"thermal": cam}, radiometry=rad) as rec:
        for k in range(6):
            counts = np.full((24, 32), 6000 + 100 * k, np.uint16)
            rec.append(ThermalFrame(counts, rad, "thermal", k, 5.0 + 0.05 * k))
    return folder


def test_a_recording_is_replayed_at_its_own_pace_from_the_shared_start(recording: Path) -> None:
    t0 = recording_start_s(recording, ["thermal"])
    assert t0 == 5.0
    start = time.monotonic() + 0.1
    items = list(RecordingFrames(recording, "thermal", Pacing(t0, speed=1.0))(start))
    assert [f.frame_index for f, _ in items] == list(range(6))
    for f, captured in items:
        assert captured == pytest.approx(start + (f.timestamp_s - 5.0))  # its due time
        assert f.kind == "thermal" and f.image.dtype == np.float32
        assert float(f.image[0, 0]) == pytest.approx(-40.0 + 0.01 * (6000 + 100 * f.frame_index))
    assert time.monotonic() >= start + 0.25  # it waited for the last frame's due time
    fast = list(RecordingFrames(recording, "thermal", None)(0.0))  # unpaced: at once
    assert len(fast) == 6


def test_a_restarted_replay_delivers_the_missed_frames_at_once(recording: Path) -> None:
    start = time.monotonic() - 10.0  # the node started 10 s ago: everything is late
    t = time.monotonic()
    items = list(RecordingFrames(recording, "thermal", Pacing(5.0))(start))
    assert len(items) == 6 and time.monotonic() - t < 5.0
    assert all(captured < t for _, captured in items)  # capture times stay the due times


def test_source_errors_name_the_fix(recording: Path) -> None:
    from thermokit import InvalidInputError

    with pytest.raises(InvalidInputError, match=r"no camera 'hdr'.*fix sources\.cameras"):
        RecordingFrames(recording, "hdr")(0.0)
    with pytest.raises(ThermokitIOError, match="does not exist: plug the camera in"):
        next(UvcFrames("thermal", "/dev/video-missing")(0.0))


def test_the_simulator_is_paced_at_the_capture_times() -> None:
    start = time.monotonic()
    items = list(SimulatorFrames("blindspot", "cam0", 0, 0.2, Pacing(0.0))(start))
    assert len(items) >= 3
    for f, captured in items:
        assert f.camera_id == "cam0" and f.kind == "thermal" and f.image.ndim == 2
        assert captured >= start
    assert [f.frame_index for f, _ in items] == sorted(f.frame_index for f, _ in items)
    with pytest.raises(InvalidInputError, match=r"has no camera .thermal."):
        SimulatorFrames("blindspot", "thermal", 0, 0.2)(start)
