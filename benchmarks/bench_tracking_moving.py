"""Small fast people from a moving, turning camera: ground-truth boxes in, tracked boxes out.

Run from the repository root: ``python -m benchmarks.bench_tracking_moving``
(``--quick``: one seed at half size).

Data: :func:`thermokit.sim.drone_sequence` — 640 × 512 px, 100 frames at 5 fps, ~20 people of
about 10 × 20 px walking, the camera flying 18 px and turning 2° per frame (a box moves by
about twice its width between frames). Seeds 21–23 are held out: the C-BIoU ratios are the
paper's and CMC's settings are BoT-SORT's; the only thing looked at while building was the
half-size seed-3 case of the tests.

The ground-truth boxes are fed as detections (score 1). ``tracked`` is the fraction of them
that come back with a track id, ``IDSW`` the identity switches (trackeval CLEAR) as a
fraction of the boxes; target: tracked >= 95 %, IDSW <= 1 %. ``ceiling`` is the most a
tracker with a two-frame birth can return: every person entering the view after frame 1
costs one box. Variants, all in the same run: ByteTrack defaults; + C-BIoU; + CMC from the
images (``CameraMotion``); + both; + the true camera motion (an oracle for CMC); the peer
(Roboflow ``trackers`` ByteTrack, defaults). Also the library defaults with and without
C-BIoU on the four real MOT15 sequences (static cameras: C-BIoU must not cost MOTA there),
and CMC's warp error and time per frame.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import cv2
import numpy as np

from benchmarks._common import write_result
from benchmarks.bench_tracking import PeerAdapter, load_peer
from benchmarks.bench_tracking_cv import DATA, SEQUENCES, load, score
from thermokit.detect import Detections
from thermokit.sim import DroneSequence, drone_sequence
from thermokit.track import ByteTrack, CameraMotion, evaluate_mot, track_sequence
from thermokit.track._bytetrack import CBIOU_BUFFERS

SEEDS = (21, 22, 23)
TARGET_TRACKED_PCT = 95.0
TARGET_IDSW_PCT = 1.0


def _gt(seq: DroneSequence) -> dict[int, Detections]:
    """The sequence's ground-truth people as detections (confidence 1, ids as tracker ids)."""
    return {
        f: Detections(b, np.ones(len(b), np.float32), tracker_id=seq.gt_ids[f])
        for f, b in seq.gt_boxes.items()
    }


def _corner_error(est: np.ndarray, true: np.ndarray, w: int, h: int) -> float:
    pts = np.array([[0, 0], [w, 0], [0, h], [w, h]], np.float64).reshape(-1, 1, 2)
    a = cv2.perspectiveTransform(pts, est).reshape(-1, 2)
    b = cv2.perspectiveTransform(pts, true).reshape(-1, 2)
    return float(np.linalg.norm(a - b, axis=1).max())


def _ceiling(seq: DroneSequence) -> float:
    first: dict[int, int] = {}
    for f in sorted(seq.gt_ids):
        for i in seq.gt_ids[f]:
            first.setdefault(int(i), f)
    boxes = sum(len(ids) for ids in seq.gt_ids.values())
    return 100.0 * (boxes - sum(f > 1 for f in first.values())) / boxes


def _run(seq: DroneSequence, tracker: Any, warps: dict | None = None) -> dict[str, float]:
    n = len(seq.frames)
    t0 = time.perf_counter()
    pred = track_sequence(_gt(seq), tracker, num_frames=n, warps=warps)
    ms = (time.perf_counter() - t0) * 1e3 / n
    m = evaluate_mot(_gt(seq), pred, num_frames=n)
    boxes = sum(len(d) for d in _gt(seq).values())
    tracked = 100.0 * sum(len(d) for d in pred.values()) / boxes
    idsw = 100.0 * m["IDSW"] / boxes
    return {
        "tracked_pct": round(tracked, 2),
        "IDSW_pct": round(idsw, 3),
        "IDSW": int(m["IDSW"]),
        "MOTA": round(float(m["MOTA"]), 2),
        "IDF1": round(float(m["IDF1"]), 2),
        "track_ms_per_frame": round(ms, 3),
        "target_met": bool(tracked >= TARGET_TRACKED_PCT and idsw <= TARGET_IDSW_PCT),
    }


def bench_drone(seed: int, size: tuple[int, int], peer: Any) -> dict[str, Any]:
    scale = size[0] / 640.0  # --quick: half size, half the motion in pixels
    seq = drone_sequence(
        num_frames=100, size=size, people=20, speed_px=18.0 * scale, walk_px=3.0, seed=seed
    )
    cmc = CameraMotion()
    t0 = time.perf_counter()
    est = {f: cmc.estimate(img) for f, img in enumerate(seq.frames, start=1)}
    cmc_ms = (time.perf_counter() - t0) * 1e3 / len(seq.frames)
    est = {f: w for f, w in est.items() if f > 1}
    errors = [_corner_error(est[f], seq.warps[f], *size) for f in est]
    rate = seq.frame_rate
    runs = {
        "ByteTrack defaults": _run(seq, ByteTrack(frame_rate=rate)),
        "+ C-BIoU": _run(seq, ByteTrack(frame_rate=rate, buffer_ratios=CBIOU_BUFFERS)),
        "+ CMC": _run(seq, ByteTrack(frame_rate=rate), est),
        "+ CMC + C-BIoU (ours)": _run(
            seq, ByteTrack(frame_rate=rate, buffer_ratios=CBIOU_BUFFERS), est
        ),
        "+ true camera motion + C-BIoU (oracle)": _run(
            seq, ByteTrack(frame_rate=rate, buffer_ratios=CBIOU_BUFFERS), seq.warps
        ),
    }
    if peer is not None:
        runs["peer: trackers ByteTrackTracker (defaults)"] = _run(
            seq, PeerAdapter(peer, frame_rate=rate)
        )
    return {
        "frames": len(seq.frames),
        "gt_boxes": sum(len(d) for d in _gt(seq).values()),
        "people_seen": len({int(i) for d in _gt(seq).values() for i in d.tracker_id}),
        "ceiling_tracked_pct": round(_ceiling(seq), 2),
        "cmc": {
            "ms_per_frame": round(cmc_ms, 2),
            "failed_frames": cmc.failed,
            "corner_error_px_median": round(float(np.median(errors)), 3),
            "corner_error_px_max": round(float(np.max(errors)), 3),
        },
        "runs": runs,
    }


def bench_mot15() -> dict[str, Any]:
    if not DATA.is_dir():
        return {"skipped": f"{DATA} is absent"}
    out = {}
    for s in SEQUENCES:
        d = load(s)
        plain = score(ByteTrack(frame_rate=d[3]), d)
        buffered = score(ByteTrack(frame_rate=d[3], buffer_ratios=CBIOU_BUFFERS), d)
        out[s] = {
            "defaults": plain,
            "defaults + C-BIoU": buffered,
            "MOTA_change": round(buffered["MOTA"] - plain["MOTA"], 2),
        }
    return out


def main(quick: bool = False) -> None:
    peer, peer_info = load_peer()
    size = (320, 256) if quick else (640, 512)
    seeds = SEEDS[:1] if quick else SEEDS
    per_seed = {}
    for seed in seeds:
        per_seed[str(seed)] = res = bench_drone(seed, size, peer)
        print(f"seed {seed}: ceiling {res['ceiling_tracked_pct']:.2f} %, CMC {res['cmc']}")
        for name, r in res["runs"].items():
            print(
                f"  {name:44s} tracked {r['tracked_pct']:6.2f} %  IDSW {r['IDSW_pct']:5.2f} %  "
                f"MOTA {r['MOTA']:6.2f}  IDF1 {r['IDF1']:6.2f}"
            )
    names = next(iter(per_seed.values()))["runs"]
    summary = {
        name: {
            "tracked_pct_mean": round(
                float(np.mean([p["runs"][name]["tracked_pct"] for p in per_seed.values()])), 2
            ),
            "IDSW_pct_mean": round(
                float(np.mean([p["runs"][name]["IDSW_pct"] for p in per_seed.values()])), 3
            ),
            "target_met_all_seeds": all(p["runs"][name]["target_met"] for p in per_seed.values()),
        }
        for name in names
    }
    mot15 = {} if quick else bench_mot15()
    for s, r in mot15.items():
        if isinstance(r, dict):
            print(f"MOT15 {s:16s} C-BIoU MOTA change {r['MOTA_change']:+.2f}")
    payload = {
        "description": __doc__.split("\n\n", 1)[1],
        "size": list(size),
        "seeds": list(seeds),
        "held_out": True,
        "targets": {"tracked_pct": TARGET_TRACKED_PCT, "IDSW_pct": TARGET_IDSW_PCT},
        "cbiou_buffers": list(CBIOU_BUFFERS),
        "summary": summary,
        "per_seed": per_seed,
        "mot15_static_cameras": mot15,
        "peer": peer_info,
    }
    for name, s in summary.items():
        print(f"{name:44s} {s}")
    write_result("bench_tracking_moving_quick" if quick else "bench_tracking_moving", payload)


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
