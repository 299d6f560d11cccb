"""One camera's frames from what users have: image files, globs, a recording or a video file.

:func:`open_frames` turns command-line inputs into a :class:`FrameSequence`; iterating it
yields :class:`InputFrame` (1-based frame number, single-channel image, name). Every image
goes through :func:`~thermokit.io.read_thermal_image` (8/16-bit grey, false colour, FLIR
R-JPEG); video frames through the same colour analysis. Frames that cannot be used are
skipped and counted by reason in :attr:`FrameSequence.skipped` (they keep their frame
number, so the numbers stay aligned with the input's own order).
"""

from __future__ import annotations

import glob
import math
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.io._recording import Recording
from thermokit.io._thermal_image import ImageInfo, grey_from_rgb, read_thermal_image

#: File suffixes taken from a folder of images.
IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".pgm", ".jpg", ".jpeg")
#: File suffixes opened with ``cv2.VideoCapture``.
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".m4v", ".mjpeg", ".mjpg", ".webm", ".mpg")

#: Skip reasons (key -> what is printed).
SKIP_REASONS: dict[str, str] = {
    "unreadable": "truncated / corrupt / unreadable file",
    "size-change": "frame size differs from the first frame",
    "unknown-palette": "false colour in no known palette (pass --unknown-palette luma to use luma)",
    "alpha": "4-channel image with transparency",
    "rjpeg-no-thermal": "R-JPEG without thermal data",
    "unsupported": "unsupported pixel layout (float, 16-bit colour)",
    "nuc": "NUC / shutter frame (not radiometrically valid)",
}


@dataclass(frozen=True)
class InputFrame:
    """One usable frame.

    Attributes
    ----------
    number : int
        1-based frame number (MOTChallenge): position in the input, or a recording's
        ``frame_index + 1``.
    image : (H, W) uint8, uint16 or float32
        uint8 / uint16 as stored (grey, palette index, luma), float32 °C (a recording with
        radiometry, a FLIR R-JPEG).
    name : str
        File name, ``<camera>/<frame_index>`` or ``<video>#<n>``.
    info : ImageInfo or None
        How a colour / FLIR file was converted (None for recordings).
    """

    number: int
    image: np.ndarray
    name: str
    info: ImageInfo | None = None


@dataclass
class FrameSequence:
    """Frames of one camera, read lazily; see :func:`open_frames`.

    Attributes
    ----------
    kind : {"files", "recording", "video"}
    total : int or None
        Frames the input holds (None when a video does not say).
    frame_rate : float or None
        From the video container or the recording's timestamps; None for files.
    skipped : Counter[str]
        Frames skipped so far, by reason (keys of :data:`SKIP_REASONS`).
    examples : dict[str, str]
        The first frame name and message per reason.
    infos : list of ImageInfo
        Conversions of the frames read (for :func:`~thermokit.io.describe_conversions`).
    """

    kind: Literal["files", "recording", "video"]
    total: int | None
    frame_rate: float | None
    unknown_palette: Literal["skip", "luma"] = "skip"
    skipped: Counter[str] = field(default_factory=Counter)
    examples: dict[str, str] = field(default_factory=dict)
    infos: list[ImageInfo] = field(default_factory=list)
    _files: list[Path] = field(default_factory=list)
    _recording: Recording | None = None
    _camera: str | None = None
    _celsius: bool = True
    _video: Path | None = None
    _size: tuple[int, ...] | None = None
    used: int = 0

    def __iter__(self) -> Iterator[InputFrame]:
        if self.kind == "files":
            source = self._iter_files()
        elif self.kind == "recording":
            source = self._iter_recording()
        else:
            source = self._iter_video()
        for frame in source:
            if self._size is None:
                self._size = frame.image.shape
            elif frame.image.shape != self._size:
                h, w = frame.image.shape[:2]
                self._skip(
                    "size-change",
                    frame.name,
                    f"{w}x{h}, first frame {self._size[1]}x{self._size[0]}",
                )
                continue
            self.used += 1
            yield frame

    def _skip(self, reason: str, name: str, message: str) -> None:
        self.skipped[reason] += 1
        self.examples.setdefault(reason, f"{name}: {message}")

    def _accept(self, image: np.ndarray, info: ImageInfo, name: str) -> bool:
        if info.kind == "false-colour:luma" and self.unknown_palette == "skip":
            self._skip(
                "unknown-palette",
                name,
                f"nearest palette {info.palette_candidate} (median error "
                f"{info.palette_error:.1f}/255)",
            )
            return False
        self.infos.append(info)
        return True

    def _iter_files(self) -> Iterator[InputFrame]:
        hint: str | None = None
        for number, path in enumerate(self._files, start=1):
            try:
                image, info = read_thermal_image(path, palette_hint=hint)
            except ThermokitIOError as exc:
                self._skip(_reason_of(str(exc)), path.name, str(exc))
                continue
            hint = info.palette if info.palette is not None else hint
            if self._accept(image, info, path.name):
                yield InputFrame(number, image, path.name, info)

    def _iter_recording(self) -> Iterator[InputFrame]:
        assert self._recording is not None
        rec = self._recording
        reported = 0
        for frame in rec.frames(self._camera):
            for name, message in rec.skipped[reported:]:
                self._skip(_recording_reason(message), str(name), str(message))
            reported = len(rec.skipped)
            name = f"{frame.camera_id}/{frame.frame_index}"
            if frame.nuc:
                self._skip("nuc", name, "shutter / flat-field correction in progress")
                continue
            use_c = self._celsius and frame.radiometry is not None
            image = frame.celsius() if use_c else frame.image
            yield InputFrame(frame.frame_index + 1, image, name)
        for name, message in rec.skipped[reported:]:
            self._skip(_recording_reason(message), str(name), str(message))

    def _iter_video(self) -> Iterator[InputFrame]:
        assert self._video is not None
        cap = cv2.VideoCapture(str(self._video))
        try:
            number = 0
            hint: str | None = None
            while True:
                ok, bgr = cap.read()
                if not ok or bgr is None:
                    break
                number += 1
                name = f"{self._video.name}#{number}"
                if bgr.ndim == 2:
                    image, info = bgr, ImageInfo("grey8")
                else:
                    rgb = np.ascontiguousarray(bgr[:, :, 2::-1])
                    image, info = grey_from_rgb(rgb, palette_hint=hint)
                    hint = info.palette if info.palette is not None else hint
                if self._accept(image, info, name):
                    yield InputFrame(number, image, name, info)
        finally:
            cap.release()


def _recording_reason(message: str) -> str:
    return "size-change" if message.startswith("size ") else "unreadable"


def _reason_of(message: str) -> str:
    if "R-JPEG without" in message:
        return "rjpeg-no-thermal"
    if "translucent alpha" in message:
        return "alpha"
    if "not supported" in message:
        return "unsupported"
    return "unreadable"


def _expand(item: str) -> list[Path]:
    path = Path(item)
    if any(ch in item for ch in "*?[") and not path.exists():
        return [Path(p) for p in sorted(glob.glob(item))]
    if path.is_dir():
        return sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    return [path]


def open_frames(
    inputs: Sequence[str | Path],
    *,
    camera: str | None = None,
    unknown_palette: Literal["skip", "luma"] = "skip",
    celsius: bool = True,
) -> FrameSequence:
    """Open image files / globs / a folder of images, a recording folder or a video file.

    Parameters
    ----------
    inputs : sequence of str or Path
        Image files, globs (``"frames/*.png"``) and folders of images, in order (folders
        and globs sorted by name); or exactly one thermokit recording folder (has
        ``recording.yaml``); or exactly one video file ``cv2.VideoCapture`` reads.
    camera : str, optional
        The recording's thermal camera (needed when it has several; depth and colour
        cameras of the recording are not counted).
    unknown_palette : {"skip", "luma"}
        False-colour frames in no known palette: skip them (counted), or use their luma.
    celsius : bool
        A recording's frames in °C (default, when the camera has a radiometry) or as their
        raw counts (uint16, e.g. for board detection, which works on the stored values).

    Returns
    -------
    FrameSequence

    Raises
    ------
    InvalidInputError
        No inputs, a glob / folder without images, a recording or video mixed with other
        inputs, a multi-camera recording without ``camera``.
    ThermokitIOError
        A named file does not exist, a video cannot be opened, a malformed recording.
    """
    if unknown_palette not in ("skip", "luma"):
        raise InvalidInputError(f"unknown_palette is 'skip' or 'luma', got {unknown_palette!r}")
    items = [str(i) for i in inputs]
    if not items:
        raise InvalidInputError("no input given: pass image files, a glob, a recording or a video")
    recordings = [i for i in items if (Path(i) / "recording.yaml").is_file()]
    videos = [i for i in items if Path(i).suffix.lower() in VIDEO_SUFFIXES]
    if recordings or videos:
        if len(items) > 1:
            raise InvalidInputError(
                f"{(recordings or videos)[0]} is a {'recording' if recordings else 'video'}: "
                "pass it alone (one camera's frames per run)"
            )
        if recordings:
            return _open_recording(Path(items[0]), camera, unknown_palette, celsius)
        return _open_video(Path(items[0]), unknown_palette)
    files: list[Path] = []
    for item in items:
        found = _expand(item)
        if not found:
            raise InvalidInputError(
                f"no images match {item!r} (looked for {', '.join(IMAGE_SUFFIXES)})"
            )
        files.extend(found)
    missing = [f for f in files if not f.exists()]
    if missing:
        raise ThermokitIOError(f"{missing[0]} does not exist: check the path (and the glob)")
    return FrameSequence("files", len(files), None, unknown_palette, _files=files)


def _open_recording(
    folder: Path, camera: str | None, unknown_palette: Literal["skip", "luma"], celsius: bool
) -> FrameSequence:
    rec = Recording.open(folder)
    thermal = rec.thermal_ids
    if camera is None:
        if len(thermal) != 1:
            raise InvalidInputError(
                f"{folder} holds thermal cameras {', '.join(thermal) or '(none)'}: pass --camera ID"
                if thermal
                else f"{folder} holds no thermal camera (only {', '.join(rec.camera_ids)})"
            )
        camera = thermal[0]
    elif camera not in thermal:
        raise InvalidInputError(
            f"{folder} has no thermal camera {camera!r}: pass --camera with one of "
            f"{', '.join(thermal) or '(none)'}"
        )
    _, times, _ = rec.index(camera)
    steps = np.diff(np.sort(times)) if times.size > 1 else np.zeros(0)
    steps = steps[steps > 0]
    rate = 1.0 / float(np.median(steps)) if steps.size else None
    return FrameSequence(
        "recording",
        int(times.size),
        rate,
        unknown_palette,
        _recording=rec,
        _camera=camera,
        _celsius=celsius,
    )


def _open_video(path: Path, unknown_palette: Literal["skip", "luma"]) -> FrameSequence:
    if not path.is_file():
        raise ThermokitIOError(f"{path} does not exist: check the path")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise ThermokitIOError(
                f"OpenCV cannot open the video {path}: check the file, or convert it to MP4 "
                "(H.264 / MPEG-4) or to image files"
            )
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    rate = fps if math.isfinite(fps) and fps > 0 else None
    return FrameSequence("video", count if count > 0 else None, rate, unknown_palette, _video=path)


def nothing_readable_error(frames: FrameSequence, what: str) -> ThermokitError:
    """The error for a sequence that gave no usable frame: each skip reason with an example."""
    if not frames.skipped:
        return ThermokitIOError(f"{what}: the input holds no frames; check the path / video")
    reasons = "; ".join(
        f"{n} {SKIP_REASONS.get(r, r)} (e.g. {frames.examples[r]})"
        for r, n in frames.skipped.most_common()
    )
    return ThermokitIOError(
        f"{what}: no readable frame remains — {reasons}. Re-export the frames as 8/16-bit grey "
        "PNG, or in a known palette"
    )
