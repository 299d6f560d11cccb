"""Replayed and generated streams: iterables, recording folders and the live simulator.

All of them deliver frames of one camera each (:class:`~thermokit.sources.FrameSource`)
either as fast as possible or paced in real time by a shared :class:`ReplayClock`.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from thermokit._check import check_camera_id, check_positive
from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.io import Recording
from thermokit.sim import SCENARIOS, Scenario, SimFrame, build_scenario
from thermokit.sim import frames as simulated_frames
from thermokit.sources._sources import Clock, FrameSource
from thermokit.thermal import ThermalFrame


class ReplayClock:
    """Shared pacing of several replayed streams.

    Recorded time ``t`` is played at wall-clock ``start + (t − t0) / speed``, with ``t0`` the
    first timestamp any stream asks for.

    Parameters
    ----------
    speed : float
        Playback speed (> 0; 2.0 = twice as fast as recorded).
    clock, sleep : callables
        Wall clock in seconds and the sleep function (injectable for tests).
    """

    def __init__(
        self, speed: float = 1.0, *, clock: Clock = time.monotonic, sleep: Callable = time.sleep
    ) -> None:
        self.speed = check_positive(speed, "speed")
        self._clock, self._sleep = clock, sleep
        self._lock = threading.Lock()
        self._origin: tuple[float, float] | None = None  # (recorded t0, wall start)

    def wait_until(self, timestamp_s: float) -> None:
        """Sleep until the recorded ``timestamp_s`` is due (returns at once if it is late)."""
        with self._lock:
            if self._origin is None:
                self._origin = (timestamp_s, self._clock())
            t0, start = self._origin
        delay = start + (timestamp_s - t0) / self.speed - self._clock()
        if delay > 0:
            self._sleep(delay)


class IterableSource(FrameSource):
    """Frames of one camera from any iterable (a list, a generator, a recording's stream).

    Parameters
    ----------
    camera_id : str
    frames : iterable of ThermalFrame
        Every frame must carry ``camera_id``.
    replay : ReplayClock, optional
        Pace ``read()`` at the frames' recorded timestamps (``live`` becomes True); None =
        as fast as possible.
    """

    def __init__(
        self,
        camera_id: str,
        frames: Iterable[ThermalFrame],
        *,
        replay: ReplayClock | None = None,
    ) -> None:
        self.camera_id = check_camera_id(camera_id)
        self._frames: Iterator[ThermalFrame] | None = iter(frames)
        self._replay = replay
        self.live = replay is not None
        self._lock = threading.Lock()

    def read(self) -> ThermalFrame | None:
        with self._lock:
            frame = None if self._frames is None else next(self._frames, None)
        if frame is None:
            self.close()
            return None
        if not isinstance(frame, ThermalFrame) or frame.camera_id != self.camera_id:
            got = frame.camera_id if isinstance(frame, ThermalFrame) else type(frame).__name__
            raise InvalidInputError(
                f"source {self.camera_id!r} got a frame of {got!r}: give each source only its "
                "own camera's frames"
            )
        if self._replay is not None:
            self._replay.wait_until(frame.timestamp_s)
        return frame

    def close(self) -> None:
        with self._lock:
            close = getattr(self._frames, "close", None)
            if callable(close):
                close()
            self._frames = None


def _open_recording(folder: str | Path) -> Recording:
    folder = Path(folder)
    if not folder.is_dir():
        raise ThermokitIOError(f"recording folder {folder} does not exist: check the path")
    return Recording.open(folder)


class RecordingSource(IterableSource):
    """Replay one camera of a recording folder (:class:`thermokit.io.Recording`).

    Frames whose PNG cannot be read are skipped by the recording and listed in
    ``source.recording.skipped``.

    Parameters
    ----------
    folder : str or Path
        A recording folder (``docs/recording-format.md``).
    camera_id : str
        Which camera to replay; must be in the recording.
    realtime : bool
        Pace frames at their recorded timestamps (``speed``× faster); False = as fast as
        possible. Use :func:`recording_sources` to replay several cameras on one clock.
    speed : float
        Playback speed when ``realtime``.
    replay : ReplayClock, optional
        Share a clock with other sources (overrides ``realtime`` / ``speed``).
    """

    def __init__(
        self,
        folder: str | Path,
        camera_id: str,
        *,
        realtime: bool = False,
        speed: float = 1.0,
        replay: ReplayClock | None = None,
    ) -> None:
        camera_id = check_camera_id(camera_id)
        recording = _open_recording(folder)
        if camera_id not in recording.camera_ids:
            raise InvalidInputError(
                f"recording {folder} has no camera {camera_id!r}; it has {recording.camera_ids}"
            )
        if replay is None and realtime:
            replay = ReplayClock(speed)
        self.recording = recording
        super().__init__(camera_id, recording.frames(camera_id), replay=replay)


def recording_sources(
    folder: str | Path,
    *,
    cameras: Iterable[str] | None = None,
    realtime: bool = False,
    speed: float = 1.0,
) -> dict[str, RecordingSource]:
    """One :class:`RecordingSource` per camera of a recording, sharing one replay clock.

    Returns
    -------
    dict[str, RecordingSource]
        Keyed by camera id, in the recording's camera order (or the order of ``cameras``).
    """
    recording = _open_recording(folder)
    ids = recording.camera_ids if cameras is None else list(cameras)
    replay = ReplayClock(speed) if realtime else None
    return {cam: RecordingSource(folder, cam, replay=replay) for cam in ids}


class _SimStream:
    """One scenario's frames (rendered in capture order) handed out per camera."""

    def __init__(self, scenario: Scenario) -> None:
        self._frames: Iterator[SimFrame] | None = simulated_frames(scenario)
        self._queues: dict[str, deque[SimFrame]] = {c: deque() for c in scenario.rig.names}
        self._lock = threading.Lock()

    def next_for(self, camera_id: str) -> SimFrame | None:
        with self._lock:  # rendering happens here, for whichever camera needs a frame
            queue = self._queues[camera_id]
            while not queue:
                item = None if self._frames is None else next(self._frames, None)
                if item is None:
                    self._frames = None
                    return None
                self._queues[item.camera_id].append(item)
            return queue.popleft()


class SimulatorSource(FrameSource):
    """One camera of a simulated PanoTherm rig, rendered on demand (:mod:`thermokit.sim`).

    Frames come exactly as the simulated sensor delivers them: 16-bit counts with the
    sensor's radiometry, its own ``frame_index`` (dropped frames leave gaps), ``nuc`` flags
    and its own clock (``timestamp_s`` includes the camera's clock offset). Build the sources
    of a whole rig with :func:`simulator_sources`.
    """

    def __init__(
        self, stream: _SimStream, camera_id: str, replay: ReplayClock | None = None
    ) -> None:
        self.camera_id = check_camera_id(camera_id)
        self._stream: _SimStream | None = stream
        self._replay = replay
        self.live = replay is not None

    def read(self) -> ThermalFrame | None:
        stream = self._stream
        item = None if stream is None else stream.next_for(self.camera_id)
        if item is None:
            return None
        if self._replay is not None:
            self._replay.wait_until(item.timing.capture_s)  # true capture time, not the clock
        return item.output.frame

    def close(self) -> None:
        self._stream = None


#: The scenario names :func:`simulator_scenario` and :func:`simulator_sources` accept
#: (``thermokit.sim.SCENARIOS``).
SIMULATOR_SCENARIOS: tuple[str, ...] = SCENARIOS


def simulator_scenario(
    name: str = "blindspot", *, seed: int = 0, duration_s: float | None = None
) -> Scenario:
    """The named simulated scenario that :func:`simulator_sources` renders.

    Build it first when the rig, the true ``vehicle_from_rig`` or the duration are needed
    before the frames (then pass it to :func:`simulator_sources`).

    Parameters
    ----------
    name : one of :data:`SIMULATOR_SCENARIOS`
    seed : int
        Everything random derives from it (same seed → identical frames).
    duration_s : float, optional
        Length of the scenario, seconds (default: the simulator's).

    Raises
    ------
    InvalidInputError
        Unknown scenario name or impossible values.
    """
    return build_scenario(name, seed=seed, duration_s=duration_s)


def simulator_sources(
    scenario: str | Scenario = "blindspot",
    *,
    seed: int = 0,
    duration_s: float | None = None,
    realtime: bool = False,
    speed: float = 1.0,
) -> dict[str, SimulatorSource]:
    """The sources of a simulated rig, one per camera, sharing one renderer stream.

    Parameters
    ----------
    scenario : str or Scenario
        A name of :data:`SIMULATOR_SCENARIOS` (built with ``seed`` and ``duration_s`` by
        :func:`simulator_scenario`) or a ready :class:`thermokit.sim.Scenario`.
    realtime, speed : pace the frames at their capture times (when rendering keeps up).

    Returns
    -------
    dict[str, SimulatorSource]
        Keyed by camera id in the rig's order.
    """
    if isinstance(scenario, str):
        scenario = simulator_scenario(scenario, seed=seed, duration_s=duration_s)
    stream = _SimStream(scenario)
    replay = ReplayClock(speed) if realtime else None
    return {cam: SimulatorSource(stream, cam, replay) for cam in scenario.rig.names}
