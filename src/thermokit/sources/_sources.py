"""Frame sources: where the frames of one rig camera come from; the live camera devices.

Every source delivers :class:`~thermokit.thermal.ThermalFrame` objects of **one** camera
through ``read()`` (``None`` = the stream has ended) and is closed with ``close()`` or a
``with`` block. Live sources stamp frames with the host's monotonic clock on arrival, so the
cameras of a rig share one time base.
"""

from __future__ import annotations

import sys
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from thermokit._check import check_camera_id, check_positive, check_resolution
from thermokit._errors import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.thermal import Radiometry, ThermalFrame

Clock = Callable[[], float]


class FrameSource(ABC):
    """Frames of one camera, in order.

    Attributes
    ----------
    camera_id : str
        Name of the camera in the rig (the ``camera_id`` of every frame).
    live : bool
        True when frames arrive at the camera's pace (a device, or a real-time replay);
        False when ``read()`` returns as fast as it can (offline processing).
    """

    camera_id: str
    live: bool = True

    @abstractmethod
    def read(self) -> ThermalFrame | None:
        """The next frame (blocking until it arrives), or None once the stream has ended."""

    def close(self) -> None:  # noqa: B027 - optional hook, nothing to release by default
        """Release the device / file (idempotent).

        May be called from another thread while ``read()`` is blocked (that is how a
        synchroniser stops its capture threads): it either makes the pending ``read()``
        return or waits for it, and every later ``read()`` returns None.
        """

    def __iter__(self) -> Iterator[ThermalFrame]:
        while (frame := self.read()) is not None:
            yield frame

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def counts_from_capture(
    raw: np.ndarray, resolution_wh: tuple[int, int], device: object
) -> np.ndarray:
    """Turn what ``cv2.VideoCapture.read`` returned for a Y16 stream into (H, W) uint16 counts.

    OpenCV returns 16-bit frames in several layouts depending on backend and version: (H, W)
    uint16, or the raw little-endian bytes as (1, W·H·2), (H, W·2) or (W·H·2,) uint8. Any of
    them whose byte count matches ``resolution_wh`` is reinterpreted (no copy when possible).

    Raises
    ------
    ThermokitError
        The frame does not hold W·H 16-bit pixels; the message says what was received and
        what to set.
    """
    w, h = resolution_wh
    arr = np.asarray(raw)
    if arr.dtype == np.uint16 and arr.size == w * h:
        return arr.reshape(h, w)
    if arr.dtype == np.uint8 and arr.size == 2 * w * h:
        flat = np.ascontiguousarray(arr).reshape(-1)
        return flat.view("<u2").reshape(h, w)
    hint = (
        "OpenCV converted the stream to 8-bit colour: the camera is not in Y16 mode or "
        "CAP_PROP_CONVERT_RGB=0 was ignored; select Y16 with `v4l2-ctl -d DEV "
        "--set-fmt-video=pixelformat=Y16`"
        if arr.ndim == 3
        else "set resolution_wh to the camera's mode (list them with `v4l2-ctl -d DEV "
        "--list-formats-ext`) and make sure the Y16 pixel format is selected"
    )
    raise ThermokitError(
        f"camera {device!r} returned a frame of shape {arr.shape} {arr.dtype} "
        f"({arr.nbytes} bytes), not {w}x{h} 16-bit pixels ({2 * w * h} bytes): {hint}"
    )


def _check_device_exists(device: int | str) -> None:
    if isinstance(device, bool) or not isinstance(device, int | str):
        raise InvalidInputError(f"device must be an index (0, 1, ...) or a path, got {device!r}")
    if isinstance(device, int):
        if device < 0:
            raise InvalidInputError(f"device index must be >= 0, got {device}")
        path = Path(f"/dev/video{device}")
        if sys.platform.startswith("linux") and not path.exists():
            raise ThermokitIOError(
                f"video device {device} ({path}) does not exist: plug the camera in, or list "
                "the devices with `v4l2-ctl --list-devices` and fix the index"
            )
    elif not Path(device).exists():
        raise ThermokitIOError(
            f"video device {device} does not exist: plug the camera in, or list the devices "
            "with `v4l2-ctl --list-devices` and fix the path"
        )


class UvcSource(FrameSource):
    """A UVC thermal camera (PureThermal, Boson, …) in 16-bit Y16 mode through OpenCV/V4L2.

    Parameters
    ----------
    camera_id : str
    device : int or str
        Device index (``/dev/videoN``) or path. Checked before anything is opened.
    resolution_wh : (width, height)
        The camera's mode, pixels (320×240 for the PanoTherm cameras).
    fps : float, optional
        Requested frame rate (None = the camera's default).
    radiometry : Radiometry, optional
        Attached to every frame (counts → °C).
    clock : callable
        Timestamps (seconds) taken when a frame arrives; default ``time.monotonic``.
    backend : int
        OpenCV capture API (``cv2.CAP_V4L2``).

    Notes
    -----
    Frames carry ``nuc=False``: UVC does not report shutter events (use ``FlirpySource`` for
    telemetry). ``frame_index`` counts frames read from the device.
    """

    def __init__(
        self,
        camera_id: str,
        device: int | str,
        *,
        resolution_wh: tuple[int, int] = (320, 240),
        fps: float | None = None,
        radiometry: Radiometry | None = None,
        clock: Clock = time.monotonic,
        backend: int = cv2.CAP_V4L2,
    ) -> None:
        self.camera_id = check_camera_id(camera_id)
        w, h = check_resolution(resolution_wh)
        _check_device_exists(device)
        self.device, self.resolution_wh = device, (w, h)
        self.radiometry, self._clock = radiometry, clock
        cap = cv2.VideoCapture(device, backend)
        if not cap.isOpened():
            cap.release()
            raise ThermokitIOError(
                f"could not open video device {device!r} with V4L2: check that no other program "
                "uses it and that you may read it (group 'video')"
            )
        cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*"Y16 "))
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, w)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, h)
        if fps is not None:
            cap.set(cv2.CAP_PROP_FPS, check_positive(fps, "fps"))
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
        cap.set(cv2.CAP_PROP_FORMAT, -1)
        self._cap: cv2.VideoCapture | None = cap
        self._index = 0
        self._lock = threading.Lock()  # close() waits for a pending read (never release mid-read)

    def read(self) -> ThermalFrame | None:
        """The next frame; None when the device stops delivering (unplugged / closed)."""
        with self._lock:
            if self._cap is None:
                return None
            ok, raw = self._cap.read()
        if not ok or raw is None:
            return None
        stamp = self._clock()
        counts = counts_from_capture(raw, self.resolution_wh, self.device)
        frame = ThermalFrame(counts, self.radiometry, self.camera_id, self._index, stamp, False)
        self._index += 1
        return frame

    def close(self) -> None:
        with self._lock:
            if self._cap is not None:
                self._cap.release()
                self._cap = None


_FLIRPY_HINT = "pip install flirpy"


class FlirpySource(FrameSource):
    """A FLIR Lepton (PureThermal board) or Boson through ``flirpy`` (optional dependency).

    Lepton frames take ``frame_index`` and ``nuc`` from the telemetry footer (FFC state "in
    progress"; telemetry must be enabled, footer mode); Boson frames ask the camera for its
    FFC state over the serial port when one is connected.

    Parameters
    ----------
    camera_id : str
    model : {"lepton", "boson"}
    device : int, optional
        Video device index; None = let flirpy find the camera.
    radiometry : Radiometry, optional
        Attached to every frame.
    clock : callable
        Arrival timestamps, seconds (``time.monotonic``).

    Raises
    ------
    ThermokitError
        flirpy is not installed (the message gives the pip command), or no camera is found.
    """

    def __init__(
        self,
        camera_id: str,
        model: str = "lepton",
        device: int | None = None,
        *,
        radiometry: Radiometry | None = None,
        clock: Clock = time.monotonic,
    ) -> None:
        self.camera_id = check_camera_id(camera_id)
        if model not in ("lepton", "boson"):
            raise InvalidInputError(f"model must be 'lepton' or 'boson', got {model!r}")
        if device is not None:
            _check_device_exists(device)
        try:
            if model == "lepton":
                from flirpy.camera.lepton import Lepton as camera_class
            else:
                from flirpy.camera.boson import Boson as camera_class
        except ImportError as exc:
            raise ThermokitError(
                f"FlirpySource needs the optional package flirpy, which is not installed: "
                f"{_FLIRPY_HINT} (or read the camera as a UVC device with UvcSource)"
            ) from exc
        self.model, self.device = model, device
        self.radiometry, self._clock = radiometry, clock
        self._camera = camera_class()
        self._index = 0
        self._closed = False
        self._lock = threading.Lock()  # close() waits for a pending grab

    def read(self) -> ThermalFrame | None:
        with self._lock:
            if self._closed:
                return None
            return self._read_locked()

    def _read_locked(self) -> ThermalFrame | None:
        try:
            image = self._camera.grab(self.device)
        except (OSError, ValueError) as exc:  # flirpy raises these when no camera is found
            raise ThermokitError(
                f"flirpy could not read the {self.model} of camera {self.camera_id!r}: {exc}; "
                "check the cable and the device index"
            ) from exc
        if image is None:
            return None
        stamp = self._clock()
        counts = np.asarray(image)
        if counts.dtype != np.uint16 or counts.ndim != 2:
            raise ThermokitError(
                f"flirpy returned a {counts.shape} {counts.dtype} frame for {self.camera_id!r}, "
                "not (H, W) uint16 raw counts: switch the camera to raw 14/16-bit (Y16) output"
            )
        index, nuc = self._index, False
        if self.model == "lepton":
            count = getattr(self._camera, "frame_count", None)
            status = getattr(self._camera, "status", None)
            if isinstance(count, int | np.integer) and count >= 0:
                index = int(count)
            if isinstance(status, int | np.integer):
                nuc = ((int(status) >> 4) & 0b11) == 2  # FFC state bits 4-5: 2 = in progress
        elif getattr(self._camera, "conn", None) is not None:
            nuc = self._camera.get_ffc_state() == 2  # FLR_BOSON_FFC_IN_PROGRESS
        self._index += 1
        return ThermalFrame(counts, self.radiometry, self.camera_id, index, stamp, nuc)

    def close(self) -> None:
        with self._lock:
            if not self._closed:
                close = getattr(self._camera, "close", None)
                if callable(close):
                    close()
                self._closed = True
