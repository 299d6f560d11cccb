"""Frame-set assembly: live (capture threads + poller) and offline (nearest timestamp)."""

from __future__ import annotations

import logging
import queue
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from thermokit import InvalidInputError, ThermokitError
from thermokit.io import Recording
from thermokit.sources import (
    DEFAULT_TOLERANCE_PERIODS,
    FrameSource,
    IterableSource,
    LiveSynchronizer,
    OfflineSynchronizer,
    SyncStats,
    recording_sources,
)
from thermokit.thermal import ThermalFrame

SYNC_LOGGER = "thermokit.sources._sync"


def frame(cam: str, index: int, t: float, nuc: bool = False) -> ThermalFrame:
    return ThermalFrame(np.zeros((4, 4), np.uint16), None, cam, index, t, nuc)


class FakeClock:
    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class QueueSource(FrameSource):
    """Frames pushed by the test; ``read`` blocks (bounded) like a camera; None = end."""

    def __init__(self, camera_id: str) -> None:
        self.camera_id = camera_id
        self.q: queue.Queue = queue.Queue()
        self.closed = False

    def push(self, index: int, t: float, nuc: bool = False) -> None:
        self.q.put(frame(self.camera_id, index, t, nuc))

    def read(self) -> ThermalFrame | None:
        while not self.closed:
            try:
                item = self.q.get(timeout=0.02)
            except queue.Empty:
                continue
            if isinstance(item, Exception):
                raise item
            return item
        return None

    def close(self) -> None:
        self.closed = True


def warnings_about(caplog: pytest.LogCaptureFixture, cam: str) -> list[str]:
    return [
        r.getMessage()
        for r in caplog.records
        if r.levelno == logging.WARNING and f"camera {cam} is stale" in r.getMessage()
    ]


# --- live, fake clock: exact counts ----------------------------------------------------------


def test_live_counts_with_a_fake_clock(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger=SYNC_LOGGER)
    clock = FakeClock()
    src = {"cam0": QueueSource("cam0"), "cam1": QueueSource("cam1")}
    with LiveSynchronizer(src, camera_rate_hz=10.0, stale_periods=3, clock=clock) as sync:
        src["cam0"].push(0, 0.000)
        src["cam1"].push(0, 0.004)
        assert sync.wait_for_frames(1)
        clock.t = 0.01
        first = sync.poll()
        assert first.index == 0 and first.timestamp_s == 0.01
        assert [f.frame_index for f in first.frames.values()] == [0, 0]
        assert first.skew_s == pytest.approx(0.004)

        clock.t = 0.02
        again = sync.poll()  # nothing new: both frames repeated
        assert [f.frame_index for f in again.frames.values()] == [0, 0]

        clock.t = 0.25
        src["cam0"].push(3, 0.10, nuc=True)  # frames 1 and 2 lost on the way
        src["cam0"].push(4, 0.14)
        src["cam0"].push(5, 0.18)  # 3 and 4 are overwritten before the next poll
        assert sync.wait_for_frames({"cam0": 4})
        clock.t = 0.26
        third = sync.poll(timestamp_s=123.0)
        assert third.timestamp_s == 123.0 and third.frames["cam0"].frame_index == 5
        assert third.frames["cam1"].frame_index == 0  # 0.26 s old: not yet stale

        clock.t = 0.5  # cam1 silent for 0.5 s > 3 periods (0.3 s): stale; cam0 0.25 s: fine
        for _ in range(3):
            stale = sync.poll()
            assert stale.missing() == ["cam1"]
        assert len(warnings_about(caplog, "cam1")) == 1

        src["cam1"].push(1, 0.5)
        assert sync.wait_for_frames({"cam1": 2})
        back = sync.poll()
        assert back.frames["cam1"].frame_index == 1 and back.frames["cam0"].frame_index == 5
        assert any("camera cam1 recovered" in r.getMessage() for r in caplog.records)
        clock.t = 1.0
        assert sync.poll().missing() == ["cam0", "cam1"]  # both silent for >= 0.5 s
        stats = sync.stats()
    assert isinstance(stats, SyncStats)
    assert stats.frame_sets == 8
    assert stats.received == {"cam0": 4, "cam1": 2}
    assert stats.dropped == {"cam0": 2, "cam1": 0}
    assert stats.superseded == {"cam0": 2, "cam1": 0}
    assert stats.nuc == {"cam0": 1, "cam1": 0}
    # cam0: frame 0 in sets 0-1, frame 5 in sets 2-6; cam1: frame 0 in sets 0-2, frame 1 in 6
    assert stats.repeated == {"cam0": 5, "cam1": 2}
    assert stats.missing == {"cam0": 1, "cam1": 4}
    assert stats.stale_events == {"cam0": 1, "cam1": 2}
    assert stats.stale == ("cam0", "cam1")
    assert stats.skew_max_s == pytest.approx(0.5 - 0.18)
    assert all(s.closed for s in src.values())


def test_never_delivering_camera_goes_stale_from_the_start() -> None:
    clock = FakeClock(5.0)
    src = {"a": QueueSource("a")}
    with LiveSynchronizer(src, camera_rate_hz=27.0, stale_periods=5, clock=clock) as sync:
        assert sync.poll().frames["a"] is None  # starting up: missing, not yet stale
        assert sync.stats().stale == ()
        clock.t = 6.0
        sync.poll()
        assert sync.stats().stale == ("a",)


def test_read_errors_are_skipped_and_counted(caplog: pytest.LogCaptureFixture) -> None:
    src = {"a": QueueSource("a")}
    sync = LiveSynchronizer(src, clock=FakeClock(), max_errors=3)
    with sync:
        src["a"].q.put(ThermokitError("bad frame"))
        src["a"].push(0, 0.0)
        assert sync.wait_for_frames(1)
        for _ in range(3):
            src["a"].q.put(ThermokitError("unplugged"))
        deadline = time.monotonic() + 2.0
        while not sync.all_ended and time.monotonic() < deadline:
            time.sleep(0.005)
        assert sync.all_ended  # gave up after 3 failures in a row
        assert sync.stats().errors == {"a": 4}
    assert any("giving up" in r.getMessage() for r in caplog.records)


def test_crashing_source_ends_only_its_camera(caplog: pytest.LogCaptureFixture) -> None:
    src = {"a": QueueSource("a"), "b": QueueSource("b")}
    with LiveSynchronizer(src, clock=FakeClock()) as sync:
        src["a"].q.put(RuntimeError("driver bug"))
        src["b"].push(0, 0.0)
        assert sync.wait_for_frames({"a": 1, "b": 1})  # 'a' ended, 'b' delivered
        assert not sync.all_ended
    assert any("capture thread crashed" in r.getMessage() for r in caplog.records)


def test_live_errors() -> None:
    with pytest.raises(InvalidInputError, match="non-empty dict"):
        LiveSynchronizer({})
    with pytest.raises(InvalidInputError, match="FrameSource"):
        LiveSynchronizer({"a": [frame("a", 0, 0.0)]})  # type: ignore[dict-item]
    with pytest.raises(InvalidInputError, match="unknown cameras"):
        LiveSynchronizer({"a": QueueSource("a")}, clock_offsets_s={"b": 1.0})
    sync = LiveSynchronizer({"a": QueueSource("a")})
    with pytest.raises(ThermokitError, match="start"):
        sync.poll()
    with sync, pytest.raises(ThermokitError, match="already started"):
        sync.start()


# --- live, real threads at 27 Hz --------------------------------------------------------------


class TimedSource(FrameSource):
    """A camera thread at ~27 Hz with jitter, a clock offset, planned drops and NUC frames."""

    def __init__(
        self, cam: str, n: int, rng: np.random.Generator, drops: set[int], nuc: set[int]
    ) -> None:
        self.camera_id = cam
        self.indices = [i for i in range(n) if i not in drops]
        self.nuc = nuc
        self.jitter_s = rng.uniform(-0.004, 0.004, n)
        self.offset_s = float(rng.uniform(0.0, 0.03))
        self.pos = 0
        self.start: float | None = None

    def read(self) -> ThermalFrame | None:
        if self.pos >= len(self.indices):
            return None
        i = self.indices[self.pos]
        self.pos += 1
        if self.start is None:
            self.start = time.monotonic() + self.offset_s
        due = self.start + i / 27.0 + self.jitter_s[i]
        time.sleep(max(0.0, due - time.monotonic()))
        return frame(self.camera_id, i, time.monotonic(), i in self.nuc)


def test_live_threads_at_27_hz(rng: np.random.Generator, caplog: pytest.LogCaptureFixture) -> None:
    sources = {
        "cam0": TimedSource("cam0", 30, rng, drops=set(), nuc={10, 11, 12, 13}),
        "cam1": TimedSource("cam1", 30, rng, drops={5, 6, 20}, nuc=set()),
        "cam2": TimedSource("cam2", 30, rng, drops={3}, nuc={4}),
        "cam3": TimedSource("cam3", 6, rng, drops=set(), nuc=set()),  # stops after 0.2 s
    }
    sync = LiveSynchronizer(sources, camera_rate_hz=27.0, stale_periods=4)
    with sync:
        sets = list(sync.run(27.0, duration_s=5.0))  # ends when every camera has ended
    stats = sync.stats()
    assert len(sets) == stats.frame_sets > 0
    assert [s.index for s in sets] == list(range(len(sets)))
    assert stats.received == {"cam0": 30, "cam1": 27, "cam2": 29, "cam3": 6}
    assert stats.dropped == {"cam0": 0, "cam1": 3, "cam2": 1, "cam3": 0}
    assert stats.nuc == {"cam0": 4, "cam1": 0, "cam2": 1, "cam3": 0}
    assert stats.stale_events["cam3"] == 1 and "cam3" in stats.stale
    assert len(warnings_about(caplog, "cam3")) == 1
    assert sets[-1].frames["cam3"] is None
    assert 0.0 <= stats.skew_mean_s <= stats.skew_max_s
    for cam in sources:
        assert stats.received[cam] + stats.repeated[cam] >= 1


def test_run_stops_at_max_sets() -> None:
    clock = FakeClock()
    sleeps: list[float] = []

    def sleep(dt: float) -> None:
        sleeps.append(dt)
        clock.t += dt

    src = {"a": QueueSource("a")}
    sync = LiveSynchronizer(src, clock=clock, sleep=sleep)
    with sync:
        sets = list(sync.run(10.0, max_sets=4))
    assert [s.timestamp_s for s in sets] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert sync.stats().frame_sets == 4


# --- offline ----------------------------------------------------------------------------------


def test_offline_known_matching() -> None:
    streams = {
        "cam0": [frame("cam0", i, 0.1 * i) for i in range(4)],
        "cam1": [frame("cam1", 0, 0.01), frame("cam1", 1, 0.12), frame("cam1", 3, 0.29)],
    }
    sync = OfflineSynchronizer(streams, rate_hz=10.0, tolerance_s=0.05)
    sets = list(sync)
    assert [s.timestamp_s for s in sets] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    picked = [[None if f is None else f.frame_index for f in s.frames.values()] for s in sets]
    assert picked == [[0, 0], [1, 1], [2, None], [3, 3]]
    assert [s.skew_s for s in sets] == pytest.approx([0.01, 0.02, 0.0, 0.01])
    stats = sync.stats()
    assert stats.frame_sets == 4
    assert stats.dropped == {"cam0": 0, "cam1": 1}
    assert stats.missing == {"cam0": 0, "cam1": 1}
    assert stats.superseded == {"cam0": 0, "cam1": 0}
    assert stats.skew_mean_s == pytest.approx(0.01)
    assert stats.skew_max_s == pytest.approx(0.02)


def test_offline_reference_camera_and_clock_offsets() -> None:
    streams = {
        "ref": [frame("ref", i, 0.037 * i) for i in range(5)],
        # a camera whose clock runs 1000 s ahead, sampling 5 ms later
        "late": [frame("late", i, 1000.0 + 0.037 * i + 0.005) for i in range(5)],
    }
    sync = OfflineSynchronizer(streams, reference="ref", clock_offsets_s={"late": 1000.0})
    sets = list(sync)
    assert [s.timestamp_s for s in sets] == pytest.approx([0.037 * i for i in range(5)])
    assert all(s.frames["late"].frame_index == s.index for s in sets)
    assert all(s.frames["late"].timestamp_s == pytest.approx(0.037 * s.index + 0.005) for s in sets)
    assert sync.stats().skew_max_s == pytest.approx(0.005)


def test_offline_slow_camera_is_repeated() -> None:
    streams = {
        "fast": [frame("fast", i, i / 30.0) for i in range(30)],
        "slow": [frame("slow", i, i / 15.0 + 0.001) for i in range(15)],
    }
    sync = OfflineSynchronizer(streams, rate_hz=30.0, tolerance_s=0.035)
    sets = list(sync)
    stats = sync.stats()
    # set j at j/30 s: the slow camera's nearest frame is 1 ms away for even j and
    # 1/30 - 1 ms (the previous one again) for odd j; a 31st set (t = 1 s) still holds the
    # fast camera's last frame (33 ms away) but nothing of the slow one (66 ms).
    assert len(sets) == 31
    assert [s.frames["slow"].frame_index for s in sets[:30]] == [j // 2 for j in range(30)]
    assert stats.received == {"fast": 30, "slow": 15}
    assert stats.repeated == {"fast": 1, "slow": 15}
    assert stats.missing == {"fast": 0, "slow": 1}
    assert stats.superseded == {"fast": 0, "slow": 0}


def test_offline_stale_camera_and_disorder(caplog: pytest.LogCaptureFixture) -> None:
    streams = {
        "a": [frame("a", i, 0.1 * i) for i in range(20)],
        "b": [frame("b", 0, 0.0), frame("b", 1, 0.1), frame("b", 2, 0.05), frame("b", 3, 0.3)],
    }
    sync = OfflineSynchronizer(streams, rate_hz=10.0, stale_periods=3)
    sets = list(sync)
    stats = sync.stats()
    assert len(sets) == 20
    assert stats.errors == {"a": 0, "b": 1}  # frame 2 goes back in time
    assert stats.stale_events == {"a": 0, "b": 1}
    assert len(warnings_about(caplog, "b")) == 1
    assert stats.missing["b"] == 20 - 3


def test_offline_sources_and_empty_streams() -> None:
    sync = OfflineSynchronizer({"a": IterableSource("a", [frame("a", 0, 1.0)]), "b": []})
    sets = list(sync)
    assert len(sets) == 1 and sets[0].missing() == ["b"]
    assert list(OfflineSynchronizer({"a": [], "b": []})) == []
    with pytest.raises(ThermokitError, match="iterated once"):
        list(sync)
    with pytest.raises(InvalidInputError, match="reference"):
        OfflineSynchronizer({"a": []}, reference="z")


def test_offline_on_a_recording_agrees_with_recording_frame_sets(tmp_path: Path) -> None:
    with Recording.create(tmp_path / "rec", ["cam0", "cam1", "cam2"]) as rec:
        for i in range(12):
            for k, cam in enumerate(("cam0", "cam1", "cam2")):
                if (cam, i) in {("cam1", 4), ("cam2", 9)}:
                    continue  # dropped
                rec.append(frame(cam, i, 3.0 + i / 27.0 + 0.004 * k, nuc=(cam, i) == ("cam2", 2)))
    sync = OfflineSynchronizer(recording_sources(tmp_path / "rec"), reference="cam0")
    ours = [{c: None if f is None else f.frame_index for c, f in s.frames.items()} for s in sync]
    theirs = [
        {c: None if f is None else f.frame_index for c, f in s.frames.items()}
        for s in Recording.open(tmp_path / "rec").frame_sets(tolerance_s=0.5 / 27.0)
    ]
    assert ours == theirs and len(ours) == 12
    stats = sync.stats()
    assert stats.dropped == {"cam0": 0, "cam1": 1, "cam2": 1}
    assert stats.missing == {"cam0": 0, "cam1": 1, "cam2": 1}
    assert stats.nuc == {"cam0": 0, "cam1": 0, "cam2": 1}
    assert stats.skew_max_s == pytest.approx(0.008)


def test_summary_table_lists_every_camera() -> None:
    stats = SyncStats(
        camera_ids=("cam0", "cam1"),
        frame_sets=12,
        received={"cam0": 12, "cam1": 9},
        dropped={"cam0": 0, "cam1": 3},
        repeated={"cam0": 1, "cam1": 2},
        superseded={"cam0": 0, "cam1": 0},
        nuc={"cam0": 4, "cam1": 0},
        missing={"cam0": 0, "cam1": 2},
        stale_events={"cam0": 0, "cam1": 1},
        stale=("cam1",),
        errors={"cam0": 0, "cam1": 0},
        skew_mean_s=0.0123,
        skew_max_s=0.0456,
    )
    console = Console(record=True, width=140)
    console.print(stats.summary_table())
    text = console.export_text()
    rows = [line.split() for line in text.splitlines() if "cam" in line]
    cells = [[c for c in row if c not in "│┃|"] for row in rows]
    assert ["cam0", "12", "0", "1", "0", "4", "0", "0", "0", "ok"] in cells
    assert ["cam1", "9", "3", "2", "0", "0", "2", "1", "0", "stale"] in cells
    assert "12 frame sets" in text and "12.3 ms" in text and "45.6 ms" in text


def test_threads_do_not_leak() -> None:
    before = threading.active_count()
    src = {"a": QueueSource("a"), "b": QueueSource("b")}
    with LiveSynchronizer(src, clock=FakeClock()):
        pass
    assert threading.active_count() == before


def test_offline_default_tolerance_keeps_a_camera_at_the_phase_boundary() -> None:
    """A camera half a period off the grid, with ±4 % jitter: the 0.6-period default never drops it.

    Half a period would drop it in every other set (both neighbouring frames just outside).
    """
    period = 0.1
    jitter = 0.04 * period
    streams = {
        "grid": [frame("grid", i, i * period) for i in range(20)],
        "half": [
            frame("half", i, (i + 0.5) * period + (jitter if i % 2 else -jitter)) for i in range(20)
        ],
    }
    sync = OfflineSynchronizer(streams, rate_hz=1 / period)
    assert sync.tolerance_s == pytest.approx(DEFAULT_TOLERANCE_PERIODS * period)
    assert DEFAULT_TOLERANCE_PERIODS == 0.6
    sets = list(sync)
    assert len(sets) >= 20 and all(s.frames["half"] is not None for s in sets)
    half = OfflineSynchronizer(
        {k: list(v) for k, v in streams.items()}, rate_hz=1 / period, tolerance_s=0.5 * period
    )
    assert sum(s.frames["half"] is None for s in half) >= 9  # what the old default did
