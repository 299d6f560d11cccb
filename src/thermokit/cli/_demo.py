"""``thermokit demo``: v0 — simulate a short blindspot drive and show the four cameras.

Writes ``recording/`` (the simulated recording with ground truth), ``contact_sheet.png``
(6 instants × 4 cameras, ironbow) and ``cameras.mp4`` (the four views side by side).
A later version runs the full pipeline on it.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

from thermokit._errors import ThermokitIOError
from thermokit.io import write_image
from thermokit.sim import SimFrame, build_scenario, run
from thermokit.thermal import apply_palette

_SHEET_ROWS = 6


def _label(rgb: np.ndarray, text: str) -> np.ndarray:
    out = np.ascontiguousarray(rgb)
    cv2.putText(out, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                cv2.LINE_AA)  # fmt: skip
    return out


def demo(
    out: Path = typer.Option(Path("demo_out"), "--out", "-o", help="output folder"),
    seed: int = typer.Option(0, help="random seed"),
    duration: float = typer.Option(10.0, help="seconds of the blindspot drive"),
) -> None:
    """Render a short blindspot scenario; write the recording, a contact sheet and an MP4."""
    console = Console()
    start = time.perf_counter()
    scenario = build_scenario("blindspot", seed=seed, duration_s=duration)
    names = scenario.rig.names
    w, h = scenario.rig[names[0]].resolution_wh
    out.mkdir(parents=True, exist_ok=True)
    video_path = out / "cameras.mp4"
    writer = cv2.VideoWriter(str(video_path), cv2.VideoWriter_fourcc(*"mp4v"), 27.0,
                             (w * len(names), h))  # fmt: skip
    if not writer.isOpened():
        raise ThermokitIOError(f"cannot open {video_path} for writing (OpenCV mp4v encoder)")
    latest: dict[str, np.ndarray] = {}
    fresh: set[str] = set()
    sheet_times = np.linspace(0.5, duration - 0.5, _SHEET_ROWS)
    sheet: dict[tuple[int, str], tuple[float, np.ndarray]] = {}

    def on_frame(frame: SimFrame) -> None:
        cid, t = frame.camera_id, frame.timing.capture_s
        rgb = apply_palette(frame.output.agc_u8, "ironbow")
        tag = f"{cid}  t={t:5.2f}s" + ("  NUC" if frame.timing.nuc else "")
        latest[cid] = _label(rgb.copy(), tag)
        fresh.add(cid)
        row = int(np.argmin(np.abs(sheet_times - t)))
        dt = abs(float(sheet_times[row]) - t)
        if (row, cid) not in sheet or dt < sheet[(row, cid)][0]:
            sheet[(row, cid)] = (dt, latest[cid])
        if len(fresh) == len(names) and len(latest) == len(names):
            strip = np.concatenate([latest[c] for c in names], axis=1)
            writer.write(cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))
            fresh.clear()

    with Progress(
        "[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
        TimeRemainingColumn(), console=console, transient=True,
    ) as bar:  # fmt: skip
        task = bar.add_task("rendering the blindspot drive", total=scenario.frame_count())
        try:
            rec = run(
                scenario, out / "recording", overwrite=True, on_frame=on_frame,
                progress=lambda done, total: bar.update(task, completed=done),
            )  # fmt: skip
        finally:
            writer.release()
    blank = np.zeros((h, w, 3), np.uint8)
    rows = [np.concatenate([sheet.get((r, c), (0.0, blank))[1] for c in names], axis=1)
            for r in range(_SHEET_ROWS)]  # fmt: skip
    sheet_path = write_image(out / "contact_sheet.png", np.concatenate(rows, axis=0))
    elapsed = time.perf_counter() - start
    console.print(f"[bold]demo[/] {len(rec)} frames of {', '.join(names)} in {elapsed:.1f} s")
    console.print(f"  recording      {out / 'recording'}")
    console.print(f"  contact sheet  {sheet_path}")
    console.print(f"  video          {video_path}")


def register(app: typer.Typer) -> None:
    app.command("demo")(demo)
