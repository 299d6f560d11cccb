"""People tracking around the car on the simulated ``blindspot`` scenario.

Claims (detection / tracking issue, measured here because it needs the panorama):

- hot-spot detector on the panorama + ByteTrack with ``wrap_width``: IDF1 ≥ 0.90;
- no id switch where a person crosses the 360° seam;
- localisation with detector boxes, people 2–15 m away: distance error as % of distance
  (reported).

Seeds 1–3 are held out: the pipeline's parameters (the Reacquirer's bridging and coasting,
the detector's size filters) were chosen on seeds 4–6 (``--seeds 4 5 6``). Every seed has the
same choreography (walkers' paths, the cyclist, the cars); heights, clothing temperatures,
sensor noise, NUC and drop schedules differ.

Per seed (≥ 3), the whole 20 s drive (parked 8 s, then 1.5 m/s; NUC events, dropped frames)
runs through :class:`~thermokit.apps.panotherm.PanoThermPipeline` with the recording's true
rig and registration (this isolates detection and tracking from calibration; the demo runs
on a calibrated rig). Variants in the same run:

- ``ours``: ByteTrack with ``wrap_width`` + the Reacquirer (ids kept when ByteTrack starts a
  new track for a person it lost: NUC freezes, occlusions, merges; predicted boxes shown
  while a track coasts through a blind spell);
- ``wrap, no reacquirer``: ByteTrack with ``wrap_width`` alone;
- ``baseline``: ByteTrack without ``wrap_width`` and without the Reacquirer.

Ground truth: :class:`~thermokit.apps.panotherm.demo.GroundTruthBoxes` (the true people projected
into the panorama through the true cameras, visible extent; cyclists and people beyond 15 m
are ignore regions); metrics :func:`thermokit.track.evaluate_mot` (IoU 0.5). Writes
``benchmarks/results/bench_blindspot_tracking.json``.

Run: ``python -m benchmarks.bench_blindspot_tracking [--recordings DIR] [--seeds 1 2 3]``
(DIR keeps the simulated recordings between runs; default a temporary folder).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from benchmarks._common import write_result
from thermokit.apps.panotherm import PanoThermPipeline
from thermokit.apps.panotherm.demo import GroundTruthBoxes, RunEvaluation
from thermokit.io import Recording
from thermokit.sim import simulate
from thermokit.sources import OfflineSynchronizer, recording_sources
from thermokit.track import BYTETRACK_REFERENCE, ByteTrack

SEEDS = (1, 2, 3)
DURATION_S = 20.0
TARGET_IDF1 = 90.0
VARIANTS = ("ours", "wrap, no reacquirer", "baseline (no wrap_width)")


def _recording(root: Path, seed: int) -> Recording:
    folder = root / f"blindspot_s{seed}_{DURATION_S:g}s"
    if not (folder / "frames.csv").is_file():
        simulate("blindspot", folder, seed=seed, duration_s=DURATION_S, overwrite=True)
    return Recording.open(folder)


def _pipeline(rec: Recording, variant: str) -> PanoThermPipeline:
    gt = rec.groundtruth
    kwargs = {}
    if variant != "ours":
        kwargs["reacquire"] = False
    if variant.startswith("baseline"):
        kwargs["tracker"] = ByteTrack(frame_rate=27.0, **BYTETRACK_REFERENCE)
    return PanoThermPipeline(rig=gt.rig, vehicle_from_rig=gt.registration, **kwargs)


def evaluate(rec: Recording) -> dict[str, dict]:
    pipes = {v: _pipeline(rec, v) for v in VARIANTS}
    truth = GroundTruthBoxes(rec, pipes["ours"].stitcher)
    evals = {v: RunEvaluation(pipes["ours"].camera.width) for v in VARIANTS}
    sync = OfflineSynchronizer(recording_sources(rec.folder), rate_hz=27.0, tolerance_s=0.6 / 27)
    n = 0
    for k, frame_set in enumerate(sync):
        results = {v: p.process(frame_set) for v, p in pipes.items()}
        gt = truth.for_frame_set(frame_set, results["ours"].panorama.source_camera)
        for v, r in results.items():
            evals[v].add(k + 1, gt, r.detections)
        n = k + 1
    out = {}
    for v in VARIANTS:
        s = evals[v].summary(n)
        out[v] = {k: s[k] for k in ("IDF1", "HOTA", "MOTA", "IDSW", "Recall", "Precision",
                                    "FP", "FN", "num_gt_ids", "num_pred_ids")}  # fmt: skip
        out[v].update(seam_crossings=s["seam_crossings"], seam_id_switches=s["seam_id_switches"],
                      localization=s["localization"])  # fmt: skip
    out["frame_sets"] = n
    out["nuc_frames"] = dict(pipes["ours"].stats().nuc)
    out["bridged_by_reacquirer"] = pipes["ours"].reacquirer.bridged  # type: ignore[union-attr]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recordings", type=Path, default=None)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    args = parser.parse_args()
    seeds = tuple(args.seeds)
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.recordings or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        per_seed = {}
        for seed in seeds:
            rec = _recording(root, seed)
            per_seed[seed] = evaluate(rec)
            for v in VARIANTS:
                r = per_seed[seed][v]
                loc = r["localization"]
                print(
                    f"seed {seed} {v:26s} IDF1 {r['IDF1']:5.1f} HOTA {r['HOTA']:5.1f} "
                    f"MOTA {r['MOTA']:5.1f} IDSW {r['IDSW']:3d} seam {r['seam_crossings']} "
                    f"({r['seam_id_switches']} switched) loc median {loc['median_pct']:.1f} %"
                )
    summary = {}
    for v in VARIANTS:
        rows = [per_seed[s][v] for s in seeds]
        summary[v] = {
            k: float(np.mean([r[k] for r in rows])) for k in ("IDF1", "HOTA", "MOTA", "IDSW")
        }
        summary[v]["seam_crossings"] = int(sum(r["seam_crossings"] for r in rows))
        summary[v]["seam_id_switches"] = int(sum(r["seam_id_switches"] for r in rows))
        summary[v]["localization_median_pct"] = float(
            np.median([r["localization"]["median_pct"] for r in rows])
        )
    ours = summary["ours"]
    ours["target_idf1"] = TARGET_IDF1
    ours["target_met"] = bool(ours["IDF1"] >= TARGET_IDF1 and ours["seam_id_switches"] == 0)
    for v, s in summary.items():
        print(f"mean over seeds {v:26s} " + ", ".join(f"{k} {val}" for k, val in s.items()))
    write_result(
        "bench_blindspot_tracking"
        + ("" if seeds == SEEDS else "_seeds_" + "_".join(map(str, seeds))),
        {
            "seeds": list(seeds),
            "held_out": seeds == SEEDS,
            "parameters_chosen_on_seeds": [4, 5, 6],
            "duration_s": DURATION_S,
            "rig": "the recordings' true rig and registration (detection + tracking only)",
            "ground_truth": "true people projected into the panorama through the true cameras "
            "(visible extent); cyclists and people beyond 15 m are ignore regions",
            "variants": {
                "ours": "ByteTrack(wrap_width=W) + Reacquirer",
                "wrap, no reacquirer": "ByteTrack(wrap_width=W)",
                "baseline (no wrap_width)": "ByteTrack() without wrap_width, no Reacquirer",
            },
            "summary": summary,
            "per_seed": {str(s): r for s, r in per_seed.items()},
        },
    )


if __name__ == "__main__":
    main()
