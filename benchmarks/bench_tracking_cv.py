"""ByteTrack's defaults chosen by leave-one-out cross-validation on four real MOT15 sequences.

Run from the repository root: ``python -m benchmarks.bench_tracking_cv`` (``--quick``: a
4-config grid, for a smoke run).

Data: ``../shared/data/mot15/`` — TUD-Campus, TUD-Stadtmitte (25 fps), PETS09-S2L1 (7 fps),
ADL-Rundle-6 (30 fps): public Faster R-CNN detections (SORT's ``data/``), ground truth
conf-0 rows ignored (MOTChallenge devkit), trackeval metrics at IoU 0.5.

Procedure: every configuration of a small grid is run once on every sequence at its own frame
rate (one setting for all sequences, never per sequence). For each held-out sequence the
configuration with the best *mean* MOTA over the other three is chosen and scored on the
held-out one (leave-one-out); means within 0.1 MOTA of the best are ties, won by the
configuration with the fewest changes from the reference ByteTrack. The library defaults are
the configuration chosen the same way on all four; their figures are in-sample, the
leave-one-out ones are not. Next to them: the reference ByteTrack
constants, SORT's published figure (README: TUD-Campus only of these four) and the peer
(Roboflow ``trackers`` ByteTrack, defaults) in the same run.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._common import write_result
from benchmarks.bench_tracking import PeerAdapter, load_peer
from thermokit.detect import Detections, read_mot
from thermokit.track import ByteTrack, evaluate_mot, track_sequence
from thermokit.track._bytetrack import BYTETRACK_REFERENCE, DEFAULTS

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mot15"
SEQUENCES = ("TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1", "ADL-Rundle-6")
#: SORT's README table (MOT devkit): of these four sequences it lists TUD-Campus only.
SORT_README_MOTA = {"TUD-Campus": 62.7}

#: The grid: the birth / confidence rules, the output box and C-BIoU on/off. Association
#: thresholds (match 0.8), the lost-track buffer (30 frames at 30 fps = 1 s, scaled by the
#: frame rate) and the low threshold stay at the reference: on these sequences they moved
#: MOTA by < 0.6 points in a wider exploratory grid, so tuning them would fit noise.
GRID: dict[str, tuple[Any, ...]] = {
    "track_thresh": (0.5, 0.6, 0.7, 0.8),
    "new_track_offset": (0.1, 0.2),
    "output_boxes": ("detection", "state"),
    "min_hits": (2, 3),
    "buffer_ratios": ((), (0.3, 0.5)),
}
#: The reference ByteTrack's point in the grid (``BYTETracker``: its output is the Kalman
#: state, ``STrack.tlwh``).
REFERENCE_POINT: dict[str, Any] = {
    "track_thresh": 0.5,
    "new_track_offset": 0.1,
    "output_boxes": "state",
    "min_hits": 2,
    "buffer_ratios": (),
}
#: Mean-MOTA differences up to this are ties (one ID switch or FP on TUD-Campus moves its
#: MOTA by 0.28): ties go to the configuration with the fewest changes from the reference.
TIE_MOTA = 0.1
QUICK_GRID: dict[str, tuple[Any, ...]] = {
    "track_thresh": (0.5, 0.7),
    "new_track_offset": (0.1,),
    "output_boxes": ("detection", "state"),
    "min_hits": (2,),
    "buffer_ratios": ((),),
}


def _config(point: dict[str, Any]) -> dict[str, Any]:
    cfg = {k: v for k, v in point.items() if k != "new_track_offset"}
    cfg["new_track_thresh"] = round(min(point["track_thresh"] + point["new_track_offset"], 1.0), 3)
    return cfg


REF_KEY = "reference constants, detection boxes (thermokit's former defaults)"


def _changes(point: dict[str, Any]) -> int:
    return sum(point[k] != v for k, v in REFERENCE_POINT.items())


def load(seq: str) -> tuple[dict[int, Detections], dict[int, Detections], int, float]:
    folder = DATA / seq
    rate_file = folder / "frame_rate.txt"
    rate = float(rate_file.read_text().split()[0]) if rate_file.exists() else 25.0
    gt = read_mot(folder / "gt.txt")
    return read_mot(folder / "det.txt"), gt, max(gt), rate


def score(tracker: Any, data: tuple) -> dict[str, float]:
    det, gt, n, _ = data
    m = evaluate_mot(gt, track_sequence(det, tracker, num_frames=n), num_frames=n)
    return {k: round(float(m[k]), 2) for k in ("MOTA", "IDF1", "HOTA", "IDSW", "FP", "FN")}


def main(quick: bool = False) -> None:
    if not DATA.is_dir():
        print(f"skipped: {DATA} is absent")
        write_result("bench_tracking_cv", {"skipped": f"{DATA} is absent"})
        return
    data = {s: load(s) for s in SEQUENCES}
    grid = QUICK_GRID if quick else GRID
    points = [dict(zip(grid, v, strict=True)) for v in itertools.product(*grid.values())]
    table: list[dict[str, Any]] = []
    for i, point in enumerate(points):
        cfg = _config(point)
        runs = {s: score(ByteTrack(frame_rate=d[3], **cfg), d) for s, d in data.items()}
        table.append({"config": cfg, "runs": runs})
        mean = np.mean([r["MOTA"] for r in runs.values()])
        print(f"[{i + 1}/{len(points)}] {cfg} mean MOTA {mean:.2f}", flush=True)

    def best(on: list[str]) -> dict[str, Any]:
        means = np.array([np.mean([row["runs"][s]["MOTA"] for s in on]) for row in table])
        near = np.flatnonzero(means >= means.max() - TIE_MOTA)
        # among the (near-)best, the fewest changes from the reference, then the best mean
        pick = min(near, key=lambda i: (_changes(points[i]), -means[i]))
        return table[int(pick)]

    loo = {}
    for held in SEQUENCES:
        train = [s for s in SEQUENCES if s != held]
        row = best(train)
        loo[held] = {
            "chosen_on": train,
            "config": row["config"],
            "held_out": row["runs"][held],
            "train_mean_MOTA": round(float(np.mean([row["runs"][s]["MOTA"] for s in train])), 2),
        }
    chosen = best(list(SEQUENCES))

    peer, peer_info = load_peer()
    compare: dict[str, Any] = {}
    for s, d in data.items():
        entry: dict[str, Any] = {
            "frame_rate": d[3],
            "library defaults (ByteTrack())": score(ByteTrack(frame_rate=d[3]), d),
            REF_KEY: score(ByteTrack(frame_rate=d[3], **BYTETRACK_REFERENCE), d),
            "leave-one-out (held out)": loo[s]["held_out"],
        }
        if peer is not None:
            entry["peer: trackers ByteTrackTracker (defaults)"] = score(
                PeerAdapter(peer, frame_rate=d[3]), d
            )
        if s in SORT_README_MOTA:
            entry["SORT README MOTA"] = SORT_README_MOTA[s]
        ours = entry["library defaults (ByteTrack())"]["MOTA"]
        sort = SORT_README_MOTA.get(s)
        entry["defaults >= SORT"] = None if sort is None else bool(ours >= sort)
        if peer is not None:
            entry["defaults >= peer"] = bool(
                ours >= entry["peer: trackers ByteTrackTracker (defaults)"]["MOTA"]
            )
        compare[s] = entry

    lib = ByteTrack()
    defaults_match = {k: getattr(lib, k) for k in chosen["config"]} == chosen["config"]
    payload = {
        "procedure": __doc__.split("Procedure: ")[1].split("\n\n")[0].replace("\n", " "),
        "data": {s: {"frames": d[2], "frame_rate": d[3]} for s, d in data.items()},
        "grid": {
            k: [list(v) if isinstance(v, tuple) else v for v in vals] for k, vals in grid.items()
        },
        "tie_rule": {"tie_mota": TIE_MOTA, "reference_point": REFERENCE_POINT},
        "fixed": {
            k: DEFAULTS[k]
            for k in ("match_thresh", "second_match_thresh", "low_thresh", "track_buffer")
        },
        "leave_one_out": loo,
        "chosen_on_all_four": chosen,
        "library_defaults": DEFAULTS,
        "library_defaults_effective": {k: getattr(lib, k) for k in chosen["config"]},
        "library_defaults_equal_chosen": bool(defaults_match),
        "comparison": compare,
        "peer": peer_info,
        "grid_table": table,
    }
    print("leave-one-out MOTA:")
    for s, r in loo.items():
        print(f"  {s:16s} {r['held_out']['MOTA']:6.2f}  (chosen {r['config']})")
    print(f"chosen on all four: {chosen['config']} (library defaults equal: {defaults_match})")
    for s, e in compare.items():
        peer_m = e.get("peer: trackers ByteTrackTracker (defaults)", {}).get("MOTA")
        print(
            f"  {s:16s} defaults {e['library defaults (ByteTrack())']['MOTA']:6.2f}  reference "
            f"{e[REF_KEY]['MOTA']:6.2f}  peer {peer_m}  SORT "
            f"{e.get('SORT README MOTA', '-')}"
        )
    write_result("bench_tracking_cv_quick" if quick else "bench_tracking_cv", payload)


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
