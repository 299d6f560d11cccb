"""People tracking around the car on the simulated ``blindspot`` scenario, straight and turning.

Claims (detection / tracking issue and PanoTherm's second pass, measured here because they
need the panorama):

- hot-spot detector on the panorama + ByteTrack with ``wrap_width``: IDF1 ≥ 0.93 on every
  held-out seed, on the straight drive and on the drive with turns;
- no id switch where a person crosses the 360° seam;
- ego-motion: in the turns the vehicle's yaw (``vehicle.csv``, or the panorama's own shift)
  moves the tracks' predictions, so tracks do not break (IDF1 with / without, same run);
- parallax-aware seams: people in an overlap strip at 2–5 m are not doubled or cut
  (:class:`~thermokit.apps.panotherm.demo.SeamDoubling`, with / without the seam profile,
  same run), and what the profile costs the stitch stage;
- localisation with detector boxes, people 2–15 m away: distance error as % of distance
  (reported).

Seeds 1–3 are held out: the pipeline's parameters (the Reacquirer's bridging and coasting,
the detector's size filters) were chosen on seeds 4–6 (``--seeds 4 5 6``), the panorama-shift
estimator's (band rows, gradient clip, no whitening) on a 12 s turns drive of seed 4. Every
seed has the same choreography (walkers' paths, the cyclist, the cars); heights, clothing
temperatures, sensor noise, NUC and drop schedules differ.

Per seed and drive, the whole 20 s drive runs through
:class:`~thermokit.apps.panotherm.PanoThermPipeline` with the recording's true rig and
registration (this isolates detection and tracking from calibration; the demo runs on a
calibrated rig): ``straight`` (parked 8 s, then 1.5 m/s) and ``turns`` (parked 3 s, then
2.5 m/s through a 90° left and a 90° right turn of radius 6 m; two more people at the
junction). Variants in the same run:

- ``ours``: the defaults — ego-motion ``auto`` (the recording's ``vehicle.csv`` yaw rate),
  every column at the 5 m radius (seam profile off), ByteTrack with ``wrap_width`` + the
  Reacquirer;
- ``ego from panorama``: ego-motion from the panorama's own shift (``vehicle.csv`` unused);
- ``no ego-motion``: ``ego_motion="off"``;
- ``seam profile``: ``seam_profile=True`` (the overlap columns where a tracked person stands
  stitched at that person's distance);
- ``wrap, no reacquirer``: as ours without the Reacquirer;
- ``baseline (no wrap_width)``: plain ByteTrack, no Reacquirer, no ego-motion.

Ground truth: :class:`~thermokit.apps.panotherm.demo.GroundTruthBoxes` (the true people projected
into the panorama through the true cameras, visible extent, mapped through each run's own
panorama geometry — its seam profile included; cyclists and people beyond 15 m are ignore
regions); metrics :func:`thermokit.track.evaluate_mot` (IoU 0.5). Writes
``benchmarks/results/bench_blindspot_tracking.json``.

Run: ``python -m benchmarks.bench_blindspot_tracking [--recordings DIR] [--seeds 1 2 3]
[--drives straight turns]`` (DIR keeps the simulated recordings between runs; default a
temporary folder).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._common import write_result
from thermokit.apps.panotherm import PanoThermPipeline
from thermokit.apps.panotherm.demo import GroundTruthBoxes, RunEvaluation, SeamDoubling
from thermokit.io import VEHICLE_FILE, Recording, read_vehicle_signals
from thermokit.sim import blindspot_scenario
from thermokit.sim import run as run_scenario
from thermokit.sources import OfflineSynchronizer, recording_sources
from thermokit.track import BYTETRACK_REFERENCE, ByteTrack

SEEDS = (1, 2, 3)
DRIVES = ("straight", "turns")
DURATION_S = 20.0
TARGET_IDF1 = 93.0
VARIANTS = (
    "ours",
    "ego from panorama",
    "no ego-motion",
    "seam profile",
    "wrap, no reacquirer",
    "baseline (no wrap_width)",
)
#: What ``--variants`` runs by default (the other two measure the Reacquirer and wrap_width,
#: which this benchmark established before; ``--variants`` adds them back).
DEFAULT_VARIANTS = VARIANTS[:4]
_KWARGS: dict[str, dict[str, Any]] = {
    "ours": {},
    "ego from panorama": {"ego_motion": "panorama"},
    "no ego-motion": {"ego_motion": "off"},
    "seam profile": {"seam_profile": True},
    "wrap, no reacquirer": {"reacquire": False},
    "baseline (no wrap_width)": {"reacquire": False, "ego_motion": "off"},
}


def _recording(root: Path, drive: str, seed: int) -> Recording:
    folder = root / f"blindspot_{drive}_s{seed}_{DURATION_S:g}s"
    if not (folder / VEHICLE_FILE).is_file():  # written last: the recording is complete
        scenario = blindspot_scenario(seed, DURATION_S, drive=drive)
        run_scenario(scenario, folder, overwrite=True)
    return Recording.open(folder)


def _pipeline(rec: Recording, variant: str) -> PanoThermPipeline:
    gt = rec.groundtruth
    kwargs = dict(_KWARGS[variant])
    if variant.startswith("baseline"):
        kwargs["tracker"] = ByteTrack(frame_rate=27.0, **BYTETRACK_REFERENCE)
    if kwargs.get("ego_motion", "auto") == "auto":
        kwargs["vehicle_signals"] = read_vehicle_signals(rec.folder)
    return PanoThermPipeline(rig=gt.rig, vehicle_from_rig=gt.registration, **kwargs)


def evaluate(rec: Recording, variants: tuple[str, ...] = DEFAULT_VARIANTS) -> dict[str, Any]:
    if "ours" not in variants:
        raise SystemExit("--variants must include 'ours'")
    pipes = {v: _pipeline(rec, v) for v in variants}
    plain = pipes["ours"]
    truth = GroundTruthBoxes(rec, plain.stitcher)
    width = plain.camera.width
    evals = {v: RunEvaluation(width) for v in variants}
    strips = plain.stitcher.overlap_columns()
    seams = {v: SeamDoubling(width, strips) for v in variants}
    signals = read_vehicle_signals(rec.folder)
    profiled = dict.fromkeys(variants, 0)
    yaw_err_px: list[float] = []
    yaw_true_px: list[float] = []
    sync = OfflineSynchronizer(recording_sources(rec.folder), rate_hz=27.0, tolerance_s=0.6 / 27)
    n = 0
    prev_t = None
    for k, frame_set in enumerate(sync):
        results = {v: p.process(frame_set) for v, p in pipes.items()}
        # each run's ground truth in its own panorama's geometry (seam profile included)
        views = [(r.panorama.source_camera, r.radius_by_column) for r in results.values()]
        gts = truth.for_views(frame_set, views)
        for (v, r), gt in zip(results.items(), gts, strict=True):
            evals[v].add(k + 1, gt, r.detections)
            seams[v].add(gt, r.detected)  # type: ignore[arg-type]
            profiled[v] += r.radius_by_column is not None
        if prev_t is not None and "ego from panorama" in results:
            est = results["ego from panorama"]
            true = signals.yaw_change_rad(prev_t, frame_set.timestamp_s)
            yaw_true_px.append(pipes["ours"].ego_motion.columns_from_yaw(true))
            yaw_err_px.append(pipes["ours"].ego_motion.columns_from_yaw(est.yaw_change_rad - true))
        prev_t = frame_set.timestamp_s
        n = k + 1
    out: dict[str, Any] = {}
    for v in variants:
        s = evals[v].summary(n)
        out[v] = {k: s[k] for k in ("IDF1", "HOTA", "MOTA", "IDSW", "Recall", "Precision",
                                    "FP", "FN", "num_gt_ids", "num_pred_ids")}  # fmt: skip
        out[v].update(seam_crossings=s["seam_crossings"], seam_id_switches=s["seam_id_switches"],
                      localization=s["localization"])  # fmt: skip
        stats = pipes[v].stats()
        out[v]["stitch_ms_per_set"] = 1e3 * stats.stage_total_s["stitch"] / max(n, 1)
        out[v]["pipeline_ms_per_set"] = 1e3 * sum(stats.stage_total_s.values()) / max(n, 1)
        out[v]["profiled_sets"] = profiled[v]
        out[v]["seam_people_2_5m"] = seams[v].summary()
        out[v]["yaw_sources"] = dict(pipes[v].ego_motion.counts)
    err, true = np.abs(np.array(yaw_err_px)), np.abs(np.array(yaw_true_px))
    turning = true > 0.05
    out["panorama_shift_error_px"] = (
        {}
        if not len(err)
        else {
            "turning_sets": int(turning.sum()),
            "turning_median": float(np.median(err[turning])) if turning.any() else float("nan"),
            "turning_p95": float(np.percentile(err[turning], 95))
            if turning.any()
            else float("nan"),
            "straight_p95": float(np.percentile(err[~turning], 95)) if (~turning).any() else 0.0,
            "true_total_px": float(np.sum(yaw_true_px)),
            "estimated_total_px": float(np.sum(yaw_true_px) + np.sum(yaw_err_px)),
        }
    )
    out["frame_sets"] = n
    out["nuc_frames"] = dict(pipes["ours"].stats().nuc)
    out["bridged_by_reacquirer"] = pipes["ours"].reacquirer.bridged  # type: ignore[union-attr]
    return out


def _line(drive: str, seed: int | str, v: str, r: dict[str, Any]) -> str:
    sd = r["seam_people_2_5m"]
    return (
        f"{drive:8s} seed {seed} {v:25s} IDF1 {r['IDF1']:5.1f} HOTA {r['HOTA']:5.1f} "
        f"MOTA {r['MOTA']:5.1f} IDSW {r['IDSW']:3d} seam {r['seam_crossings']} "
        f"({r['seam_id_switches']} switched) | overlap 2–5 m: {sd['people']} boxes, "
        f"doubled {sd['doubled']}, cut {sd['cut']}, IoU {sd['mean_iou_single']:.3f} | "
        f"stitch {r['stitch_ms_per_set']:.2f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recordings", type=Path, default=None)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--drives", nargs="+", choices=DRIVES, default=list(DRIVES))
    parser.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(DEFAULT_VARIANTS))
    args = parser.parse_args()
    seeds, drives, variants = tuple(args.seeds), tuple(args.drives), tuple(args.variants)
    cv2.setNumThreads(1)
    per_run: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = args.recordings or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        for drive in drives:
            for seed in seeds:
                res = evaluate(_recording(root, drive, seed), variants)
                per_run[f"{drive}/{seed}"] = res
                for v in variants:
                    print(_line(drive, seed, v, res[v]), flush=True)
                print(f"{drive:8s} seed {seed} panorama shift error: "
                      f"{res['panorama_shift_error_px']}", flush=True)  # fmt: skip
    summary: dict[str, Any] = {}
    for v in variants:
        rows = list(per_run.values())
        s: dict[str, Any] = {
            k: float(np.mean([r[v][k] for r in rows])) for k in ("IDF1", "HOTA", "MOTA", "IDSW")
        }
        s["IDF1_min"] = float(min(r[v]["IDF1"] for r in rows))
        for drive in drives:
            s[f"IDF1_{drive}"] = [per_run[f"{drive}/{x}"][v]["IDF1"] for x in seeds]
        s["seam_crossings"] = int(sum(r[v]["seam_crossings"] for r in rows))
        s["seam_id_switches"] = int(sum(r[v]["seam_id_switches"] for r in rows))
        s["localization_median_pct"] = float(
            np.median([r[v]["localization"]["median_pct"] for r in rows])
        )
        seam = {k: sum(r[v]["seam_people_2_5m"][k] for r in rows)
                for k in ("people", "whole", "doubled", "cut", "missed")}  # fmt: skip
        seam["mean_iou_single"] = float(
            np.nanmean([r[v]["seam_people_2_5m"]["mean_iou_single"] for r in rows])
        )
        s["seam_people_2_5m"] = seam
        s["stitch_ms_per_set"] = float(np.mean([r[v]["stitch_ms_per_set"] for r in rows]))
        s["pipeline_ms_per_set"] = float(np.mean([r[v]["pipeline_ms_per_set"] for r in rows]))
        s["profiled_fraction"] = float(
            sum(r[v]["profiled_sets"] for r in rows) / sum(r["frame_sets"] for r in rows)
        )
        summary[v] = s
    ours = summary["ours"]
    ours["target_idf1_each"] = TARGET_IDF1
    ours["target_met"] = bool(ours["IDF1_min"] >= TARGET_IDF1 and ours["seam_id_switches"] == 0)
    for v, s in summary.items():
        print(f"over all {v:25s} " + ", ".join(f"{k} {val}" for k, val in s.items()))
    default = seeds == SEEDS and drives == DRIVES and variants == DEFAULT_VARIANTS
    write_result(
        "bench_blindspot_tracking"
        + ("" if default else "_" + "_".join(drives) + "_seeds_" + "_".join(map(str, seeds))),
        {
            "seeds": list(seeds),
            "drives": list(drives),
            "held_out": seeds == SEEDS,
            "parameters_chosen_on_seeds": [4, 5, 6],
            "panorama_shift_chosen_on": "turns drive, seed 4, 12 s",
            "duration_s": DURATION_S,
            "rig": "the recordings' true rig and registration (detection + tracking only)",
            "ground_truth": "true people projected into the panorama through the true cameras "
            "(visible extent); cyclists and people beyond 15 m are ignore regions",
            "variants": {v: repr(_KWARGS[v]) for v in variants},
            "summary": summary,
            "per_run": per_run,
        },
    )


if __name__ == "__main__":
    main()
