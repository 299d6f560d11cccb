"""Board detection over many frames: one camera's images, or a recording grouped by instant."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.calib._detection import BoardDetection, Rejection, find_board
from thermokit.calib._preprocess import POLARITIES
from thermokit.io import Recording
from thermokit.thermal import ThermalFrame


def _label(image: object, k: int) -> str:
    if isinstance(image, ThermalFrame):
        return f"{image.camera_id}/{image.frame_index}"
    return f"image {k}"


def detect_views(
    images: Sequence[np.ndarray | ThermalFrame],
    board: BoardSpec,
    *,
    names: Sequence[str] | None = None,
    polarity: str = "auto",
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[list[BoardDetection], list[Rejection]]:
    """Detect and validate ``board`` in every image.

    Parameters
    ----------
    images : frames ((H, W) arrays or :class:`ThermalFrame`), any mix of bit depths.
    board : the board to look for.
    names : a label per image (default: ``camera/frame`` for frames, ``image k`` otherwise).
    polarity : see :func:`detect_board`.
    workers : detection threads (OpenCV releases the GIL; 2 threads ≈ 1.7× on 2 cores).
    progress : called as ``progress(done, total)`` after each image.

    Returns
    -------
    (detections, rejections), each in input order.
    """
    if names is not None and len(names) != len(images):
        raise InvalidInputError(f"{len(names)} names for {len(images)} images")
    if polarity not in POLARITIES:  # checked once here, not reported as every frame's problem
        raise InvalidInputError(
            f"polarity must be one of {', '.join(POLARITIES)}, got {polarity!r}"
        )
    labels = list(names) if names is not None else [_label(im, k) for k, im in enumerate(images)]
    total = len(images)
    results: list[BoardDetection | Rejection | None] = [None] * total

    def one(k: int) -> BoardDetection | Rejection:
        try:
            return find_board(images[k], board, polarity=polarity, source=labels[k])
        except InvalidInputError as exc:  # not an image at all: report, do not stop
            return Rejection(labels[k], f"{labels[k]}: {exc}")

    if workers <= 1:
        for k in range(total):
            results[k] = one(k)
            if progress is not None:
                progress(k + 1, total)
    else:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for done, (k, res) in enumerate(zip(range(total), pool.map(one, range(total)),
                                                strict=True), start=1):  # fmt: skip
                results[k] = res
                if progress is not None:
                    progress(done, total)
    detections = [r for r in results if isinstance(r, BoardDetection)]
    rejections = [r for r in results if isinstance(r, Rejection)]
    return detections, rejections


def detect_instants(
    recording: Recording,
    board: BoardSpec | str,
    *,
    cameras: Sequence[str] | None = None,
    sync_tolerance_s: float = 0.1,
    polarity: str = "auto",
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[list[dict[str, BoardDetection]], list[Rejection]]:
    """Detect the board in every frame of a recording, grouped by capture instant.

    Frames of different cameras whose timestamps lie within ``sync_tolerance_s`` form one
    instant (:meth:`Recording.frame_sets`); a board seen in two cameras of one instant is
    an overlap view for the rig extrinsics. NUC frames, frames without a valid board and
    unreadable frames are rejected with a reason.

    Parameters
    ----------
    recording : an open :class:`thermokit.io.Recording`.
    board : the board (``BoardSpec`` or its text).
    cameras : the cameras to use (default: all, in the recording's ring order).
    sync_tolerance_s : largest timestamp difference within one instant, seconds (the board
        must be held still for at least this long).
    polarity, workers, progress : see :func:`detect_views` (progress counts frames).

    Returns
    -------
    instants : one dict camera id → detection per instant (instants without any detection
        are dropped), in time order.
    rejected : the frames without a usable view.
    """
    spec = board if isinstance(board, BoardSpec) else BoardSpec.parse(board)
    ids = list(cameras) if cameras is not None else recording.camera_ids
    unknown = set(ids) - set(recording.camera_ids)
    if unknown:
        raise InvalidInputError(
            f"camera(s) {sorted(unknown)} not in the recording ({', '.join(recording.camera_ids)})"
        )
    frames: list[ThermalFrame] = []
    owner: list[int] = []
    for k, fs in enumerate(recording.frame_sets(sync_tolerance_s)):
        for cid in ids:
            frame = fs.frames.get(cid)
            if frame is not None:
                frames.append(frame)
                owner.append(k)
    detections, rejections = detect_views(
        frames, spec, polarity=polarity, workers=workers, progress=progress
    )
    by_source = {d.source: d for d in detections}
    groups: dict[int, dict[str, BoardDetection]] = {}
    for frame, k in zip(frames, owner, strict=True):
        det = by_source.get(_label(frame, 0))
        if det is not None:
            groups.setdefault(k, {})[frame.camera_id] = det
    rejected = list(rejections) + [
        Rejection(str(path), f"{path}: unreadable frame ({why})")
        for path, why in getattr(recording, "skipped", [])
    ]
    return [groups[k] for k in sorted(groups)], rejected
