"""Frame sources of a chain process: one camera's frames as ``ImageFrame`` s, with capture times.

Each camera chain process opens its own source (a UVC device, one camera of a recording
replayed at its own pace, or one camera of the live simulator). A source here is a
picklable *factory* (it crosses the process boundary of the ``spawn`` context) that, called
in the chain process, returns an iterator of ``(ImageFrame, capture_monotonic_s)``: the
time the frame was captured on the node's monotonic clock (a live source: when it arrived;
a paced replay: when it was due — so replay latency includes reading the file).

Paced replays of several processes share one origin: the supervisor fixes the monotonic
start once every chain is ready (``Start``), and the recording's first timestamp before it
starts the chains, so a restarted chain resumes at the recording's "now" (the frames it
missed come at once and are dropped, counted, by the chain's bounded queue).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.io import ImageFrame
from thermokit.thermal import ThermalFrame

FrameStream = Iterator[tuple[ImageFrame, float]]


@dataclass(frozen=True)
class Pacing:
    """Real-time pacing of a replay: recorded ``t`` is due at ``start + (t - t0_s) / speed``.

    ``start`` is a time of the node's ``time.monotonic()`` (shared by its processes), given
    when the stream starts (the supervisor's ``Start``, once every chain is ready).
    """

    t0_s: float
    speed: float = 1.0

    def due(self, t: float, start: float) -> float:
        """Monotonic time at which the frame of recorded time ``t`` is due, seconds."""
        return start + (t - self.t0_s) / self.speed


def paced(
    frames: Iterable[ImageFrame], pacing: Pacing | None, start: float, *, key: Any = None
) -> FrameStream:
    """Yield ``(frame, capture time)``: paced at the frames' timestamps, or as they come.

    A paced frame is yielded at its due time (at once when late) with the due time as its
    capture time; ``key`` gives the recorded time of a frame (default its ``timestamp_s``).
    """
    for frame in frames:
        if pacing is None:
            yield frame, time.monotonic()
            continue
        due = pacing.due(frame.timestamp_s if key is None else key(frame), start)
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        yield frame, due


def image_from_thermal(frame: ThermalFrame) -> ImageFrame:
    """A :class:`~thermokit.thermal.ThermalFrame` as the ``ImageFrame`` a chain takes (°C)."""
    return ImageFrame(
        frame.camera_id, frame.frame_index, frame.timestamp_s, frame.nuc,
        np.asarray(frame.celsius(), np.float32), "thermal",
    )  # fmt: skip


@dataclass(frozen=True)
class RecordingFrames:
    """One camera of a recording folder, replayed at its own pace (``pacing``) or at once."""

    folder: Path
    camera_id: str
    pacing: Pacing | None = None

    def __call__(self, start_monotonic_s: float) -> FrameStream:
        from thermokit.io import Recording

        rec = Recording.open(self.folder)
        if self.camera_id not in rec.camera_ids:
            raise InvalidInputError(
                f"recording {self.folder} has no camera {self.camera_id!r} (it has "
                f"{', '.join(rec.camera_ids)}): fix sources.cameras"
            )
        return paced(rec.images(self.camera_id), self.pacing, start_monotonic_s)


def recording_start_s(folder: Path, cameras: Iterable[str]) -> float:
    """The earliest timestamp of ``cameras`` in a recording (the replay's ``t0_s``)."""
    from thermokit.io import Recording

    rec = Recording.open(folder)
    starts = [float(rec.index(c)[1].min()) for c in cameras if len(rec.index(c)[1])]
    if not starts:
        raise InvalidInputError(f"recording {folder} has no frames of {list(cameras)}")
    return min(starts)


@dataclass(frozen=True)
class SimulatorFrames:
    """One camera of a live-rendered ``thermokit.sim`` scenario.

    Every chain process renders the scenario and keeps its own camera's frames (the
    simulator renders a rig in capture order; rendering is the simulator's cost, not the
    node's).
    """

    scenario: str
    camera_id: str
    seed: int = 0
    duration_s: float | None = None
    pacing: Pacing | None = None

    def __call__(self, start_monotonic_s: float) -> FrameStream:
        from thermokit.sim import build_scenario
        from thermokit.sim import frames as sim_frames

        scenario = build_scenario(self.scenario, seed=self.seed, duration_s=self.duration_s)
        if self.camera_id not in scenario.rig.names:
            raise InvalidInputError(
                f"simulator scenario {self.scenario!r} has no camera {self.camera_id!r} (it "
                f"has {', '.join(scenario.rig.names)}): fix sources.cameras"
            )

        def gen() -> FrameStream:
            for item in sim_frames(scenario):
                if item.camera_id != self.camera_id:
                    continue
                frame = image_from_thermal(item.output.frame)
                if self.pacing is None:
                    yield frame, time.monotonic()
                    continue
                due = self.pacing.due(item.timing.capture_s, start_monotonic_s)
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                yield frame, due

        return gen()


@dataclass(frozen=True)
class UvcFrames:
    """A UVC thermal camera (``thermokit.sources.UvcSource``); capture time = arrival."""

    camera_id: str
    device: int | str
    options: tuple[tuple[str, Any], ...] = ()

    def __call__(self, start_monotonic_s: float) -> FrameStream:
        from thermokit.sources import UvcSource

        opts = dict(self.options)
        if "resolution_wh" in opts:
            opts["resolution_wh"] = tuple(opts["resolution_wh"])
        source = UvcSource(self.camera_id, self.device, **opts)

        def gen() -> FrameStream:
            try:
                while (frame := source.read()) is not None:
                    yield image_from_thermal(frame), time.monotonic()
            finally:
                source.close()

        return gen()
