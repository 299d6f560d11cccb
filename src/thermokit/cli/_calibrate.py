"""``thermokit calibrate``: camera intrinsics from board images, rig extrinsics from a recording."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.boards import BoardSpec
from thermokit.calib import (
    IntrinsicsPrior,
    RigResult,
    calibrate_rig,
    detect_instants,
    load_intrinsics,
)
from thermokit.calib._detection import Rejection
from thermokit.calib._report import write_report
from thermokit.camera import PinholeCamera
from thermokit.io import (
    SKIP_REASONS,
    Recording,
    describe_conversions,
    nothing_readable_error,
    open_frames,
)
from thermokit.thermal import ThermalFrame

if TYPE_CHECKING:
    from thermokit.calib._intrinsics_result import IntrinsicsResult

calibrate_app = typer.Typer(
    help="Calibrate camera intrinsics (board images) and rig extrinsics (a recording).",
    no_args_is_help=True,
)

BoardOpt = Annotated[str, typer.Option("--board", help="board spec KIND:COLSxROWS:PITCH or "
                                       "charuco:COLSxROWS:SQUARE:MARKER:DICT")]  # fmt: skip
ReportOpt = Annotated[
    Path | None, typer.Option("--report", help="write summary.md and plots into this folder")
]
ModelOpt = Annotated[str, typer.Option("--model", help="radtan5, rational8 or fisheye")]
FixOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--fix",
        help="hold a distortion term of the model at zero (repeatable): radtan5 k1 k2 "
        "p1 p2 k3, rational8 also k4 k5 k6, fisheye k1…k4; p1 and p2 go together",
    ),
]
CircleBiasOpt = Annotated[
    bool,
    typer.Option(
        help="circle boards: correct each measured centre for the perspective and lens bias "
        "of a flat disk (up to ~2 px on close, tilted views at the image edge); turn it off "
        "for features that are not flat disks"
    ),
]

PolarityOpt = Annotated[
    str,
    typer.Option(
        "--polarity",
        help="auto (try both), normal (features as they are in the image) or inverted "
        "(e.g. cool circles on a warm board seen in white-hot)",
    ),
]


@contextmanager
def _progress(console: Console, label: str) -> Iterator[Callable[[int, int], None]]:
    with Progress(
        TextColumn(label), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=console, transient=True,
    ) as bar:  # fmt: skip
        task = bar.add_task(label, total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


def _is_recording(path: Path) -> bool:
    return path.is_dir() and (path / "recording.yaml").is_file()


def _gather_images(
    items: list[str], camera: str | None
) -> tuple[list[np.ndarray | ThermalFrame], list[str]]:
    """Files, globs, folders of images or one recording folder (with ``--camera``).

    Read through :func:`thermokit.io.open_frames` like ``thermokit detect``: unreadable and
    NUC frames are skipped, counted and reported; a recording's frames keep their raw counts.
    """
    seq = open_frames(items, camera=camera, celsius=False)
    images: list[np.ndarray | ThermalFrame] = []
    names: list[str] = []
    for frame in seq:
        images.append(frame.image)
        names.append(frame.name)
    if not images:
        raise nothing_readable_error(seq, ", ".join(items))
    console = Console()
    conversions = describe_conversions(seq.infos)
    if conversions is not None:
        console.print(conversions, highlight=False, markup=False)
    for reason, n in seq.skipped.most_common():
        console.print(
            f"[yellow]skipped {n} image{'s' if n != 1 else ''}:[/] "
            f"{SKIP_REASONS.get(reason, reason)} (first: {seq.examples[reason]})",
            highlight=False,
            soft_wrap=True,
        )
    return images, names


def _fmt_sigma(value: float, sigma: float) -> str:
    return f"{value:.2f} ± {sigma:.2f}"


def _intrinsics_table(results: dict[str, IntrinsicsResult]) -> Table:
    """The figures per camera; the warnings, full sentences, follow as a list (:func:`_warn`)."""
    table = Table(title="intrinsics")
    for col in ("camera", "model", "RMS px", "views used / rejected", "fx, fy px", "cx, cy px"):
        table.add_column(col, overflow="fold")
    for cid, r in results.items():
        c, s = r.camera, r.std
        table.add_row(
            cid, r.model, f"{r.rms_px:.3f}", f"{len(r.views)} / {len(r.rejected)}",
            f"{_fmt_sigma(c.fx, s['fx'])},\n{_fmt_sigma(c.fy, s['fy'])}",
            f"{_fmt_sigma(c.cx, s['cx'])},\n{_fmt_sigma(c.cy, s['cy'])}",
        )  # fmt: skip
    return table


def _warn(console: Console, warnings: Sequence[str], who: str = "") -> None:
    """One line per warning, wrapped at the console width (not a table column's)."""
    for w in warnings:
        console.print(f"[yellow]warning:[/] {escape(who + ': ' if who else '')}{escape(w)}",
                      highlight=False)  # fmt: skip


def _rejections(console: Console, rejected: Sequence[Rejection], n_frames: int, what: str) -> None:
    """How many frames were rejected, one line per reason with its count (most common first)."""
    if not rejected:
        return
    console.print(f"rejected {len(rejected)} of {n_frames} {what}:", highlight=False)
    for why, n in Counter(r.kind for r in rejected).most_common():
        console.print(f"  {n:>4} × {why}", highlight=False, markup=False)


def _rig_table(result: RigResult) -> Table:
    table = Table(title="rig extrinsics (rig frame = reference camera frame)")
    for col in ("camera", "views", "RMS px", "heading °", "position m"):
        table.add_column(col)
    heading = result.heading_deg()
    for c in result.rig.names:
        pos = result.rig.rig_from_cam[c][:3, 3]
        table.add_row(
            c, str(result.per_camera_views.get(c, 0)),
            f"{result.per_camera_rms_px.get(c, float('nan')):.3f}", f"{heading[c]:.2f}",
            " ".join(f"{v:+.4f}" for v in pos),
        )  # fmt: skip
    return table


def _load_intrinsics(
    spec: str, camera_ids: list[str]
) -> tuple[dict[str, PinholeCamera], dict[str, IntrinsicsPrior]]:
    """The cameras in ``spec``, and the priors of those whose file holds the intrinsics' covariance.

    ``spec`` is a folder with ``<camera_id>.yaml`` files, or comma-separated files named by
    camera.
    """
    path = Path(spec)
    files = (
        {c: path / f"{c}.yaml" for c in camera_ids}
        if path.is_dir()
        else {Path(p).stem: Path(p) for p in spec.split(",")}
    )
    cameras, priors = {}, {}
    for cid in camera_ids:
        if cid not in files or not files[cid].is_file():
            raise ThermokitIOError(
                f"no intrinsics for {cid}: expected {files.get(cid, path / f'{cid}.yaml')}"
            )
        cameras[cid], prior = load_intrinsics(files[cid])
        if prior is not None:
            priors[cid] = prior
    return cameras, priors


@calibrate_app.command("intrinsics")
def intrinsics(
    images: Annotated[list[str], typer.Argument(help="image files, globs, or a recording")],
    board: BoardOpt,
    output: Annotated[Path, typer.Option("-o", "--output", help="calibration YAML to write")],
    model: ModelOpt = "radtan5",
    camera: Annotated[str | None, typer.Option("--camera", help="camera id in a recording")] = None,
    report: ReportOpt = None,
    workers: Annotated[int, typer.Option(help="detection threads")] = 2,
    circle_bias: CircleBiasOpt = True,
    polarity: PolarityOpt = "auto",
    fix: FixOpt = None,
) -> None:
    """Calibrate one camera's intrinsics from images of a board."""
    from thermokit.calib._intrinsics import calibrate_intrinsics, check_fix

    console = Console()
    spec = BoardSpec.parse(board)
    check_fix(model, fix or ())  # before reading and detecting
    frames, names = _gather_images(images, camera)
    with _progress(console, f"detecting {spec}") as update:
        result = calibrate_intrinsics(
            frames, spec, model, names=names, workers=workers, progress=update,
            circle_bias=circle_bias, polarity=polarity, fix=tuple(fix or ()),
        )  # fmt: skip
    result.save(output, camera_id=camera)
    _rejections(console, result.rejected, len(frames), "views")
    console.print(_intrinsics_table({camera or "camera": result}))
    _warn(console, result.warnings)
    if report is not None:
        write_report(result, report)
        console.print(f"report: {report / 'summary.md'}")
    console.print(f"wrote {output}")


@calibrate_app.command("rig")
def rig(
    recording: Annotated[Path, typer.Argument(help="recording folder with board views")],
    board: BoardOpt,
    output: Annotated[Path, typer.Option("-o", "--output", help="rig YAML to write")],
    intrinsics_spec: Annotated[
        str | None,
        typer.Option(
            "--intrinsics",
            help="folder of <camera_id>.yaml, or comma-separated files (refined with the rig "
            "under the covariance they hold, unless --fixed-intrinsics)",
        ),
    ] = None,
    model: ModelOpt = "radtan5",
    reference: Annotated[str, typer.Option(help="camera whose frame is the rig frame")] = "cam0",
    report: ReportOpt = None,
    workers: Annotated[int, typer.Option(help="detection threads")] = 2,
    fixed_intrinsics: Annotated[
        bool,
        typer.Option(
            help="keep the per-camera intrinsics fixed in the joint step (default: "
            "refine them with the rig under their own uncertainty)"
        ),
    ] = False,
    circle_bias: CircleBiasOpt = True,
    polarity: PolarityOpt = "auto",
    fix: FixOpt = None,
) -> None:
    """Calibrate a rig: per-camera intrinsics, then all camera poses jointly.

    The intrinsics come from the recording unless --intrinsics; the joint step refines them
    under their own uncertainty (files from `thermokit calibrate intrinsics` keep it) unless
    --fixed-intrinsics. --fix holds distortion terms at zero in the per-camera step, and the
    joint step keeps them there.
    """
    from thermokit.calib._intrinsics import calibrate_detections, check_fix

    console = Console()
    spec = BoardSpec.parse(board)
    check_fix(model, fix or ())  # before reading and detecting
    if fix and intrinsics_spec is not None:
        raise InvalidInputError(
            "--fix applies to intrinsics calibrated from the recording; with --intrinsics, "
            "calibrate the cameras with `thermokit calibrate intrinsics --fix TERM` instead "
            "(the rig keeps the terms those files hold fixed)"
        )
    if not _is_recording(recording):
        raise ThermokitIOError(f"{recording} is not a recording folder (no recording.yaml)")
    rec = Recording.open(recording)
    with _progress(console, f"detecting {spec}") as update:
        instants, rejected = detect_instants(rec, spec, polarity=polarity, workers=workers,
                                             progress=update)  # fmt: skip
    n_frames = sum(len(v) for v in instants) + len(rejected)
    _rejections(console, rejected, n_frames, "camera frames")
    prior: dict = {}  # intrinsics refined with the rig, under their own covariance
    if intrinsics_spec is not None:
        cameras, saved = _load_intrinsics(intrinsics_spec, rec.camera_ids)
        if not fixed_intrinsics:
            prior = saved
        fixed = [c for c in rec.camera_ids if c not in prior]
        if prior:
            console.print(f"intrinsics from {intrinsics_spec}: refined with the rig under "
                          f"their saved covariance: {', '.join(prior)}")  # fmt: skip
        if fixed:
            why = "--fixed-intrinsics" if fixed_intrinsics else "no covariance in the file"
            console.print(f"intrinsics from {intrinsics_spec}: fixed ({why}): {', '.join(fixed)}")
    else:
        results = {}
        for cid in rec.camera_ids:
            views = [v[cid] for v in instants if cid in v]
            mine = [r for r in rejected if r.source.startswith(f"{cid}/")]
            results[cid] = calibrate_detections(views, model, rejected=mine,
                                                circle_bias=circle_bias,
                                                fix=tuple(fix or ()))  # fmt: skip
        if not fixed_intrinsics:
            prior = {c: r for c, r in results.items() if r.covariance is not None}
        cameras = {cid: r.camera for cid, r in results.items()}
        console.print(_intrinsics_table(results))
        for cid, r in results.items():
            _warn(console, r.warnings, cid)
        if report is not None:
            for cid, r in results.items():
                write_report(r, report / cid)
                r.save(report / f"{cid}.yaml", camera_id=cid)
    result = calibrate_rig(instants, spec, cameras, reference, intrinsics=prior or None,
                           circle_bias=circle_bias)  # fmt: skip
    result.save(output)
    console.print(_rig_table(result))

    def deg(v: float | None) -> str:
        return "n/a" if v is None else f"{np.rad2deg(v):.3f}°"

    console.print(
        f"RMS {result.rms_px:.3f} px over {result.instants} instants; loop closure "
        f"{deg(result.loop_closure_before_rad)} (pairwise) → "
        f"{deg(result.loop_closure_after_rad)} (joint)"
    )
    _warn(console, result.warnings)
    if report is not None:
        write_report(result, report)
        console.print(f"report: {report / 'summary.md'}")
    console.print(f"wrote {output}")


def register(app: typer.Typer) -> None:
    """Add ``thermokit calibrate intrinsics|rig``."""
    app.add_typer(calibrate_app, name="calibrate")
