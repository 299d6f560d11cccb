"""``thermokit track`` (ByteTrack on a MOTChallenge det.txt) and ``thermokit eval mot``."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from thermokit.detect import read_mot_report, write_mot
from thermokit.track import ByteTrack, evaluate_mot, track_sequence

_METRICS_PCT = ("HOTA", "DetA", "AssA", "MOTA", "MOTP", "IDF1", "IDP", "IDR", "Recall", "Precision")
_METRICS_COUNT = ("IDSW", "FP", "FN", "TP", "MT", "PT", "ML", "Frag")


def track(
    det: Path = typer.Option(..., "--det", help="MOTChallenge detections (det.txt)."),
    output: Path = typer.Option(..., "-o", "--output", help="Tracking result to write."),
    frame_rate: float = typer.Option(30.0, "--frame-rate", help="Frames per second."),
    track_thresh: float = typer.Option(0.5, "--track-thresh", help="High-score threshold."),
    match_thresh: float = typer.Option(0.8, "--match-thresh", help="First-stage IoU distance."),
    track_buffer: int = typer.Option(30, "--track-buffer", help="Lost-track frames at 30 fps."),
    num_frames: int | None = typer.Option(
        None, "--num-frames", help="Sequence length (default: last frame in --det)."
    ),
    wrap_width: float | None = typer.Option(
        None, "--wrap-width", help="360° panorama width in pixels (cyclic association)."
    ),
) -> None:
    """Track people with ByteTrack and write a MOTChallenge result file."""
    console = Console(stderr=True)
    frames, report = read_mot_report(det)
    if report.skipped or report.out_of_order:
        console.print(f"[yellow]warning:[/] {report}", highlight=False, soft_wrap=True)
    tracker = ByteTrack(
        track_thresh=track_thresh,
        match_thresh=match_thresh,
        track_buffer=track_buffer,
        frame_rate=frame_rate,
        wrap_width=wrap_width,
    )
    tracked = track_sequence(frames, tracker, num_frames=num_frames)
    lines = write_mot(output, tracked)
    ids = {int(i) for d in tracked.values() for i in d.tracker_id}
    console.print(
        f"{report.rows_used} detections in {len(frames)} frames -> {len(ids)} tracks, "
        f"{lines} boxes written to {output}",
        highlight=False,
        soft_wrap=True,
    )


def eval_mot(
    gt: Path = typer.Argument(..., help="MOTChallenge ground truth (gt.txt)."),
    pred: Path = typer.Argument(..., help="Tracking result (MOTChallenge format)."),
    as_json: bool = typer.Option(False, "--json", help="Print the metrics as JSON to stdout."),
    num_frames: int | None = typer.Option(
        None, "--num-frames", help="Sequence length (default: last frame of GT or PRED)."
    ),
) -> None:
    """HOTA, MOTA, MOTP, IDF1, ID switches, FP, FN (trackeval metrics, IoU 0.5).

    Ground-truth rows with conf 0 are ignored, as the MOTChallenge devkit does for MOT15;
    no class / distractor filtering is applied (MOT15 ground truth has no classes).
    """
    err = Console(stderr=True)
    gt_frames, gt_report = read_mot_report(gt)
    pred_frames, pred_report = read_mot_report(pred, allow_empty=True)
    for report in (gt_report, pred_report):
        if report.skipped or report.out_of_order:
            err.print(f"[yellow]warning:[/] {report}", highlight=False, soft_wrap=True)
    metrics = evaluate_mot(gt_frames, pred_frames, num_frames=num_frames)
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


def register(app: typer.Typer) -> None:
    """Add ``track`` and the ``eval`` group (``eval mot``) to the application."""
    app.command("track")(track)
    eval_app = typer.Typer(help="Evaluate results against ground truth.", no_args_is_help=True)
    eval_app.command("mot")(eval_mot)
    app.add_typer(eval_app, name="eval")
