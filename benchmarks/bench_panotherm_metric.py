"""PanoTherm in metres: remembered heights, filtered tracks, a fast localiser (issue 23).

Claims, all measured in this run on simulated ``blindspot`` drives (true rig and
registration), against today's behaviour in the same run:

- localisation error of all tracked boxes 2–15 m away (matched to ground truth at IoU 0.5),
  as a fraction of the true distance — target median ≤ 2 %, p90 ≤ 6 %: **baseline** (the
  Localizer's per-frame position, hidden feet on the 1.7 m prior), **measured** (per-frame
  position with :class:`thermokit.localize.HeightMemory`), **filtered** (the track position
  of :class:`thermokit.track.GroundFilter`), the last split by height source (measured /
  remembered / prior); the same on the boxes the baseline localised (``same_boxes``), since
  the new code localises boxes the baseline flagged as too uncertain;
- smoothness: RMS second difference of the track positions, per-frame vs filtered;
- localiser speed: ms per frame set, the frozen pre-change Localizer
  (``benchmarks/_localizer_baseline.py``) vs today's on the same boxes (target ≤ 0.5 ms).

The pipeline runs once per seed without memory / filter (its tracking does not depend on
them); memory and filter are applied to its output exactly as ``PanoThermPipeline`` does.
Parameters (``GroundFilter.accel_std_mps2`` = 2 and ``max_rejections`` = 3, ``HeightMemory``
defaults incl. the prior width 0.40 m ± 10 %) were chosen on seeds 0 and 1; seed 2 is held
out. Writes ``benchmarks/results/bench_panotherm_metric.json``.

Run: ``python -m benchmarks.bench_panotherm_metric [--seeds 0 1 2] [--recordings DIR]``
(DIR keeps the simulated drives between runs; default a temporary folder).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from benchmarks import _localizer_baseline
from benchmarks._common import median_time_s, write_result
from thermokit.apps.panotherm import PanoThermPipeline
from thermokit.apps.panotherm._pipeline import filter_tracks
from thermokit.apps.panotherm.demo._evaluate import GroundTruthBoxes, RunEvaluation
from thermokit.detect import Detections
from thermokit.io import Recording
from thermokit.localize import HeightMemory
from thermokit.sim import simulate
from thermokit.sources import DEFAULT_TOLERANCE_PERIODS, OfflineSynchronizer, recording_sources
from thermokit.thermal import FrameInfo
from thermokit.track import GroundFilter
from thermokit.vehicle import VehicleShape

TUNED_SEEDS = (0, 1)
RATE_HZ = 27.0


def _recording(folder: Path, seed: int, duration_s: float) -> Recording:
    path = folder / f"blindspot_s{seed}_{duration_s:g}s"
    if not (path / "recording.yaml").exists():
        print(f"  simulating seed {seed} ({duration_s:g} s) …", flush=True)
        simulate("blindspot", path, seed=seed, duration_s=duration_s, overwrite=True)
    return Recording.open(path)


def _roughness(positions: dict[int, list[tuple[int, np.ndarray]]]) -> float:
    """RMS second difference (m) of consecutive-frame positions per track."""
    acc = []
    for seq in positions.values():
        seq.sort(key=lambda e: e[0])
        for (f0, a), (f1, b), (f2, c) in zip(seq, seq[1:], seq[2:], strict=False):
            if f1 == f0 + 1 and f2 == f1 + 1 and np.all(np.isfinite([a, b, c])):
                acc.append(float(np.sum((a - 2 * b + c) ** 2)))
    return float(np.sqrt(np.mean(acc))) if acc else float("nan")


def _only(dets: Detections, rows: np.ndarray) -> Detections:
    """``dets`` with ``ground_xy_m`` / ``track_xy_m`` NaN outside ``rows`` (evaluation subset)."""
    data = dict(dets.data)
    for key in ("ground_xy_m", "track_xy_m"):
        if key in data:
            v = data[key].copy()
            v[~rows] = np.nan
            data[key] = v
    return Detections(dets.xyxy, dets.confidence, dets.class_id, dets.tracker_id, data)


def run_seed(rec: Recording) -> dict:
    md = rec.metadata
    gt = rec.groundtruth
    vehicle = VehicleShape(md["car_length_m"], md["car_width_m"], md["car_height_m"])
    pipe = PanoThermPipeline(
        rig=gt.rig, vehicle_from_rig=gt.registration, vehicle=vehicle,
        height_memory=False, ground_filter=False,
    )  # fmt: skip
    memory = HeightMemory(pipe.localizer)
    ground_filter = GroundFilter()
    truth = GroundTruthBoxes(rec, pipe.stitcher)
    width = pipe.camera.width
    evals = {k: RunEvaluation(width) for k in ("baseline", "new", "same_boxes")}
    raw_pos: dict[int, list] = {}
    filt_pos: dict[int, list] = {}
    boxes: list[np.ndarray] = []
    post_s = 0.0
    sync = OfflineSynchronizer(
        recording_sources(rec.folder), rate_hz=RATE_HZ,
        tolerance_s=DEFAULT_TOLERANCE_PERIODS / RATE_HZ,
    )  # fmt: skip
    for k, fs in enumerate(sync):
        result = pipe.process(fs)
        base = result.detections
        t0 = time.perf_counter()
        new = memory.update(base, fs.timestamp_s)
        new = filter_tracks(ground_filter, new, FrameInfo(k, fs.timestamp_s))
        post_s += time.perf_counter() - t0
        g = truth.for_frame_set(fs, result.panorama.source_camera)
        evals["baseline"].add(k + 1, g, base)
        evals["new"].add(k + 1, g, new)
        evals["same_boxes"].add(k + 1, g, _only(new, base.data["valid"]))
        boxes.append(base.xyxy.astype(np.float64))
        for i, tid in enumerate(new.tracker_id):
            raw_pos.setdefault(int(tid), []).append((k, new.data["ground_xy_m"][i]))
            filt_pos.setdefault(int(tid), []).append((k, new.data["track_xy_m"][i]))
    n_sets = k + 1
    # localiser speed on the run's boxes: the frozen baseline vs today's, same inputs
    loc = pipe.localizer
    old = _localizer_baseline.Localizer(
        loc.camera, loc.vehicle_from_rig, ray_model=pipe.stitcher, valid_mask=pipe.ground_mask
    )
    sets = [Detections(b) for b in boxes]

    def run(localizer):
        return lambda: [localizer.update(d) for d in sets]

    t_old = median_time_s(run(old), runs=5, warmup=1) / n_sets
    t_new = median_time_s(run(loc), runs=5, warmup=1) / n_sets
    same = all(
        np.allclose(old.localize(b)["ground_xy_m"], loc.localize(b)["ground_xy_m"],
                    equal_nan=True, atol=1e-9)
        for b in boxes if len(b)
    )  # fmt: skip
    out = {
        "frame_sets": n_sets,
        "tracked_boxes_per_set": float(np.mean([len(b) for b in boxes])),
        "localization": {k: e.localization_errors() for k, e in evals.items()},
        "mot": {k: v for k, v in evals["baseline"].summary(n_sets).items()
                if k in ("IDF1", "HOTA", "MOTA", "seam_crossings", "seam_id_switches")},
        "roughness_m": {"per_frame": _roughness(raw_pos), "filtered": _roughness(filt_pos)},
        "localize_ms_per_set": {"baseline": 1e3 * t_old, "new": 1e3 * t_new,
                                "speed_up": t_old / t_new, "same_positions": bool(same)},
        "memory_and_filter_ms_per_set": 1e3 * post_s / n_sets,
    }  # fmt: skip
    return out


def _show(seed: int, r: dict) -> None:
    lb, ln = r["localization"]["baseline"], r["localization"]["new"]
    ls = r["localization"]["same_boxes"]
    print(f"seed {seed}: baseline {lb['median_pct']:.2f} % (p90 {lb['p90_pct']:.2f} %, "
          f"mean {lb['mean_pct']:.1f} %, n {lb['n']})\n    measured "
          f"{ln['measured_median_pct']:.2f} % (p90 {ln['measured_p90_pct']:.2f} %) | filtered "
          f"{ln['median_pct']:.2f} % (p90 {ln['p90_pct']:.2f} %, mean {ln['mean_pct']:.1f} %, "
          f"n {ln['n']}) | same boxes, filtered {ls['median_pct']:.2f} % "
          f"(p90 {ls['p90_pct']:.2f} %, n {ls['n']})")  # fmt: skip
    for src in ("remembered", "prior"):
        if ln.get(f"n_{src}"):
            print(f"    {src:10s} n {ln[f'n_{src}']:4d} median {ln[f'median_pct_{src}']:.2f} % "
                  f"p90 {ln[f'p90_pct_{src}']:.2f} %")  # fmt: skip
    sp = r["localize_ms_per_set"]
    print(f"    roughness {r['roughness_m']['per_frame']:.3f} m → "
          f"{r['roughness_m']['filtered']:.3f} m; localise {sp['baseline']:.2f} → "
          f"{sp['new']:.2f} ms/set ({sp['speed_up']:.1f}×, same positions "
          f"{sp['same_positions']}); memory + filter "
          f"{r['memory_and_filter_ms_per_set']:.2f} ms/set", flush=True)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--duration", type=float, default=16.0)
    ap.add_argument("--recordings", type=Path, default=None)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.recordings or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        per_seed = {}
        for seed in args.seeds:
            per_seed[seed] = run_seed(_recording(folder, seed, args.duration))
            _show(seed, per_seed[seed])
    write_result("bench_panotherm_metric", {
        "seeds": args.seeds, "tuned_on_seeds": list(TUNED_SEEDS),
        "held_out_seeds": [s for s in args.seeds if s not in TUNED_SEEDS],
        "duration_s": args.duration, "per_seed": per_seed,
        "targets": {"median_pct": 2.0, "p90_pct": 6.0, "localize_ms_per_set": 0.5},
    })  # fmt: skip


if __name__ == "__main__":
    main()
