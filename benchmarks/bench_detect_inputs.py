"""``thermokit detect`` input kinds: accuracy per kind against truth, and the video-frame speed-up.

Claims:

1. Hot-spot detections are about as good from every input kind the command reads as from the
   recording's °C frames: 16-bit raw counts, ironbow PNGs (palette inverted), an ironbow MJPEG
   video and FLIR R-JPEGs. Baselines in the same run: the ironbow frames turned grey by the
   channel mean (what the calibration loader did before false-colour support) and by luma.
2. Reading false-colour frames of one sequence with the palette found in the previous frame
   (``palette_hint``) is several times faster than the full palette analysis per frame, with
   identical grey levels.

Method: simulated blindspot recordings (``thermokit.sim``, seeds 2 and 3 — not the test's
seed 1), cameras cam0 and cam2; every frame exported per kind; ``open_frames`` +
``FrameDetector("hotspot")`` as the command runs them; recall / precision against the truth
boxes of people (MOT classes 1 and 7), IoU >= 0.5, Hungarian matching per frame. Speed: median
of 7 runs over 640×512 ironbow frames (JPEG quality 90), full analysis vs hinted.
Writes ``benchmarks/results/bench_detect_inputs.json``.

Run: ``python -m benchmarks.bench_detect_inputs`` (``--quick``: one seed, one camera, 1 s).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment
from tests.io._rjpeg import write_rjpeg

from benchmarks._common import median_time_s, write_result
from thermokit.detect import Detections, FrameDetector, read_mot_report
from thermokit.io import Recording, grey_from_rgb, open_frames
from thermokit.sim import simulate
from thermokit.thermal import colorize
from thermokit.track import box_iou

PEOPLE = (1, 7)
IRONBOW_RANGE_C = (-30.0, 45.0)


def _counts(pred: dict[int, Detections], truth: dict[int, np.ndarray]) -> np.ndarray:
    """(tp, fp, fn) over the truth's frames."""
    tp = fp = fn = 0
    for n, g in truth.items():
        p = pred[n].xyxy if n in pred else np.zeros((0, 4))
        matched = 0
        if len(g) and len(p):
            iou = box_iou(g.astype(np.float64), p.astype(np.float64))
            r, c = linear_sum_assignment(-iou)
            matched = int((iou[r, c] >= 0.5).sum())
        tp, fp, fn = tp + matched, fp + len(p) - matched, fn + len(g) - matched
    return np.array([tp, fp, fn])


def _detect(inputs: list[str]) -> dict[int, Detections]:
    detector = FrameDetector("hotspot")
    return {f.number: detector(f.image) for f in open_frames(inputs)}


def _kinds(folder: Path, rec: Path, camera: str) -> tuple[dict[str, Any], dict[int, np.ndarray]]:
    """Per input kind: its detections; and the truth keyed by position (1-based)."""
    recording = Recording.open(rec)
    frames = [f for f in recording.frames(camera) if not f.nuc]
    gt, _ = read_mot_report(rec / "groundtruth" / "boxes" / f"{camera}.txt", class_column=True)
    truth = {
        p + 1: (gt[f.frame_index + 1].xyxy[np.isin(gt[f.frame_index + 1].class_id, PEOPLE)])
        if f.frame_index + 1 in gt
        else np.zeros((0, 4))
        for p, f in enumerate(frames)
    }
    dirs = {k: folder / k for k in ("grey16", "ironbow", "rjpeg")}
    for d in dirs.values():
        d.mkdir(parents=True)
    video_path = folder / "ironbow.avi"
    h, w = frames[0].image.shape
    video = cv2.VideoWriter(str(video_path), cv2.VideoWriter.fourcc(*"MJPG"), 27.0, (w, h))
    mean_grey, luma_grey, celsius = {}, {}, {}
    for p, f in enumerate(frames, start=1):
        c = f.celsius()
        celsius[p] = c
        rgb = colorize(c, "ironbow", range_=IRONBOW_RANGE_C)
        cv2.imwrite(str(dirs["grey16"] / f"{p:05d}.png"), f.image)
        cv2.imwrite(str(dirs["ironbow"] / f"{p:05d}.png"), rgb[:, :, ::-1])
        write_rjpeg(dirs["rjpeg"] / f"{p:05d}.jpg", c.astype(np.float64))
        video.write(np.ascontiguousarray(rgb[:, :, ::-1]))
        mean_grey[p] = np.rint(rgb.mean(axis=2)).astype(np.uint8)
        luma_grey[p] = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    video.release()

    def direct(images: dict[int, np.ndarray]) -> dict[int, Detections]:
        detector = FrameDetector("hotspot")
        return {n: detector(im) for n, im in images.items()}

    preds = {
        "recording_celsius": direct(celsius),
        "grey16": _detect([str(dirs["grey16"])]),
        "ironbow_png": _detect([str(dirs["ironbow"])]),
        "ironbow_video": _detect([str(video_path)]),
        "rjpeg": _detect([str(dirs["rjpeg"])]),
        "baseline_ironbow_channel_mean": direct(mean_grey),
        "baseline_ironbow_luma": direct(luma_grey),
    }
    return preds, truth


def _speed() -> dict[str, float]:
    rng = np.random.default_rng(0)
    frames = []
    for _ in range(4):
        field = cv2.GaussianBlur(rng.normal(20, 5, (512, 640)).astype(np.float32), (0, 0), 8)
        rgb = colorize(field, "ironbow")
        _, jpg = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])
        frames.append(np.ascontiguousarray(cv2.imdecode(jpg, cv2.IMREAD_COLOR)[:, :, ::-1]))
    same = all(
        np.array_equal(grey_from_rgb(f)[0], grey_from_rgb(f, palette_hint="ironbow")[0])
        for f in frames
    )
    full = median_time_s(lambda: [grey_from_rgb(f) for f in frames]) / len(frames)
    hinted = median_time_s(
        lambda: [grey_from_rgb(f, palette_hint="ironbow") for f in frames]
    ) / len(frames)
    return {
        "full_ms_per_frame": 1e3 * full,
        "hinted_ms_per_frame": 1e3 * hinted,
        "speedup": full / hinted,
        "identical_grey": float(same),
    }


def main(quick: bool = False) -> dict[str, Any]:
    seeds = (2,) if quick else (2, 3)
    cameras = ("cam0",) if quick else ("cam0", "cam2")
    duration = 1.0 if quick else 2.0
    totals: dict[str, np.ndarray] = {}
    per_run: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            rec = Path(tmp) / f"sim{seed}"
            simulate("blindspot", rec, seed=seed, duration_s=duration)
            for camera in cameras:
                preds, truth = _kinds(Path(tmp) / f"{seed}_{camera}", rec, camera)
                row: dict[str, Any] = {"seed": seed, "camera": camera}
                for kind, pred in preds.items():
                    c = _counts(pred, truth)
                    totals[kind] = totals.get(kind, np.zeros(3, int)) + c
                    row[kind] = c.tolist()
                per_run.append(row)
    summary = {}
    for kind, (tp, fp, fn) in totals.items():
        summary[kind] = {
            "recall": tp / max(tp + fn, 1),
            "precision": tp / max(tp + fp, 1),
            "tp": int(tp),
            "fp": int(fp),
            "fn": int(fn),
        }
    ref = summary["recording_celsius"]["recall"]
    base = summary["baseline_ironbow_channel_mean"]["recall"]
    ratios = {
        f"{k}_recall_vs_celsius": v["recall"] / max(ref, 1e-9) for k, v in summary.items()
    } | {"ironbow_png_recall_vs_channel_mean": summary["ironbow_png"]["recall"] / max(base, 1e-9)}
    speed = _speed()
    for kind, s in summary.items():
        print(f"{kind:32s} recall {s['recall']:.3f}  precision {s['precision']:.3f}")
    print(f"palette hint: {speed['speedup']:.1f}x faster per 640x512 frame, identical grey "
          f"{bool(speed['identical_grey'])}")  # fmt: skip
    payload = {
        "seeds": list(seeds),
        "cameras": list(cameras),
        "duration_s": duration,
        "summary": summary,
        "ratios": ratios,
        "per_run": per_run,
        "palette_hint_speed": speed,
    }
    write_result("bench_detect_inputs", payload)
    return payload


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
