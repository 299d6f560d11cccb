"""``thermokit pano``: stitch a rig recording into a 360° panorama video."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress

from thermokit._errors import InvalidInputError
from thermokit.camera import load_rig
from thermokit.io import Recording
from thermokit.pano import DEFAULT_PROJECTION_RADIUS_M, RadiometricEqualizer, Stitcher
from thermokit.thermal import PALETTES, agc, apply_palette
from thermokit.viz import VideoWriter, render_panorama


def _frame_period_s(recording: Recording) -> float:
    times = np.array([f.timestamp_s for f in recording.frames(recording.camera_ids[0])])
    if len(times) < 2:
        return 1.0 / 27.0
    return float(np.median(np.diff(times)))


def register(app: typer.Typer) -> None:
    @app.command("pano")
    def pano(
        recording: Annotated[Path, typer.Argument(help="Recording folder (recording.yaml).")],
        rig_path: Annotated[Path, typer.Option("--rig", help="Rig calibration file (YAML).")],
        output: Annotated[Path, typer.Option("-o", "--output", help="Output video (.mp4).")],
        palette: Annotated[
            str, typer.Option("--palette", help=f"Palette: {', '.join(PALETTES)}.")
        ] = "ironbow",
        equalize: Annotated[
            bool,
            typer.Option(
                "--equalize",
                help="Per-camera 8-bit AGC, then gain/offset equalisation across the seams "
                "(default: one AGC over the °C panorama).",
            ),
        ] = False,
        width: Annotated[
            int | None, typer.Option("--width", help="Panorama width, px (default: cameras').")
        ] = None,
        radius_m: Annotated[
            float,
            typer.Option("--radius", help="Projection cylinder radius, metres (0 = infinity)."),
        ] = DEFAULT_PROJECTION_RADIUS_M,
        fps: Annotated[
            float | None, typer.Option("--fps", help="Video rate (default: the recording's).")
        ] = None,
        max_frames: Annotated[
            int | None, typer.Option("--max-frames", help="Stop after this many panoramas.")
        ] = None,
    ) -> None:
        """Stitch every frame set of RECORDING into a 360° panorama video."""
        if palette not in PALETTES:
            raise InvalidInputError(
                f"unknown palette {palette!r}: choose one of {', '.join(PALETTES)}"
            )
        console = Console()
        rec = Recording.open(recording)
        rig = load_rig(rig_path, what="--rig")
        missing = [c for c in rig.names if c not in rec.camera_ids]
        if missing:
            raise InvalidInputError(
                f"rig cameras {missing} are not in the recording ({', '.join(rec.camera_ids)}): "
                "is the rig file for this recording?"
            )
        stitcher = Stitcher(rig, width_px=width, projection_radius_m=radius_m or None)
        equalizer = RadiometricEqualizer(stitcher, smoothing=0.8) if equalize else None
        period_s = _frame_period_s(rec)
        w, h = stitcher.camera.resolution_wh
        before, after, count = [], [], 0
        with (
            VideoWriter(output, fps or 1.0 / period_s) as video,
            Progress(console=console, transient=True) as progress,
        ):
            task = progress.add_task("stitching", total=max_frames)
            for frame_set in rec.frame_sets(0.5 * period_s):
                if max_frames is not None and count >= max_frames:
                    break
                if equalizer is not None:
                    frames8 = {
                        c: (None if f is None else agc(f.celsius(), "percentile"))
                        for c, f in frame_set.frames.items()
                        if c in stitcher.names
                    }
                    frames8 = equalizer(frames8)
                    if equalizer.last is not None and np.isfinite(equalizer.last.seam_mad_after):
                        before.append(equalizer.last.seam_mad_before)
                        after.append(equalizer.seam_difference(frames8))
                    pano_img = stitcher.compose(frames8)
                    image8 = pano_img.image
                else:
                    frames = {c: f for c, f in frame_set.frames.items() if c in stitcher.names}
                    pano_img = stitcher.compose(frames)
                    valid = pano_img.valid_mask
                    celsius = np.where(valid, pano_img.image, np.nan).astype(np.float32)
                    image8 = agc(celsius, "percentile")
                rgb = apply_palette(image8, palette)
                video.write(render_panorama(rgb, invalid_mask=~pano_img.valid_mask))
                count += 1
                progress.advance(task)
        if count == 0:
            raise InvalidInputError(f"{recording} has no frame sets to stitch")
        console.print(f"{count} panoramas {w}×{h} → {output} ({stitcher})")
        if before:
            console.print(
                f"seam mean |Δ| (8-bit AGC levels): {np.mean(before):.2f} without, "
                f"{np.mean(after):.2f} with equalisation"
            )
