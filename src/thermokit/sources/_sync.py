"""Frame-set assembly from free-running cameras, as in PanoTherm.

Live (:class:`LiveSynchronizer`): one capture thread per camera puts each new frame into
that camera's latest-frame slot (a lock per slot, held only to swap a reference: the capture
thread never waits for the consumer); a poller takes the latest frame of every slot at a fixed
rate (:meth:`LiveSynchronizer.run`) or on demand (:meth:`LiveSynchronizer.poll`) and emits a
:class:`~thermokit.thermal.FrameSet`. A camera that delivered nothing for more than
``stale_periods`` frame periods is *stale*: its slot is None and one warning is logged.

Offline (:class:`OfflineSynchronizer`): deterministic nearest-timestamp matching of timestamped
streams (recordings) on a fixed-rate grid or on a reference camera's timestamps.

Both keep the same :class:`SyncStats`.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.sources._sources import FrameSource
from thermokit.sources._sync_stats import SetStats, SyncStats
from thermokit.thermal import FrameSet, ThermalFrame

log = logging.getLogger(__name__)

#: Default offline matching window, in grid periods: the measured choice (issue #7). With
#: exactly half a period, a camera whose phase sits half a period from the grid is dropped
#: whenever timestamp jitter puts both of its frames around a set time just outside.
DEFAULT_TOLERANCE_PERIODS = 0.6

Clock = Callable[[], float]


def _restamp(frame: ThermalFrame, offset_s: float) -> ThermalFrame:
    """The frame on the common clock: ``timestamp_s − offset_s``."""
    if offset_s == 0.0:
        return frame
    return dataclasses.replace(frame, timestamp_s=frame.timestamp_s - offset_s)


def _check_sources(sources: Mapping[str, object]) -> tuple[str, ...]:
    if not isinstance(sources, Mapping) or not sources:
        raise InvalidInputError("sources must be a non-empty dict {camera_id: source}")
    return tuple(sources)


def _check_offsets(offsets: Mapping[str, float] | None, ids: tuple[str, ...]) -> dict[str, float]:
    offsets = dict(offsets or {})
    unknown = sorted(set(offsets) - set(ids))
    if unknown:
        raise InvalidInputError(f"clock_offsets_s names unknown cameras {unknown}; cameras: {ids}")
    return {cam: float(offsets.get(cam, 0.0)) for cam in ids}


class _Slot:
    """The latest frame of one camera; written by its capture thread, read by the poller."""

    def __init__(self, start_s: float) -> None:
        self.lock = threading.Lock()
        self.arrived = threading.Condition(self.lock)
        self.frame: ThermalFrame | None = None
        self.arrival_s = start_s  # "never delivered" counts from the start
        self.fresh = False
        self.ended = False
        self.received = self.dropped = self.superseded = self.nuc = self.errors = 0
        self.last_index: int | None = None

    def put(self, frame: ThermalFrame, now_s: float) -> None:
        with self.lock:
            if self.last_index is not None and frame.frame_index > self.last_index + 1:
                self.dropped += frame.frame_index - self.last_index - 1
            if self.fresh:
                self.superseded += 1
            self.frame, self.arrival_s, self.fresh = frame, now_s, True
            self.last_index = frame.frame_index
            self.received += 1
            self.nuc += frame.nuc
            self.arrived.notify_all()

    def take(self) -> tuple[ThermalFrame | None, float]:
        with self.lock:
            self.fresh = False
            return self.frame, self.arrival_s


class LiveSynchronizer:
    """Assemble frame sets from live sources, one capture thread per camera.

    Parameters
    ----------
    sources : dict[str, FrameSource]
        Keyed by camera id; the synchroniser owns them and closes them in :meth:`stop`.
    camera_rate_hz : float
        Nominal frame rate of the cameras (~27 Hz), for the stale rule.
    stale_periods : float
        A camera with no new frame for more than ``stale_periods / camera_rate_hz`` seconds
        is stale (slot None, one warning) until its next frame.
    clock_offsets_s : dict[str, float], optional
        Per-camera clock offsets, seconds: frames are re-stamped ``timestamp_s − offset`` so
        the skew is measured on a common clock (live sources normally need none).
    max_errors : int
        Consecutive failed reads after which a camera's capture thread gives up.
    clock : callable
        Seconds, monotonic (arrival times, staleness, set timestamps); injectable for tests.
    sleep : callable
        Used by :meth:`run` between polls.
    """

    def __init__(
        self,
        sources: Mapping[str, FrameSource],
        *,
        camera_rate_hz: float = 27.0,
        stale_periods: float = 5.0,
        clock_offsets_s: Mapping[str, float] | None = None,
        max_errors: int = 10,
        clock: Clock = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.camera_ids = _check_sources(sources)
        for cam, src in sources.items():
            if not isinstance(src, FrameSource):
                raise InvalidInputError(f"sources[{cam!r}] must be a FrameSource, got {src!r}")
        self._sources = dict(sources)
        self.camera_rate_hz = check_positive(camera_rate_hz, "camera_rate_hz")
        self.stale_after_s = check_positive(stale_periods, "stale_periods") / self.camera_rate_hz
        self._offsets = _check_offsets(clock_offsets_s, self.camera_ids)
        self.max_errors = int(max_errors)
        self._clock, self._sleep = clock, sleep
        self._slots: dict[str, _Slot] = {}
        self._threads: dict[str, threading.Thread] = {}
        self._stop = threading.Event()
        self._stats = SetStats(self.camera_ids)
        self._started = self._stopped = False

    # --- capture side -------------------------------------------------------------------

    def start(self) -> LiveSynchronizer:
        """Start the capture threads (once)."""
        if self._started:
            raise ThermokitError("LiveSynchronizer already started: create a new one to restart")
        self._started = True
        now = self._clock()
        for cam in self.camera_ids:
            self._slots[cam] = _Slot(now)
        for cam in self.camera_ids:
            thread = threading.Thread(
                target=self._capture, args=(cam,), name=f"capture-{cam}", daemon=True
            )
            self._threads[cam] = thread
            thread.start()
        return self

    def _capture(self, cam: str) -> None:
        source, slot = self._sources[cam], self._slots[cam]
        failures = 0
        try:
            while not self._stop.is_set():
                try:
                    frame = source.read()
                except ThermokitError as exc:
                    failures += 1
                    with slot.lock:
                        slot.errors += 1
                    if failures == 1:
                        log.warning("camera %s: frame skipped: %s", cam, exc)
                    if failures >= self.max_errors:
                        log.error("camera %s: %d failed reads in a row, giving up", cam, failures)
                        break
                    continue
                if frame is None:
                    break
                failures = 0
                slot.put(frame, self._clock())
        except Exception:  # a crashing source must not go unnoticed, nor kill the others
            log.exception("camera %s: capture thread crashed", cam)
        finally:
            with slot.lock:
                slot.ended = True
                slot.arrived.notify_all()

    def wait_for_frames(self, counts: Mapping[str, int] | int = 1, timeout_s: float = 2.0) -> bool:
        """Block until cameras have received at least ``counts`` frames.

        An int ``counts`` applies to all cameras; cameras that ended count as done. Returns
        False on timeout.
        """
        wanted = dict.fromkeys(self.camera_ids, counts) if isinstance(counts, int) else counts
        deadline = time.monotonic() + timeout_s
        for cam, n in wanted.items():
            slot = self._slots[cam]
            with slot.lock:
                while slot.received < n and not slot.ended:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0 or not slot.arrived.wait(remaining):
                        return slot.received >= n
        return True

    @property
    def all_ended(self) -> bool:
        """True once every source has ended (or failed)."""
        return bool(self._slots) and all(s.ended for s in self._slots.values())

    # --- poller side --------------------------------------------------------------------

    def poll(self, timestamp_s: float | None = None) -> FrameSet:
        """Take the latest frame of every camera now and emit a frame set.

        Parameters
        ----------
        timestamp_s : float, optional
            The set's reference time; default the synchroniser's clock now.
        """
        if not self._started:
            raise ThermokitError("call start() (or use a with block) before poll()")
        now = self._clock()
        frames: dict[str, ThermalFrame | None] = {}
        for cam in self.camera_ids:
            frame, arrival_s = self._slots[cam].take()
            stale = now - arrival_s > self.stale_after_s
            if frame is not None:
                frame = _restamp(frame, self._offsets[cam])
            frames[cam] = self._stats.slot(cam, frame, stale)
        frame_set = FrameSet(
            frames, len(self._stats.skews_s), now if timestamp_s is None else timestamp_s
        )
        self._stats.emitted(frame_set)
        return frame_set

    def run(
        self,
        rate_hz: float,
        *,
        max_sets: int | None = None,
        duration_s: float | None = None,
    ) -> Iterator[FrameSet]:
        """Poll at a fixed rate until every source ended, ``max_sets`` or ``duration_s``.

        A late consumer does not cause a burst of catch-up sets: the schedule restarts.
        """
        period = 1.0 / check_positive(rate_hz, "rate_hz")
        if not self._started:
            self.start()
        start = next_due = self._clock()
        emitted = 0
        while not self.all_ended:
            if max_sets is not None and emitted >= max_sets:
                return
            if duration_s is not None and self._clock() - start >= duration_s:
                return
            delay = next_due - self._clock()
            if delay > 0:
                self._sleep(delay)
            next_due += period
            if self._clock() - next_due > period:
                next_due = self._clock() + period
            yield self.poll()
            emitted += 1

    def stats(self) -> SyncStats:
        """A snapshot of the statistics so far."""
        per: dict[str, dict[str, int]] = {
            k: {} for k in ("received", "dropped", "superseded", "nuc", "errors")
        }
        for cam, slot in self._slots.items():
            with slot.lock:
                for key in per:
                    per[key][cam] = getattr(slot, key)
        for key in per:
            for cam in self.camera_ids:
                per[key].setdefault(cam, 0)
        return self._stats.snapshot(**per)

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the capture threads and close the sources (idempotent).

        Each thread gets two frame periods to return from its pending ``read()``; then the
        sources are closed (which ends a blocked read) and the threads are joined within
        ``timeout_s`` in total. A thread still alive after that is reported, not killed.
        """
        if self._stopped:
            return
        self._stopped = True
        self._stop.set()
        start = time.monotonic()
        grace_end = start + min(timeout_s, 2.0 / self.camera_rate_hz)
        for thread in self._threads.values():
            thread.join(max(0.0, grace_end - time.monotonic()))
        for source in self._sources.values():
            source.close()
        for cam, thread in self._threads.items():
            thread.join(max(0.0, start + timeout_s - time.monotonic()))
            if thread.is_alive():
                log.warning("camera %s: capture thread did not stop within %.1f s", cam, timeout_s)

    def __enter__(self) -> LiveSynchronizer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class OfflineSynchronizer:
    """Deterministic frame sets from timestamped streams by nearest-timestamp matching.

    Set times are either a fixed grid ``t0 + k / rate_hz`` (``t0`` = earliest first frame) or
    the timestamps of a ``reference`` camera. Each camera contributes the frame nearest to the
    set time if within ``tolerance_s``, else None. Iterate the object to get the sets; read
    :meth:`stats` afterwards.

    Parameters
    ----------
    streams : dict[str, FrameSource or iterable of ThermalFrame]
        Keyed by camera id; each in increasing ``timestamp_s`` (a frame going back in time
        is skipped and counted as an error).
    rate_hz : float
        Grid rate when ``reference`` is None.
    reference : str, optional
        Camera whose frames define the set times (always present in its sets).
    tolerance_s : float, optional
        Max |frame time − set time|; default :data:`DEFAULT_TOLERANCE_PERIODS` (0.6) grid
        periods, ``0.6 / rate_hz``.
    stale_periods : int
        Consecutive sets without a frame after which a camera is reported stale (one warning).
    clock_offsets_s : dict[str, float], optional
        Per-camera clock offsets: frames are matched and emitted at ``timestamp_s − offset``.
    """

    def __init__(
        self,
        streams: Mapping[str, FrameSource | Iterable[ThermalFrame]],
        *,
        rate_hz: float = 27.0,
        reference: str | None = None,
        tolerance_s: float | None = None,
        stale_periods: int = 5,
        clock_offsets_s: Mapping[str, float] | None = None,
    ) -> None:
        self.camera_ids = _check_sources(streams)
        if reference is not None and reference not in self.camera_ids:
            raise InvalidInputError(f"reference {reference!r} is not a camera: {self.camera_ids}")
        self.rate_hz = check_positive(rate_hz, "rate_hz")
        self.reference = reference
        self.tolerance_s = (
            DEFAULT_TOLERANCE_PERIODS / self.rate_hz
            if tolerance_s is None
            else check_positive(tolerance_s, "tolerance_s")
        )
        self.stale_periods = int(check_positive(stale_periods, "stale_periods"))
        self._offsets = _check_offsets(clock_offsets_s, self.camera_ids)
        self._streams = {cam: iter(s) for cam, s in streams.items()}
        self._stats = SetStats(self.camera_ids)
        zero = dict.fromkeys(self.camera_ids, 0)
        self._received, self._dropped, self._nuc = dict(zero), dict(zero), dict(zero)
        self._errors, self._used = dict(zero), dict(zero)
        self._last_pulled: dict[str, ThermalFrame | None] = dict.fromkeys(self.camera_ids)
        self._consumed = False

    def _pull(self, cam: str) -> ThermalFrame | None:
        """Next frame of a stream on the common clock, counting drops / NUC / disorder."""
        for frame in self._streams[cam]:
            frame = _restamp(frame, self._offsets[cam])
            last = self._last_pulled[cam]
            if last is not None and frame.timestamp_s < last.timestamp_s:
                self._errors[cam] += 1
                log.warning(
                    "camera %s: frame %d goes back in time, skipped", cam, frame.frame_index
                )
                continue
            if last is not None and frame.frame_index > last.frame_index + 1:
                self._dropped[cam] += frame.frame_index - last.frame_index - 1
            self._received[cam] += 1
            self._nuc[cam] += frame.nuc
            self._last_pulled[cam] = frame
            return frame
        return None

    def __iter__(self) -> Iterator[FrameSet]:
        if self._consumed:
            raise ThermokitError("an OfflineSynchronizer can be iterated once: create a new one")
        self._consumed = True
        ids = self.camera_ids
        prev: dict[str, ThermalFrame | None] = dict.fromkeys(ids)
        nxt = {cam: self._pull(cam) for cam in ids}
        firsts = [f.timestamp_s for f in nxt.values() if f is not None]
        if not firsts:
            return
        t0 = min(firsts)
        misses = dict.fromkeys(ids, 0)
        k = 0
        while True:
            if self.reference is None:
                t = t0 + k / self.rate_hz
            else:
                ref = nxt[self.reference]
                if ref is None:
                    return
                t = ref.timestamp_s
            for cam in ids:
                while (ahead := nxt[cam]) is not None and ahead.timestamp_s <= t:
                    prev[cam], nxt[cam] = ahead, self._pull(cam)
            if self.reference is None and all(
                nxt[cam] is None
                and ((last := prev[cam]) is None or last.timestamp_s < t - self.tolerance_s)
                for cam in ids
            ):
                return  # every stream is exhausted and its last frame is out of reach
            frames: dict[str, ThermalFrame | None] = {}
            for cam in ids:
                best = min(
                    (f for f in (prev[cam], nxt[cam]) if f is not None),
                    key=lambda f: abs(f.timestamp_s - t),
                    default=None,
                )
                if best is not None and abs(best.timestamp_s - t) > self.tolerance_s:
                    best = None
                misses[cam] = 0 if best is not None else misses[cam] + 1
                if best is not None and best.frame_index != self._stats.last_index[cam]:
                    self._used[cam] += 1
                frames[cam] = self._stats.slot(cam, best, misses[cam] > self.stale_periods)
            frame_set = FrameSet(frames, k, t)
            self._stats.emitted(frame_set)
            yield frame_set
            k += 1

    def stats(self) -> SyncStats:
        """Statistics of the sets emitted so far."""
        unused = {c: self._received[c] - self._used[c] for c in self.camera_ids}
        return self._stats.snapshot(
            received=dict(self._received),
            dropped=dict(self._dropped),
            superseded=unused,
            nuc=dict(self._nuc),
            errors=dict(self._errors),
        )
