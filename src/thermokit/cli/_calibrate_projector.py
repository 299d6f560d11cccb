"""``thermokit calibrate projector``: Gray-code session (or 2D/3D pairs) → projector YAML."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera, load, save


def _size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise InvalidInputError(
            f"--projector-size must be WxH, e.g. 1920x1200, got {text!r}"
        ) from exc
    if w < 2 or h < 2:
        raise InvalidInputError(f"--projector-size must be at least 2x2, got {text!r}")
    return w, h


def _angle_deg(m: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(m[:3, :3]) - 1) / 2, -1, 1))))


def projector(
    recording: Annotated[
        Path | None,
        typer.Argument(
            help="recording with a projector-calibration session (the session folder, or a "
            "recording holding one in projector_calibration/, as thermokit sim workcell writes)"
        ),
    ] = None,
    output: Annotated[
        Path, typer.Option("-o", "--output", help="projector calibration YAML to write")
    ] = Path("projector.yaml"),
    pairs: Annotated[
        Path | None,
        typer.Option(
            "--pairs",
            help="CSV of projector pixel ↔ 3D point (u_px,v_px,x_m,y_m,z_m; depth-camera "
            "frame): the photo-sensor method instead of a Gray-code session",
        ),
    ] = None,
    camera: Annotated[
        Path | None,
        typer.Option(
            "--camera",
            help="the colour camera's intrinsics YAML (default: calibrated from the same views)",
        ),
    ] = None,
    projector_size: Annotated[
        str | None,
        typer.Option(
            "--projector-size",
            help="projector resolution WxH (default: the "
            "session's metadata; required with --pairs)",
        ),
    ] = None,
    board: Annotated[
        str | None,
        typer.Option(
            "--board", help="chessboard chess:COLSxROWS:PITCH (default: the session's metadata)"
        ),
    ] = None,
    camera_id: Annotated[str, typer.Option("--camera-id", help="colour camera id")] = "rgb",
    homography: Annotated[
        str, typer.Option("--homography", help="local (per corner) or global (one per view)")
    ] = "local",
    white_threshold: Annotated[
        int, typer.Option("--white-threshold", help="Gray-code bit contrast, grey levels")
    ] = 5,
    black_threshold: Annotated[
        int, typer.Option("--black-threshold", help="white − black a lit pixel needs")
    ] = 10,
    report: Annotated[
        Path | None,
        typer.Option(
            "--report", help="PNG of corners and per-view residuals (default: next to --output)"
        ),
    ] = None,
) -> None:
    """Projector intrinsics and its pose to the depth camera (an inverse pinhole)."""
    from thermokit.boards import BoardSpec
    from thermokit.calib._projector import (
        calibrate_projector,
        save_projector_calibration,
        write_projector_report,
    )
    from thermokit.calib._projector_pairs import calibrate_from_pairs, read_pairs
    from thermokit.calib._projector_session import open_session

    console = Console()
    size = _size(projector_size)
    if pairs is not None:
        if recording is not None:
            raise InvalidInputError("give a recording or --pairs, not both")
        if size is None:
            raise InvalidInputError("--pairs needs --projector-size WxH")
        uv, xyz = read_pairs(pairs)
        res = calibrate_from_pairs(uv, xyz, size)
        save(res.projector, output, camera_id="projector", metadata=res.metadata(),
             matrices={"projector_from_depth": res.projector_from_depth})  # fmt: skip
        k = res.projector.K
        console.print(
            f"{len(uv)} pairs: fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} "
            f"cy {k[1, 2]:.2f} px; RMS {res.rms_px:.3f} px (max {res.residuals_px.max():.3f})"
        )
        console.print(f"wrote {output}")
        return
    if recording is None:
        raise InvalidInputError("give a recording with a projector-calibration session, or --pairs")
    cam: PinholeCamera | None = None
    if camera is not None:
        loaded = load(camera)
        if not isinstance(loaded, PinholeCamera):
            raise InvalidInputError(f"{camera} is not a pinhole camera file")
        cam = loaded
    spec = BoardSpec.parse(board) if board is not None else None
    session = open_session(recording, camera_id=camera_id, projector_wh=size, board=spec)
    console.print(
        f"session {session.folder}: {len(session.poses)} poses × {len(session.patterns)} "
        f"captures, board {session.board}, projector {session.projector_wh[0]}x"
        f"{session.projector_wh[1]}"
    )
    result = calibrate_projector(session, camera=cam, homography=homography,
                                 white_threshold=white_threshold,
                                 black_threshold=black_threshold)  # fmt: skip
    save_projector_calibration(result, output)
    png = write_projector_report(result, report or output.with_suffix(".png"))
    table = Table(title="projector calibration", show_header=True)
    for col in ("pose", "corners", "camera RMS px", "projector RMS px"):
        table.add_column(col)
    for v in result.views:
        table.add_row(str(v.pose), str(v.corners), f"{v.camera_rms_px:.3f}",
                      f"{v.projector_rms_px:.3f}")  # fmt: skip
    console.print(table)
    k = result.projector.K
    console.print(
        f"projector fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f} px; "
        f"RMS projector {result.rms_projector_px:.3f} px, camera {result.rms_camera_px:.3f} px"
    )
    t = result.projector_from_camera
    console.print(f"projector_from_rgb: rotation {_angle_deg(t):.3f}°, translation "
                  f"{np.round(t[:3, 3] * 1e3, 1)} mm")  # fmt: skip
    if result.projector_from_depth is None:
        console.print("[yellow]warning:[/] the session names no rgb_from_depth: the file holds "
                      "projector_from_rgb only")  # fmt: skip
    for pose, reason in result.skipped:
        console.print(f"[yellow]skipped pose {pose}:[/] {reason}")
    console.print(f"{len(result.skipped)} poses skipped, {result.corners_dropped} corners not "
                  f"decoded; wrote {output} and {png}")  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add ``thermokit calibrate projector`` to the ``calibrate`` group."""
    from thermokit.cli._calibrate import calibrate_app

    calibrate_app.command("projector")(projector)


def thermal_depth_board(
    rec: Any,
    thermal: str,
    depth: str,
    cam_t: PinholeCamera,
    cam_d: PinholeCamera,
    output: Path,
    *,
    board: str,
    bbox: str | None,
    frames: int,
    max_skew: float,
    plane_threshold: float,
    console: Console,
) -> None:
    """``thermokit calibrate thermal-depth --method board``: the bulb board (plane, ICP, PnP)."""
    from thermokit.boards import BoardSpec
    from thermokit.calib._bulb_extrinsics import calibrate_bulb_extrinsics
    from thermokit.camera import save_transform

    spec = BoardSpec.parse(board)
    box = None
    if bbox is not None:
        try:
            v = [float(x) for x in bbox.split(",")]
        except ValueError as exc:
            raise InvalidInputError(
                f"--bbox must be x0,y0,z0,x1,y1,z1 metres, got {bbox!r}"
            ) from exc
        if len(v) != 6:
            raise InvalidInputError(f"--bbox must be x0,y0,z0,x1,y1,z1 metres, got {bbox!r}")
        box = ((v[0], v[1], v[2]), (v[3], v[4], v[5]))
    if frames < 1:
        raise InvalidInputError(f"--frames must be ≥ 1, got {frames}")
    idx_t, ts_t, nuc_t = rec.index(thermal)
    idx_d, ts_d, _ = rec.index(depth)
    if len(ts_t) == 0 or len(ts_d) == 0:
        raise InvalidInputError("a camera has no frames: check --thermal / --depth")
    j = np.clip(np.searchsorted(ts_d, ts_t), 0, len(ts_d) - 1)
    j0 = np.clip(j - 1, 0, len(ts_d) - 1)
    j = np.where(np.abs(ts_d[j0] - ts_t) < np.abs(ts_d[j] - ts_t), j0, j)
    good = np.flatnonzero((np.abs(ts_d[j] - ts_t) <= max_skew) & ~nuc_t)
    if len(good) == 0:
        raise InvalidInputError(f"no thermal frame has a depth frame within {max_skew} s: "
                                "raise --max-skew")  # fmt: skip
    chosen = good[np.linspace(0, len(good) - 1, min(frames, len(good))).round().astype(int)]
    want_t = {int(idx_t[i]): int(idx_d[j[i]]) for i in chosen}
    th = {f.frame_index: f.image for f in rec.images(thermal) if f.frame_index in want_t}
    dd = {f.frame_index: f.image for f in rec.images(depth) if f.frame_index in want_t.values()}
    pairs = [(ti, th[ti], dd[di]) for ti, di in want_t.items() if ti in th and di in dd]
    res = calibrate_bulb_extrinsics(pairs, cam_t, cam_d, spec, bbox_m=box,
                                    plane_threshold_m=plane_threshold)  # fmt: skip
    save_transform(output, "thermal_from_depth", res.thermal_from_depth, metadata=res.metadata())
    t = res.thermal_from_depth
    console.print(
        f"thermal_from_depth (board): rotation {_angle_deg(t):.3f}°, translation "
        f"{np.round(t[:3, 3] * 1e3, 1)} mm; {res.frames} frames, bulb RMS {res.rms_px:.3f} px "
        f"(max {res.residuals_px.max():.3f}), {res.outliers} outliers"
    )
    for b in res.boards[:3]:
        console.print(f"  board in depth: {b.inliers} points, ICP RMSE {b.fit_rmse_m * 1e3:.2f} mm,"
                      f" model covered {100 * b.model_coverage:.1f} %")  # fmt: skip
    for k, reason in res.skipped:
        console.print(f"[yellow]skipped frame {k}:[/] {reason}")
    console.print(f"{len(res.skipped)} frames skipped; wrote {output}")
