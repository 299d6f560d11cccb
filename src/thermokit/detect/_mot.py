"""MOTChallenge text files: ``frame, id, x, y, w, h, conf, x, y, z`` (1-based frames)."""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Literal

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.detect._detections import Detections

_SPLIT = re.compile(r"[,\s]+")


class MotReadWarning(UserWarning):
    """Some lines of a MOTChallenge file were skipped (the message carries the counts)."""


@dataclass
class MotReadReport:
    """What :func:`read_mot_report` kept and skipped.

    Attributes
    ----------
    path : Path
    lines : int
        Non-blank lines in the file.
    rows_used : int
        Lines turned into detections.
    malformed : int
        Lines with fewer than 7 fields, non-numeric or non-finite values, a frame < 1 or a
        non-integer frame / id.
    nonpositive_size : int
        Boxes with width <= 0 or height <= 0.
    out_of_order : int
        Lines whose frame is smaller than a frame seen before them (kept and sorted with
        ``out_of_order="sort"``, skipped with ``"skip"``).
    duplicate_ids : int
        Lines repeating a (frame, id >= 0) pair already seen (skipped; the first one wins).
    examples : list[str]
        Up to 5 ``"line N: reason"`` strings, for error messages.
    """

    path: Path
    lines: int = 0
    rows_used: int = 0
    malformed: int = 0
    nonpositive_size: int = 0
    out_of_order: int = 0
    duplicate_ids: int = 0
    out_of_order_skipped: bool = False
    examples: list[str] = field(default_factory=list)

    @property
    def skipped(self) -> int:
        """Lines that were dropped for any reason."""
        dropped = self.malformed + self.nonpositive_size + self.duplicate_ids
        return dropped + (self.out_of_order if self.out_of_order_skipped else 0)

    def _note(self, line_no: int, reason: str) -> None:
        if len(self.examples) < 5:
            self.examples.append(f"line {line_no}: {reason}")

    def __str__(self) -> str:
        parts = [f"{self.path.name}: {self.rows_used} of {self.lines} lines used"]
        for name in ("malformed", "nonpositive_size", "duplicate_ids"):
            if getattr(self, name):
                parts.append(f"{getattr(self, name)} {name.replace('_', ' ')} skipped")
        if self.out_of_order:
            verb = "skipped" if self.out_of_order_skipped else "re-sorted"
            parts.append(f"{self.out_of_order} out-of-order frame lines {verb}")
        return ", ".join(parts)


def read_mot_report(
    path: str | PathLike[str],
    *,
    out_of_order: Literal["sort", "skip"] = "sort",
    allow_empty: bool = False,
    class_column: bool = False,
) -> tuple[dict[int, Detections], MotReadReport]:
    """Read a MOTChallenge detection / ground-truth / result file, with a report of skips.

    Parameters
    ----------
    path : path-like
        Text file, one box per line: ``frame, id, bb_left, bb_top, bb_width, bb_height,
        conf[, x, y, z]`` separated by commas (or whitespace). Frames are 1-based.
    out_of_order : {"sort", "skip"}
        What to do with a line whose frame is smaller than one seen earlier. ``"sort"`` (the
        default) keeps it: MOTChallenge's own MOT16+ ``gt.txt`` files are sorted by track id,
        not by frame. ``"skip"`` drops it (for streams that must be monotonic).
    allow_empty : bool
        Return an empty dict for a file without usable lines instead of raising.
    class_column : bool
        Read the 8th field as the class id (MOT16+ ground truth: 1 = pedestrian, ...); a line
        without an integer there is malformed. Default: ``class_id`` = 0.

    Returns
    -------
    frames : dict[int, Detections]
        Keyed by the file's 1-based frame number, ascending; frames without a line are absent.
        ``xyxy`` is the file's ``(x, y, x + w, y + h)`` in its own pixel coordinates (not
        shifted: ground truth and results share them and IoU is shift-invariant);
        ``tracker_id`` = the id column (``-1`` for detections), ``confidence`` = the conf
        column (ground truth: 1 = evaluate, 0 = ignore), ``class_id`` = 0 (or the 8th field
        with ``class_column``).
    report : MotReadReport

    Raises
    ------
    ThermokitIOError
        The file is missing or unreadable, or (unless ``allow_empty``) has no usable line.
    """
    if out_of_order not in ("sort", "skip"):
        raise InvalidInputError(f"out_of_order must be 'sort' or 'skip', got {out_of_order!r}")
    path = Path(path)
    report = MotReadReport(path=path, out_of_order_skipped=out_of_order == "skip")
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise ThermokitIOError(f"cannot read MOT file {path}: {exc.strerror or exc}") from exc

    rows: list[tuple[int, int, float, float, float, float, float, int]] = []
    seen: set[tuple[int, int]] = set()
    max_frame = 0
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        report.lines += 1
        fields = [f for f in _SPLIT.split(line) if f]
        if len(fields) < 7:
            report.malformed += 1
            report._note(line_no, f"{len(fields)} fields, need at least 7")
            continue
        try:
            values = [float(f) for f in fields[:7]]
        except ValueError:
            report.malformed += 1
            report._note(line_no, "non-numeric field")
            continue
        frame_f, id_f, x, y, w, h, conf = values
        if not all(math.isfinite(v) for v in values):
            report.malformed += 1
            report._note(line_no, "NaN or inf")
            continue
        if frame_f != int(frame_f) or id_f != int(id_f) or frame_f < 1:
            report.malformed += 1
            report._note(line_no, "frame must be an integer >= 1 and id an integer")
            continue
        if w <= 0 or h <= 0:
            report.nonpositive_size += 1
            report._note(line_no, f"box size {w:g} x {h:g}")
            continue
        cls = 0
        if class_column:
            try:
                cls_f = float(fields[7]) if len(fields) > 7 else math.nan
            except ValueError:
                cls_f = math.nan
            if not math.isfinite(cls_f) or cls_f != int(cls_f):
                report.malformed += 1
                report._note(line_no, "8th field (class) must be an integer")
                continue
            cls = int(cls_f)
        frame, track_id = int(frame_f), int(id_f)
        if frame < max_frame:
            report.out_of_order += 1
            if out_of_order == "skip":
                report._note(line_no, f"frame {frame} after frame {max_frame}")
                continue
        max_frame = max(max_frame, frame)
        if track_id >= 0:
            if (frame, track_id) in seen:
                report.duplicate_ids += 1
                report._note(line_no, f"id {track_id} twice in frame {frame}")
                continue
            seen.add((frame, track_id))
        rows.append((frame, track_id, x, y, w, h, conf, cls))

    report.rows_used = len(rows)
    if not rows:
        if allow_empty:
            return {}, report
        detail = "; ".join(report.examples) if report.examples else "the file is empty"
        raise ThermokitIOError(
            f"no usable MOTChallenge line in {path} ({detail}): expected "
            "'frame, id, x, y, w, h, conf, -1, -1, -1' per line with 1-based frames"
        )
    table = np.array(rows, dtype=np.float64)
    order = np.argsort(table[:, 0], kind="stable")
    table = table[order]
    frame_col = table[:, 0].astype(np.int64)
    starts = np.flatnonzero(np.r_[True, frame_col[1:] != frame_col[:-1]])
    ends = np.r_[starts[1:], len(table)]
    frames: dict[int, Detections] = {}
    for s, e in zip(starts, ends, strict=True):
        block = table[s:e]
        xyxy = np.empty((e - s, 4), np.float32)
        xyxy[:, :2] = block[:, 2:4]
        xyxy[:, 2:] = block[:, 2:4] + block[:, 4:6]
        frames[int(frame_col[s])] = Detections._trusted(
            xyxy,
            block[:, 6].astype(np.float32),
            block[:, 7].astype(np.int64),
            block[:, 1].astype(np.int64),
            {},
        )
    return frames, report


def read_mot(
    path: str | PathLike[str],
    *,
    out_of_order: Literal["sort", "skip"] = "sort",
    allow_empty: bool = False,
    class_column: bool = False,
) -> dict[int, Detections]:
    """Read a MOTChallenge file; warns (:class:`MotReadWarning`) with counts when lines are skipped.

    See :func:`read_mot_report` for the parameters and the returned frames.
    """
    frames, report = read_mot_report(
        path, out_of_order=out_of_order, allow_empty=allow_empty, class_column=class_column
    )
    if report.skipped or report.out_of_order:
        warnings.warn(str(report), MotReadWarning, stacklevel=2)
    return frames


def write_mot(
    path: str | PathLike[str],
    frames: Mapping[int, Detections],
    *,
    decimals: int = 3,
) -> int:
    """Write frames as a MOTChallenge result file ``frame, id, x, y, w, h, conf, -1, -1, -1``.

    Parameters
    ----------
    path : path-like
        Output text file (parent folders are created).
    frames : Mapping[int, Detections]
        1-based frame number -> detections; ``tracker_id`` is written as the id column.
    decimals : int
        Decimals for the box columns (the confidence keeps 6).

    Returns
    -------
    int
        Number of lines written.

    Raises
    ------
    InvalidInputError
        A frame number < 1 or a value that is not a Detections.
    ThermokitIOError
        The file cannot be written.
    """
    lines: list[str] = []
    for frame in sorted(frames):
        dets = frames[frame]
        if not isinstance(dets, Detections):
            raise InvalidInputError(f"frames[{frame}] must be Detections, got {type(dets)}")
        if int(frame) != frame or frame < 1:
            raise InvalidInputError(f"MOT frame numbers are integers >= 1, got {frame!r}")
        xywh = dets.xywh.astype(np.float64)
        for (x, y, w, h), tid, conf in zip(xywh, dets.tracker_id, dets.confidence, strict=True):
            lines.append(
                f"{int(frame)},{int(tid)},{x:.{decimals}f},{y:.{decimals}f},"
                f"{w:.{decimals}f},{h:.{decimals}f},{float(conf):.6f},-1,-1,-1"
            )
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    except OSError as exc:
        raise ThermokitIOError(f"cannot write MOT file {path}: {exc.strerror or exc}") from exc
    return len(lines)
