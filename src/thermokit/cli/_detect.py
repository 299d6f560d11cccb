"""``thermokit detect INPUT... -o det.txt``: people in one camera's frames -> MOTChallenge det.txt.

The frame reading, detection and overlay pieces are shared with ``thermokit track`` (which
can detect on the fly): :func:`detector_options`, :func:`detect_frames`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from thermokit._errors import InvalidInputError
from thermokit.cli._palette import _parse_radiometry
from thermokit.detect import DETECTOR_NAMES, Detections, FrameDetector, write_mot
from thermokit.io import (
    SKIP_REASONS,
    FrameSequence,
    describe_conversions,
    nothing_readable_error,
    open_frames,
)
from thermokit.thermal import colorize
from thermokit.viz import VideoWriter, render_panorama

#: Frame rate assumed for image files when --frame-rate is not given.
DEFAULT_FRAME_RATE = 30.0

InputsArg = typer.Argument(
    ...,
    help="Image files, globs ('frames/*.png'), a folder of images, a thermokit recording "
    "folder or a video file (8/16-bit grey, false colour, FLIR R-JPEG).",
)
DetectorOpt = typer.Option("hotspot", "--detector", help=f"Detector: {', '.join(DETECTOR_NAMES)}.")
ModelOpt = typer.Option(None, "--model", help="ONNX model file (--detector onnx).")
ConfOpt = typer.Option(0.25, "--conf", help="ONNX score threshold.")
CameraOpt = typer.Option(None, "--camera", help="Camera of a multi-camera recording.")
PaletteOpt = typer.Option(
    "skip",
    "--unknown-palette",
    help="False-colour frames in no known palette: 'skip' (counted) or 'luma' (use BT.601 "
    "luma; hot may not be bright).",
)
OverlayOpt = typer.Option(None, "--overlay", help="Also write a video with the boxes (.mp4).")
MinConfOpt = typer.Option(0.0, "--min-conf", help="Drop detections below this confidence.")
RadiometryOpt = typer.Option(
    None,
    "--radiometry",
    metavar="lepton|lepton:RES_K|linear:GAIN,OFFSET",
    help="16-bit frames are raw counts of this model: convert them to °C first (Lepton "
    "TLinear, or °C = GAIN·counts + OFFSET); recordings carry their own.",
)


@dataclass
class DetectionRun:
    """Detections per 1-based frame number, and what was read."""

    frames: FrameSequence
    detections: dict[int, Detections] = field(default_factory=dict)
    frame_rate: float = DEFAULT_FRAME_RATE
    frame_rate_source: str = "default"
    last_number: int = 0


def detect_frames(
    inputs: list[str],
    *,
    detector: str,
    model: Path | None,
    conf: float,
    camera: str | None,
    unknown_palette: str,
    frame_rate: float | None,
    min_conf: float,
    overlay: Path | None,
    console: Console,
    radiometry: str | None = None,
    on_frame: Callable[[int, np.ndarray, Detections], Detections] | None = None,
) -> DetectionRun:
    """Read the frames, detect in each, optionally write the overlay; report skipped frames.

    ``on_frame(number, image, detections) -> detections`` may replace each frame's boxes
    (``track`` uses it to draw tracked boxes in the overlay).
    """
    if unknown_palette not in ("skip", "luma"):
        raise InvalidInputError(f"--unknown-palette is 'skip' or 'luma', got {unknown_palette!r}")
    if min_conf < 0 or min_conf > 1:
        raise InvalidInputError(f"--min-conf must be in [0, 1], got {min_conf}")
    if frame_rate is not None and not frame_rate > 0:
        raise InvalidInputError(f"--frame-rate must be > 0, got {frame_rate}")
    if overlay is not None and overlay.suffix.lower() not in (".mp4", ".avi", ".mov", ".mkv"):
        raise InvalidInputError(f"--overlay writes a video: give it a .mp4 name, got {overlay}")
    seq = open_frames(
        inputs, camera=camera, unknown_palette="luma" if unknown_palette == "luma" else "skip"
    )
    counts_model = _parse_radiometry(radiometry)
    run_detector = FrameDetector(detector, model=model, conf_threshold=conf)
    run = DetectionRun(seq)
    if frame_rate is not None:
        run.frame_rate, run.frame_rate_source = float(frame_rate), "--frame-rate"
    elif seq.frame_rate is not None:
        run.frame_rate, run.frame_rate_source = seq.frame_rate, seq.kind
    if overlay is not None:
        overlay.parent.mkdir(parents=True, exist_ok=True)
    writer = None if overlay is None else VideoWriter(overlay, run.frame_rate)
    columns = (
        TextColumn("[progress.description]{task.description}"), BarColumn(),
        MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
    )  # fmt: skip
    try:
        with Progress(*columns, console=console, transient=True) as bar:
            task = bar.add_task(f"detecting ({detector})", total=seq.total)
            for frame in seq:
                image = frame.image
                if counts_model is not None and image.dtype == np.uint16:
                    image = counts_model.celsius_from_counts(image)
                dets = run_detector(image)
                if min_conf > 0 and len(dets):
                    dets = dets[dets.confidence >= min_conf]
                if on_frame is not None:
                    dets = on_frame(frame.number, image, dets)
                run.detections[frame.number] = dets
                run.last_number = max(run.last_number, frame.number)
                if writer is not None:
                    writer.write(render_panorama(colorize(image), dets, thickness=1))
                bar.update(task, completed=seq.used + sum(seq.skipped.values()))
    finally:
        if writer is not None:
            writer.close()
    if seq.used == 0:
        raise nothing_readable_error(seq, ", ".join(inputs))
    conversions = describe_conversions(seq.infos)
    if conversions is not None:
        console.print(f"note: {conversions}", highlight=False, markup=False, soft_wrap=True)
    report_skipped(seq, console)
    return run


def report_skipped(seq: FrameSequence, console: Console) -> None:
    """One warning line per skip reason: count, what it means, the first example."""
    for reason, n in seq.skipped.most_common():
        console.print(
            f"[yellow]skipped {n} frame{'s' if n != 1 else ''}:[/] "
            f"{SKIP_REASONS.get(reason, reason)} (first: {seq.examples[reason]})",
            highlight=False,
            soft_wrap=True,
        )


def detect(
    inputs: list[str] = InputsArg,
    output: Path = typer.Option(..., "-o", "--output", help="MOTChallenge det.txt to write."),
    detector: str = DetectorOpt,
    model: Path | None = ModelOpt,
    conf: float = ConfOpt,
    min_conf: float = MinConfOpt,
    camera: str | None = CameraOpt,
    unknown_palette: str = PaletteOpt,
    radiometry: str | None = RadiometryOpt,
    frame_rate: float | None = typer.Option(
        None, "--frame-rate", help="Frames per second (default: the video's / recording's)."
    ),
    overlay: Path | None = OverlayOpt,
) -> None:
    """Detect people in one camera's frames and write a MOTChallenge det.txt (1-based frames).

    Frames that cannot be used (truncated files, a size change, false colour in no known
    palette, transparent PNGs, R-JPEGs without thermal data, NUC frames of a recording) are
    skipped and counted by reason.
    """
    console = Console(stderr=True)
    run = detect_frames(
        inputs, detector=detector, model=model, conf=conf, camera=camera,
        unknown_palette=unknown_palette, frame_rate=frame_rate, min_conf=min_conf,
        overlay=overlay, console=console, radiometry=radiometry,
    )  # fmt: skip
    lines = write_mot(output, run.detections)
    seq = run.frames
    console.print(
        f"{seq.used} frames ({seq.kind}, {run.frame_rate:.3g} fps from {run.frame_rate_source})"
        f" -> {lines} detections written to {output}"
        + (f"; overlay {overlay}" if overlay is not None else ""),
        highlight=False,
        soft_wrap=True,
    )


def register(app: typer.Typer) -> None:
    """Add ``detect`` to the application."""
    app.command("detect")(detect)
