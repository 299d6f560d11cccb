"""MP4 video output: RGB frames in, OpenCV's BGR stays inside."""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from thermokit._check import check_positive, check_resolution
from thermokit._errors import InvalidInputError, ThermokitIOError


class VideoWriter:
    """Write RGB frames to a video file with ``cv2.VideoWriter``.

    The file is opened with the first frame's size (or immediately when ``size_wh`` is
    given); every later frame must have the same size. An odd width or height is padded by
    one replicated pixel (MPEG-4 codecs need even sizes; OpenCV would crop silently).

    Parameters
    ----------
    path : str or Path
        Output file, normally ``.mp4``. Its folder must exist and be writable (checked now,
        before any work starts).
    fps : float
        Frames per second of the video (> 0).
    size_wh : (width, height), optional
        Open now with this size (pixels) instead of at the first frame.
    fourcc : str
        Four-character codec code; ``mp4v`` (MPEG-4 part 2) ships with every OpenCV wheel.

    Raises
    ------
    ThermokitIOError
        The folder is missing / not writable, or OpenCV cannot open the file for this codec.
    """

    def __init__(
        self,
        path: str | Path,
        fps: float,
        *,
        size_wh: tuple[int, int] | None = None,
        fourcc: str = "mp4v",
    ) -> None:
        self.path = Path(path)
        self.fps = check_positive(fps, "fps")
        if len(fourcc) != 4:
            raise InvalidInputError(f"fourcc must be 4 characters (e.g. 'mp4v'), got {fourcc!r}")
        self.fourcc = fourcc
        folder = self.path.parent
        if not folder.is_dir():
            raise ThermokitIOError(
                f"cannot write video {self.path}: folder {folder} does not exist; create it first"
            )
        if not os.access(folder, os.W_OK):
            raise ThermokitIOError(
                f"cannot write video {self.path}: folder {folder} is not writable"
            )
        if self.path.is_dir():
            raise ThermokitIOError(f"cannot write video {self.path}: it is a directory")
        self._writer: cv2.VideoWriter | None = None
        self._size_wh: tuple[int, int] | None = None
        self.frames_written = 0
        self._closed = False
        if size_wh is not None:
            self._open(check_resolution(size_wh, "size_wh"))

    @property
    def size_wh(self) -> tuple[int, int] | None:
        """(width, height) of the frames, pixels; None before the first frame."""
        return self._size_wh

    def _open(self, size_wh: tuple[int, int]) -> cv2.VideoWriter:
        # MPEG-4 needs even sizes (OpenCV silently crops odd ones): pad by one pixel instead
        encoded_wh = (size_wh[0] + size_wh[0] % 2, size_wh[1] + size_wh[1] % 2)
        writer = cv2.VideoWriter(
            str(self.path), cv2.VideoWriter.fourcc(*self.fourcc), self.fps, encoded_wh, True
        )
        if not writer.isOpened():
            raise ThermokitIOError(
                f"OpenCV could not open {self.path} for writing with codec {self.fourcc!r} at "
                f"{size_wh[0]}x{size_wh[1]}: use a .mp4 file name with fourcc 'mp4v' (or .avi "
                "with 'MJPG'), and check the disk is not full"
            )
        self._writer, self._size_wh, self._encoded_wh = writer, size_wh, encoded_wh
        return writer

    def write(self, frame_rgb: np.ndarray) -> None:
        """Append one frame.

        Parameters
        ----------
        frame_rgb : (H, W, 3) uint8 RGB, or (H, W) uint8 grey
            Same size as the first frame.
        """
        frame = np.asarray(frame_rgb)
        if frame.dtype != np.uint8 or not (
            frame.ndim == 2 or (frame.ndim == 3 and frame.shape[2] == 3)
        ):
            raise InvalidInputError(
                f"video frames must be (H, W, 3) uint8 RGB or (H, W) uint8, got {frame.shape} "
                f"{frame.dtype}: colourise thermal images first (thermokit.thermal.colorize)"
            )
        if self._closed:
            raise ThermokitIOError(f"video {self.path} is closed: open a new VideoWriter")
        size_wh = (int(frame.shape[1]), int(frame.shape[0]))
        # the writer and its size are set together (in _open)
        if self._writer is None or self._size_wh is None:
            writer = self._open(size_wh)
        elif size_wh != self._size_wh:
            raise InvalidInputError(
                f"frame {self.frames_written} of {self.path} is {size_wh[0]}x{size_wh[1]}, the "
                f"video is {self._size_wh[0]}x{self._size_wh[1]}: a video cannot change size; "
                "resize the frame or write another file"
            )
        else:
            writer = self._writer
        bgr = (
            cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
            if frame.ndim == 2
            else cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)
        )
        pad_w, pad_h = self._encoded_wh[0] - size_wh[0], self._encoded_wh[1] - size_wh[1]
        if pad_w or pad_h:
            bgr = cv2.copyMakeBorder(bgr, 0, pad_h, 0, pad_w, cv2.BORDER_REPLICATE)
        writer.write(bgr)
        self.frames_written += 1

    def close(self) -> None:
        """Finish the file (idempotent)."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._closed = True

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
