"""``thermokit calibrate time`` and ``thermokit calibrate thermal-depth`` (lines method)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
import yaml
from rich.console import Console

from thermokit._errors import CalibrationError, InvalidInputError, ThermokitIOError
from thermokit.calib import (
    BlobTrack,
    Dejittered,
    calibrate_from_lines,
    dejitter_timestamps,
    depth_lines,
    estimate_time_offset,
    thermal_lines,
    track_blob,
)
from thermokit.calib._temporal import MIN_TRACK_FRAMES
from thermokit.camera import (
    PinholeCamera,
    load,
    load_transform,
    save_transform,
    undistortion_maps,
)
from thermokit.io import Recording

TIME_FORMAT = "thermokit-time-calibration"
TIME_SCHEMA_VERSION = 1


def _check_cameras(rec: Recording, wanted: dict[str, str]) -> None:
    for option, cid in wanted.items():
        if cid not in rec.camera_ids:
            raise InvalidInputError(
                f"{rec.folder} has no camera {cid!r} (cameras: {', '.join(rec.camera_ids)}): "
                f"set {option} to one of them"
            )


def _stream(
    rec: Recording, camera_id: str, option: str, dejitter: bool, background: str, console: Console
) -> tuple[BlobTrack, Dejittered | None, int]:
    idx, ts, nuc = rec.index(camera_id)
    if len(idx) < MIN_TRACK_FRAMES:
        raise InvalidInputError(
            f"camera {camera_id!r} has {len(idx)} frames (need ≥ {MIN_TRACK_FRAMES}): record "
            f"longer or set {option} to a camera with more frames"
        )
    dj = None
    times = dict(zip(idx.tolist(), ts.tolist(), strict=True))
    if dejitter:
        dj = dejitter_timestamps(ts, idx)
        times = dict(zip(idx.tolist(), dj.timestamps_s.tolist(), strict=True))
    skip_nuc = {int(i) for i in idx[nuc]}

    def frames() -> Any:
        for f in rec.images(camera_id):
            if f.frame_index in skip_nuc:  # a frozen image during a shutter: no new position
                continue
            yield times[f.frame_index], f.image

    track = track_blob(frames, background=background)
    if len(track) < MIN_TRACK_FRAMES:
        raise CalibrationError(
            f"the target was found in {len(track)} of {track.frames} frames of {camera_id!r} "
            f"({', '.join(f'{k}: {v}' for k, v in track.reasons.items()) or 'none'}): check "
            f"that {option} names a camera that sees the hot / bright target, or try "
            "--background none for a moving camera"
        )
    return track, dj, len(skip_nuc)


def time(
    recording: Annotated[Path, typer.Argument(help="recording folder")],
    output: Annotated[Path, typer.Option("-o", "--output", help="time.yaml to write")],
    thermal: Annotated[str, typer.Option("--thermal", help="camera to correct")] = "thermal",
    reference: Annotated[str, typer.Option("--reference", help="reference camera")] = "rgb",
    max_offset: Annotated[
        float, typer.Option("--max-offset", help="search the offset within ±this, seconds")
    ] = 0.5,
    background: Annotated[
        str,
        typer.Option(
            "--background",
            help="median: subtract each camera's static scene (still cameras); none: moving",
        ),
    ] = "median",
    dejitter: Annotated[
        bool, typer.Option(help="de-jitter each stream's timestamps (convex hull) first")
    ] = True,
) -> None:
    """Time offset between two cameras from a hot, bright target moved by hand."""
    from thermokit.calib._temporal_plot import plot_time_alignment

    console = Console()
    rec = Recording.open(recording)
    _check_cameras(rec, {"--thermal": thermal, "--reference": reference})
    if thermal == reference:
        raise InvalidInputError("--thermal and --reference name the same camera: pick two")
    tr_a, dj_a, nuc_a = _stream(rec, thermal, "--thermal", dejitter, background, console)
    tr_b, dj_b, nuc_b = _stream(rec, reference, "--reference", dejitter, background, console)
    try:
        res = estimate_time_offset(tr_a, tr_b, max_offset_s=max_offset)
    except CalibrationError as exc:
        raise CalibrationError(str(exc).replace("max_offset_s", "--max-offset")) from None

    def stream_doc(cid: str, tr: BlobTrack, dj: Dejittered | None, nuc: int) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "frames": int(tr.frames),
            "blob_frames": len(tr),
            "skipped": {k: int(v) for k, v in tr.reasons.items()},
            "nuc_skipped": nuc,
        }
        if dj is not None:
            doc["dejitter"] = {
                "period_s": dj.period_s, "period_sigma_s": dj.period_sigma_s,
                "offset_s": dj.offset_s, "offset_sigma_s": dj.offset_sigma_s,
                "dropped_frames": dj.dropped,
                "median_delay_s": float(np.median(dj.delay_s)),
            }  # fmt: skip
        return doc

    doc = {
        "format": TIME_FORMAT,
        "schema_version": TIME_SCHEMA_VERSION,
        "reference": reference,
        "camera": thermal,
        "timestamps": "dejittered" if dejitter else "as recorded",
        "offset_s": res.offset_s,
        "offset_sigma_s": res.sigma_s,
        "peak_correlation": res.peak_correlation,
        "second_peak_ratio": res.second_peak_ratio,
        "misfit": res.misfit,
        "overlap_s": res.overlap_s,
        "streams": {
            thermal: stream_doc(thermal, tr_a, dj_a, nuc_a),
            reference: stream_doc(reference, tr_b, dj_b, nuc_b),
        },
        "warnings": list(res.warnings),
    }
    output.parent.mkdir(parents=True, exist_ok=True)
    try:
        output.write_text(
            "# t_reference = t_camera + offset_s (same instant; timestamps as named)\n"
            + yaml.safe_dump(doc, sort_keys=False),
            encoding="utf-8",
        )
    except OSError as exc:
        raise ThermokitIOError(f"cannot write {output}: {exc}") from exc
    png = plot_time_alignment(
        res, tr_a, tr_b, output.with_suffix(".png"), names=(thermal, reference)
    )
    console.print(
        f"{thermal} → {reference}: offset {res.offset_s * 1e3:+.3f} ± {res.sigma_s * 1e3:.3f} ms "
        f"(peak correlation {res.peak_correlation:.3f}, {res.outliers} outlier frames)"
    )
    for cid, dj in ((thermal, dj_a), (reference, dj_b)):
        if dj is not None:
            console.print(
                f"  {cid}: period {dj.period_s * 1e3:.4f} ± {dj.period_sigma_s * 1e3:.4f} ms "
                f"({dj.rate_hz:.3f} Hz), {dj.dropped} dropped frames"
            )
    for cid, tr in ((thermal, tr_a), (reference, tr_b)):
        if tr.skipped:
            console.print(f"  {cid}: target not found in {tr.skipped} of {tr.frames} frames")
    for w in res.warnings:
        console.print(f"[yellow]warning:[/] {w}")
    console.print(f"wrote {output} and {png}")


def _thermal_on_reference_clock(
    path: Path, thermal: str, idx: np.ndarray, ts: np.ndarray
) -> np.ndarray:
    """Thermal timestamps de-jittered (as ``time.yaml`` was measured) plus its offset."""
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ThermokitIOError(f"cannot read --time {path}: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != TIME_FORMAT:
        raise ThermokitIOError(f"--time {path} is not a time.yaml of `thermokit calibrate time`")
    if doc.get("camera") != thermal:
        raise InvalidInputError(
            f"--time {path} calibrates camera {doc.get('camera')!r}, not {thermal!r}: pass the "
            "time.yaml of this thermal camera or change --thermal"
        )
    dj = doc.get("streams", {}).get(thermal, {}).get("dejitter")
    base = ts
    if doc.get("timestamps") == "dejittered" and dj:
        base = float(dj["offset_s"]) + float(dj["period_s"]) * idx.astype(np.float64)
    return np.asarray(base + float(doc["offset_s"]), dtype=np.float64)


def _camera(
    path: Path | None, rec: Recording, cid: str, option: str, console: Console
) -> PinholeCamera:
    candidates = [path] if path is not None else []
    ref = rec.config.get("calibration", {}).get(cid)
    if path is None and ref:
        candidates.append(rec.folder / ref)
    truth = rec.folder / "groundtruth" / "cameras" / f"{cid}.yaml"
    if not candidates and truth.is_file():  # a simulated recording: say so, loudly
        console.print(
            f"[yellow]note:[/] {option} not given: using the simulator's true intrinsics {truth}"
        )
        candidates.append(truth)
    for p in candidates:
        cam = load(p)
        if not isinstance(cam, PinholeCamera):
            raise ThermokitIOError(f"{p} is not a pinhole camera calibration: set {option}")
        return cam
    raise ThermokitIOError(
        f"no calibration for camera {cid!r} (none referenced in recording.yaml, no "
        f"groundtruth/cameras/{cid}.yaml): pass {option} CAMERA.yaml (intrinsics, e.g. from "
        "thermokit calibrate intrinsics)"
    )


def thermal_depth(
    recording: Annotated[Path, typer.Argument(help="recording folder")],
    output: Annotated[Path, typer.Option("-o", "--output", help="extrinsics YAML to write")],
    method: Annotated[
        str, typer.Option("--method", help="lines (natural edges) or board (the bulb board)")
    ] = "lines",
    board: Annotated[
        str, typer.Option("--board", help="board method: the bulb board KIND:COLSxROWS:PITCH")
    ] = "circles:5x6:50mm",
    bbox: Annotated[
        str | None,
        typer.Option("--bbox", help="board method: x0,y0,z0,x1,y1,z1 box (depth frame, m)"),
    ] = None,
    thermal: Annotated[str, typer.Option("--thermal", help="thermal camera id")] = "thermal",
    depth: Annotated[str, typer.Option("--depth", help="depth camera id")] = "depth",
    thermal_camera: Annotated[
        Path | None, typer.Option("--thermal-camera", help="thermal intrinsics YAML")
    ] = None,
    depth_camera: Annotated[
        Path | None, typer.Option("--depth-camera", help="depth intrinsics YAML")
    ] = None,
    initial: Annotated[
        Path | None,
        typer.Option("--initial", help="transform YAML with a guess of thermal_from_depth"),
    ] = None,
    frames: Annotated[int, typer.Option("--frames", help="frame pairs to use, spread")] = 8,
    pair_distance: Annotated[
        float, typer.Option("--pair-distance", help="pairing gate around the guess, pixels")
    ] = 20.0,
    max_skew: Annotated[
        float, typer.Option("--max-skew", help="largest depth/thermal time difference, s")
    ] = 0.02,
    time_file: Annotated[
        Path | None,
        typer.Option(
            "--time",
            help="time.yaml from `calibrate time` (--reference = the depth camera's clock, e.g. "
            "its colour stream): thermal frames are paired with depth on that clock",
        ),
    ] = None,
    plane_threshold: Annotated[
        float,
        typer.Option(
            "--plane-threshold", help="RANSAC plane inlier distance, m (≈ 3× depth noise)"
        ),
    ] = 0.01,
) -> None:
    """Thermal ↔ depth extrinsics from natural lines (plane intersections ↔ thermal edges)."""
    import cv2

    console = Console()
    if method == "board":
        from thermokit.cli._calibrate_projector import thermal_depth_board

        cams = (_camera(thermal_camera, rec := Recording.open(recording), thermal,
                        "--thermal-camera", console),
                _camera(depth_camera, rec, depth, "--depth-camera", console))  # fmt: skip
        return thermal_depth_board(rec, thermal, depth, *cams, output, board=board, bbox=bbox,
                                   frames=frames, max_skew=max_skew,
                                   plane_threshold=plane_threshold, console=console)  # fmt: skip
    if method != "lines":
        raise InvalidInputError(f"--method {method!r}: this build offers 'lines' and 'board'")
    if not plane_threshold > 0:
        raise InvalidInputError(f"--plane-threshold must be > 0 m, got {plane_threshold}")
    if frames < 1:
        raise InvalidInputError(f"--frames must be ≥ 1, got {frames}")
    rec = Recording.open(recording)
    _check_cameras(rec, {"--thermal": thermal, "--depth": depth})
    cam_t = _camera(thermal_camera, rec, thermal, "--thermal-camera", console)
    cam_d = _camera(depth_camera, rec, depth, "--depth-camera", console)
    guess = np.eye(4) if initial is None else load_transform(initial)
    idx_t, ts_t, nuc_t = rec.index(thermal)
    idx_d, ts_d, _ = rec.index(depth)
    if len(ts_t) == 0 or len(ts_d) == 0:
        raise InvalidInputError("a camera has no frames: check --thermal / --depth")
    if time_file is not None:
        ts_t = _thermal_on_reference_clock(time_file, thermal, idx_t, ts_t)
        order = np.argsort(ts_t, kind="stable")
        idx_t, ts_t, nuc_t = idx_t[order], ts_t[order], nuc_t[order]
    # pick frame pairs closest in time, spread over the recording
    j = np.clip(np.searchsorted(ts_d, ts_t), 1, max(len(ts_d) - 1, 1))
    j = np.where(
        np.abs(ts_d[j - 1] - ts_t) < np.abs(ts_d[np.minimum(j, len(ts_d) - 1)] - ts_t), j - 1, j
    )
    j = np.minimum(j, len(ts_d) - 1)
    skew = np.abs(ts_d[j] - ts_t)
    good = np.flatnonzero((skew <= max_skew) & ~nuc_t)
    if len(good) == 0:
        raise CalibrationError(
            f"no thermal frame has a depth frame within {max_skew} s: raise --max-skew"
        )
    chosen = good[np.linspace(0, len(good) - 1, min(frames, len(good))).round().astype(int)]
    want_t = {int(idx_t[i]) for i in chosen}
    want_d = {int(idx_d[j[i]]) for i in chosen}
    th_imgs = {f.frame_index: f.image for f in rec.images(thermal) if f.frame_index in want_t}
    d_imgs = {f.frame_index: f.image for f in rec.images(depth) if f.frame_index in want_d}
    has_distortion = cam_t.distortion.kind != "none"
    map_u, map_v = undistortion_maps(cam_t) if has_distortion else (None, None)
    seg3, seg2, skipped = [], [], 0
    for i in chosen:
        ti, di = int(idx_t[i]), int(idx_d[j[i]])
        if ti not in th_imgs or di not in d_imgs:
            skipped += 1
            continue
        img = th_imgs[ti]
        if map_u is not None and map_v is not None:
            img = cv2.remap(img, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        seg3.append(depth_lines(d_imgs[di], cam_d, threshold_m=plane_threshold))
        seg2.append(thermal_lines(img))
    console.print(
        f"{len(seg3)} frame pairs: {sum(len(s) for s in seg3)} depth lines, "
        f"{sum(len(s) for s in seg2)} thermal lines ({skipped} unreadable pairs skipped)"
    )
    result = calibrate_from_lines(seg3, seg2, cam_t.K, guess, max_distance_px=pair_distance)
    angle = float(
        np.degrees(np.arccos(np.clip((np.trace(result.thermal_from_depth[:3, :3]) - 1) / 2, -1, 1)))
    )
    save_transform(
        output, "thermal_from_depth", result.thermal_from_depth,
        metadata={
            "method": "lines", "pairs": len(result.pairs), "inliers": int(result.inliers.sum()),
            "rms_px": result.rms_px, "rotation_sigma_deg": result.rotation_sigma_deg,
            "translation_sigma_m": result.translation_sigma_m, "frames": len(seg3),
        },
    )  # fmt: skip
    console.print(
        f"thermal_from_depth: rotation {angle:.3f}° ± {result.rotation_sigma_deg:.3f}°, "
        f"translation {np.round(result.thermal_from_depth[:3, 3] * 1e3, 1)} mm "
        f"± {result.translation_sigma_m * 1e3:.1f} mm; {int(result.inliers.sum())}/"
        f"{len(result.pairs)} pairs fit, RMS {result.rms_px:.3f} px"
    )
    for w in result.warnings:
        console.print(f"[yellow]warning:[/] {w}")
    console.print(f"wrote {output}")


def register(app: typer.Typer) -> None:
    """Add ``thermokit calibrate time|thermal-depth`` to the ``calibrate`` group."""
    from thermokit.cli._calibrate import calibrate_app

    calibrate_app.command("time")(time)
    calibrate_app.command("thermal-depth")(thermal_depth)
