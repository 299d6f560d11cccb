"""``thermokit track`` (ByteTrack on a det.txt or on frames detected on the fly), ``eval mot``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from thermokit._errors import InvalidInputError
from thermokit.cli import _detect
from thermokit.detect import Detections, read_mot_report, write_mot
from thermokit.track import (
    ByteTrack,
    CameraMotion,
    evaluate_mot,
    read_ignore_regions,
    track_sequence,
)
from thermokit.track._bytetrack import CBIOU_BUFFERS, DEFAULTS

_METRICS_PCT = ("HOTA", "DetA", "AssA", "MOTA", "MOTP", "IDF1", "IDP", "IDR", "Recall", "Precision")
_METRICS_COUNT = ("IDSW", "FP", "FN", "TP", "MT", "PT", "ML", "Frag", "pred_removed", "gt_ignored")


def track(
    ctx: typer.Context,
    inputs: list[str] | None = typer.Argument(
        None,
        help="Frames to detect on the fly instead of --det: image files, globs, a folder, a "
        "recording or a video (as `thermokit detect`).",
    ),
    det: Path | None = typer.Option(None, "--det", help="MOTChallenge detections (det.txt)."),
    output: Path = typer.Option(..., "-o", "--output", help="Tracking result to write."),
    frame_rate: float = typer.Option(30.0, "--frame-rate", help="Frames per second."),
    track_thresh: float = typer.Option(
        DEFAULTS["track_thresh"], "--track-thresh", help="High-score threshold."
    ),
    match_thresh: float = typer.Option(
        DEFAULTS["match_thresh"], "--match-thresh", help="First-stage IoU distance."
    ),
    track_buffer: int = typer.Option(
        DEFAULTS["track_buffer"], "--track-buffer", help="Lost-track frames at 30 fps."
    ),
    num_frames: int | None = typer.Option(
        None, "--num-frames", help="Sequence length (default: last frame in --det)."
    ),
    wrap_width: float | None = typer.Option(
        None, "--wrap-width", help="360° panorama width in pixels (cyclic association)."
    ),
    detector: str = _detect.DetectorOpt,
    model: Path | None = _detect.ModelOpt,
    conf: float = _detect.ConfOpt,
    min_conf: float = _detect.MinConfOpt,
    camera: str | None = _detect.CameraOpt,
    unknown_palette: str = _detect.PaletteOpt,
    radiometry: str | None = _detect.RadiometryOpt,
    cmc: str | None = typer.Option(
        None,
        "--cmc",
        help="Camera-motion compensation for a moving camera: the sequence's images (a "
        "folder or a quoted glob, sorted by name, one per frame from frame 1).",
    ),
    cbiou: bool = typer.Option(
        False,
        "--cbiou",
        help="Buffered-IoU (C-BIoU) second matching for small, fast boxes (moving cameras, "
        "low frame rates).",
    ),
) -> None:
    """Track people with ByteTrack and write a MOTChallenge result file.

    Detections come from --det (a det.txt), or from frames given as INPUT..., detected on the
    fly with --detector (frame rate from the video / recording unless --frame-rate is given).
    """
    console = Console(stderr=True)
    if cmc is not None and wrap_width is not None:
        raise InvalidInputError(
            "--cmc (a moving planar camera) cannot be combined with --wrap-width (a 360° "
            "panorama): drop one of them"
        )
    if inputs:
        rate = frame_rate if _option_given(ctx, "frame_rate") else None
        frames, rows_used, frame_rate, num_frames = _detect_for_tracking(
            inputs, det, rate, num_frames, detector, model, conf, min_conf, camera,
            unknown_palette, radiometry, console,
        )  # fmt: skip
    else:
        frames, rows_used = _read_det(det, console)
    tracker = ByteTrack(
        track_thresh=track_thresh,
        match_thresh=match_thresh,
        track_buffer=track_buffer,
        frame_rate=frame_rate,
        wrap_width=wrap_width,
        buffer_ratios=CBIOU_BUFFERS if cbiou else DEFAULTS["buffer_ratios"],
    )
    warps = None if cmc is None else _camera_warps(cmc, console)
    tracked = track_sequence(frames, tracker, num_frames=num_frames, warps=warps)
    lines = write_mot(output, tracked)
    ids = {int(i) for d in tracked.values() for i in d.tracker_id}
    console.print(
        f"{rows_used} detections in {len(frames)} frames -> {len(ids)} tracks, "
        f"{lines} boxes written to {output}",
        highlight=False,
        soft_wrap=True,
    )


def _read_det(det: Path | None, console: Console) -> tuple[dict[int, Detections], int]:
    """Detections of a det.txt (``--det``), with malformed-line warnings."""
    if det is None:
        raise InvalidInputError(
            "nothing to track: pass --det det.txt, or frames / a recording / a video as INPUT"
        )
    frames, report = read_mot_report(det)
    if report.skipped or report.out_of_order:
        console.print(f"[yellow]warning:[/] {report}", highlight=False, soft_wrap=True)
    return frames, report.rows_used


def _detect_for_tracking(
    inputs: list[str],
    det: Path | None,
    frame_rate: float | None,
    num_frames: int | None,
    detector: str,
    model: Path | None,
    conf: float,
    min_conf: float,
    camera: str | None,
    unknown_palette: str,
    radiometry: str | None,
    console: Console,
) -> tuple[dict[int, Detections], int, float, int]:
    """Detect on the fly: frames, detection count, frame rate and sequence length to track.

    ``frame_rate`` None: the video's / recording's own rate (30 fps for image files).
    """
    if det is not None:
        raise InvalidInputError("pass either --det or INPUT frames, not both")
    run = _detect.detect_frames(
        inputs, detector=detector, model=model, conf=conf, camera=camera,
        unknown_palette=unknown_palette, frame_rate=frame_rate,
        min_conf=min_conf, overlay=None, console=console, radiometry=radiometry,
    )  # fmt: skip
    rows = sum(len(d) for d in run.detections.values())
    frames = {n: d for n, d in run.detections.items() if len(d)}
    length = run.last_number if num_frames is None else num_frames
    if run.frame_rate_source == "default":
        console.print(
            f"note: no frame rate in the input: tracking at {run.frame_rate:g} fps "
            "(pass --frame-rate)",
            highlight=False,
        )
    return frames, rows, run.frame_rate, length


def _option_given(ctx: typer.Context, name: str) -> bool:
    """True when the user passed option ``name`` (not its default)."""
    source = ctx.get_parameter_source(name)
    return source is not None and source.name not in ("DEFAULT", "DEFAULT_MAP")


def eval_mot(
    gt: Path = typer.Argument(..., help="MOTChallenge ground truth (gt.txt)."),
    pred: Path = typer.Argument(..., help="Tracking result (MOTChallenge format)."),
    as_json: bool = typer.Option(False, "--json", help="Print the metrics as JSON to stdout."),
    num_frames: int | None = typer.Option(
        None, "--num-frames", help="Sequence length (default: last frame of GT or PRED)."
    ),
    ignore: Path | None = typer.Option(
        None,
        "--ignore",
        help="DontCare regions (MOTChallenge format): unmatched predictions at least half "
        "inside one are removed.",
    ),
    classes: str | None = typer.Option(
        None,
        "--classes",
        help="GT class ids (column 8, MOT16+) that are targets, e.g. 1,2; other classes are "
        "distractors. Default: no class filter (MOT15).",
    ),
    zero_marked: str = typer.Option(
        "ignore",
        "--zero-marked",
        help="Conf-0 GT rows: 'ignore' (predictions matched to them are removed too) or "
        "'drop' (only the rows are dropped: trackeval's MOT15 path, such predictions are FP).",
    ),
) -> None:
    """HOTA, MOTA, MOTP, IDF1, ID switches, FP, FN (trackeval metrics, IoU 0.5).

    Prepared as the MOTChallenge devkit does: predictions matched (Hungarian, IoU >= 0.5) to a
    conf-0 GT row or to a GT row outside --classes are removed, as are unmatched predictions
    at least half inside an --ignore region; only conf-1 target rows count as ground truth.
    pred_removed / gt_ignored (and their pred_removed_* / gt_ignored_* parts) count them.
    """
    err = Console(stderr=True)
    targets = _parse_classes(classes)
    gt_frames, gt_report = read_mot_report(gt, class_column=targets is not None)
    pred_frames, pred_report = read_mot_report(pred, allow_empty=True)
    for report in (gt_report, pred_report):
        if report.skipped or report.out_of_order:
            err.print(f"[yellow]warning:[/] {report}", highlight=False, soft_wrap=True)
    regions = None if ignore is None else read_ignore_regions(ignore)
    if zero_marked not in ("ignore", "drop"):
        raise InvalidInputError(f"--zero-marked is 'ignore' or 'drop', got {zero_marked!r}")
    metrics = evaluate_mot(
        gt_frames,
        pred_frames,
        num_frames=num_frames,
        zero_marked="ignore" if zero_marked == "ignore" else "drop",
        classes=targets,
        ignore_regions=regions,
    )
    if as_json:
        typer.echo(json.dumps(metrics, indent=2))
        return
    table = Table(title=f"{pred.name} vs {gt.name}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key in _METRICS_PCT:
        table.add_row(key, f"{metrics[key]:.2f}")
    for key in _METRICS_COUNT:
        table.add_row(key, str(metrics[key]))
    table.add_row("frames", str(metrics["num_frames"]))
    Console().print(table)


def _camera_warps(pattern: str, console: Console) -> dict[int, np.ndarray]:
    """Frame -> camera motion from the previous frame, estimated from ``--cmc`` images.

    The images are read like ``thermokit detect``'s inputs (:func:`thermokit.io.open_frames`:
    a folder, a glob, a recording or a video). Skipped frames (unreadable, NUC) are counted
    and reported: the motion into and out of such a frame is unknown, so it is left
    uncompensated.
    """
    from thermokit.io import SKIP_REASONS, open_frames

    seq = open_frames([pattern])
    motion = CameraMotion()
    warps: dict[int, np.ndarray] = {}
    failed = 0
    previous = 0
    for frame in seq:
        if frame.number != previous + 1:  # a skipped frame: start the motion chain again
            failed += motion.failed
            motion.reset()
        previous = frame.number
        warp = motion.estimate(frame.image)
        if motion.frames > 1:
            warps[frame.number] = warp
    failed += motion.failed
    skipped = sum(seq.skipped.values())
    if seq.used == 0:
        raise InvalidInputError(
            f"--cmc {pattern!r}: no readable image ({skipped} skipped): give a folder of "
            "frames, a quoted glob such as 'frames/*.png', a recording or a video"
        )
    if skipped or failed:
        parts = [
            f"{n} {'unreadable' if r == 'unreadable' else SKIP_REASONS.get(r, r)} image(s) "
            f"skipped (first: {seq.examples[r]})"
            for r, n in seq.skipped.most_common()
        ]
        console.print(
            "[yellow]warning:[/] --cmc: "
            + ", ".join([*parts, f"motion not found in {failed} frame(s) (left uncompensated)"]),
            highlight=False,
            soft_wrap=True,
        )
    return warps


def _parse_classes(text: str | None) -> list[int] | None:
    """``"1,2"`` -> ``[1, 2]``; ``None`` stays ``None``."""
    if text is None:
        return None
    try:
        ids = [int(c) for c in text.split(",") if c.strip()]
    except ValueError as exc:
        raise InvalidInputError(
            f"--classes takes integers separated by commas, got {text!r}"
        ) from exc
    if not ids:
        raise InvalidInputError("--classes needs at least one class id")
    return ids


def register(app: typer.Typer) -> None:
    """Add ``track`` and the ``eval`` group (``eval mot``) to the application."""
    app.command("track")(track)
    eval_app = typer.Typer(help="Evaluate results against ground truth.", no_args_is_help=True)
    eval_app.command("mot")(eval_mot)
    app.add_typer(eval_app, name="eval")
