"""Detection + tracking claims: MOTA on real MOT15 detections, update speed, hot-spot speed.

Run from the repository root: ``python -m benchmarks.bench_tracking``.

1. ByteTrack with its library defaults (chosen by ``bench_tracking_cv``) on the real MOT15
   public (Faster R-CNN) detections of TUD-Campus, TUD-Stadtmitte (25 fps), PETS09-S2L1 and
   ADL-Rundle-6 (``frame_rate.txt``), evaluated with trackeval (HOTA / CLEAR / Identity, IoU
   0.5), next to SORT's published figure, the reference ByteTrack constants, a naive
   IoU-greedy tracker, and the peer (Roboflow ``trackers`` ByteTrack, default settings).
2. Tracker update time with 20 targets (median of 7 runs after warm-up) vs the naive tracker.
3. Hot-spot detection time on a synthetic 770×240 °C panorama vs a plain threshold +
   ``cv2.connectedComponentsWithStats`` baseline.
"""

from __future__ import annotations

import importlib.metadata
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._common import median_time_s, write_result
from thermokit.detect import Detections, HotSpotDetector, read_mot
from thermokit.track import BYTETRACK_REFERENCE, ByteTrack, box_iou, evaluate_mot, track_sequence

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mot15"
# Target MOTA: SORT's README table (MOT devkit) lists TUD-Campus 62.7 only of these four;
# 70.6 for TUD-Stadtmitte was in this benchmark before, its source is not SORT's README.
SEQUENCES = {"TUD-Campus": 62.7, "TUD-Stadtmitte": 70.6, "PETS09-S2L1": None, "ADL-Rundle-6": None}
SORT_PAPER = {"TUD-Campus": {"MOTA": 62.7, "MOTP": 73.7, "IDSW": 6, "FP": 15, "FN": 113}}
FRAME_RATE = 25.0  # TUD-*: no frame_rate.txt
# The library defaults (chosen by leave-one-out CV, bench_tracking_cv.py).
BENCH_CONFIG: dict[str, Any] = {}


# -- baselines ---------------------------------------------------------------------------


class GreedyIoUTracker:
    """Naive baseline: greedy IoU matching to the last box of each track, no motion model."""

    def __init__(self, iou_threshold: float = 0.3, max_age: int = 5) -> None:
        self.iou_threshold, self.max_age = iou_threshold, max_age
        self.boxes = np.zeros((0, 4))
        self.ids = np.zeros(0, np.int64)
        self.age = np.zeros(0, np.int64)
        self.next_id = 1

    def update(self, dets: Detections) -> Detections:
        boxes = dets.xyxy.astype(np.float64)
        iou = box_iou(self.boxes, boxes)
        out_ids = np.full(len(boxes), -1, np.int64)
        used_t: set[int] = set()
        if iou.size:
            for flat in np.argsort(-iou, axis=None):
                t, d = divmod(int(flat), iou.shape[1])
                if iou[t, d] < self.iou_threshold:
                    break
                if t in used_t or out_ids[d] >= 0:
                    continue
                used_t.add(t)
                out_ids[d] = self.ids[t]
        self.age += 1
        matched_t = np.array(sorted(used_t), np.int64)
        d_of = {int(i): k for k, i in enumerate(out_ids) if i >= 0}
        for t in matched_t:
            self.boxes[t] = boxes[d_of[int(self.ids[t])]]
            self.age[t] = 0
        new = np.flatnonzero(out_ids < 0)
        out_ids[new] = np.arange(self.next_id, self.next_id + len(new))
        self.next_id += len(new)
        self.boxes = np.concatenate([self.boxes, boxes[new]])
        self.ids = np.concatenate([self.ids, out_ids[new]])
        self.age = np.concatenate([self.age, np.zeros(len(new), np.int64)])
        keep = self.age <= self.max_age
        self.boxes, self.ids, self.age = self.boxes[keep], self.ids[keep], self.age[keep]
        return dets.with_tracker_id(out_ids)


def threshold_cc_baseline(image: np.ndarray, threshold_c: float = 24.0) -> int:
    """Plain baseline: fixed threshold + connected components, no cleaning/splitting/stats."""
    mask = (image >= threshold_c).view(np.uint8)
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    return int(np.count_nonzero(stats[1:, cv2.CC_STAT_AREA] >= 20))


# -- the peer -----------------------------------------------------------------------------


def load_peer() -> tuple[Any, dict[str, Any]]:
    """Roboflow ``trackers`` ByteTrack, if it imports without a second OpenCV."""
    info: dict[str, Any] = {"package": "trackers"}
    try:
        info["version"] = importlib.metadata.version("trackers")
    except importlib.metadata.PackageNotFoundError:
        info.update(available=False, reason="trackers is not installed (pip install --no-deps)")
        return None, info
    try:
        import supervision as sv
        from trackers import ByteTrackTracker
    except ImportError as exc:
        info.update(
            available=False,
            reason=(
                f"cannot import: {exc}. trackers imports supervision at module level; "
                "supervision is kept out of the venv. To run the peer, install supervision "
                "with --no-deps into a separate folder and put it on PYTHONPATH."
            ),
        )
        return None, info
    location = Path(sv.__file__).resolve().parent.parent
    info.update(
        available=True,
        supervision_version=sv.__version__,
        supervision_location=str(location),
        supervision_in_venv=location.is_relative_to(Path(sys.prefix).resolve()),
        settings="defaults (lost_track_buffer 30, activation 0.7, high 0.6, min IoU 0.1, "
        "2 consecutive frames), frame_rate = 25",
    )
    return (sv, ByteTrackTracker), info


class PeerAdapter:
    """thermokit Detections in, tracked thermokit Detections out (tracker_id >= 0 only)."""

    def __init__(self, peer: tuple[Any, Any], frame_rate: float = FRAME_RATE) -> None:
        self.sv, cls = peer
        self.tracker = cls(frame_rate=frame_rate)

    def update(self, dets: Detections) -> Detections:
        sv_dets = self.sv.Detections(
            xyxy=dets.xyxy.astype(np.float64),
            confidence=dets.confidence.astype(np.float64),
            class_id=np.zeros(len(dets), int),
        )
        out = self.tracker.update(sv_dets)
        ids = np.asarray(out.tracker_id if out.tracker_id is not None else [], np.int64)
        keep = ids >= 0
        return Detections(
            np.asarray(out.xyxy, np.float32).reshape(-1, 4)[keep],
            np.asarray(out.confidence, np.float32)[keep] if len(out) else None,
            tracker_id=ids[keep],
        )


# -- 1. MOTA on MOT15 ---------------------------------------------------------------------


def _metrics(r: dict[str, Any]) -> dict[str, Any]:
    keys = ("MOTA", "IDF1", "HOTA", "MOTP", "IDSW", "FP", "FN")
    return {k: round(r[k], 2) if isinstance(r[k], float) else r[k] for k in keys}


def bench_mot(peer: tuple[Any, Any] | None) -> dict[str, Any]:
    if not DATA.is_dir():
        return {"skipped": f"{DATA} is absent"}
    out: dict[str, Any] = {
        "setting": {
            "frame_rate": "frame_rate.txt, else 25",
            "bytetrack": "library defaults",
            "gt": "rows with conf 0 ignored (MOT15 devkit); no class filtering",
            "scores": "used as they are: they lie in [0.5, 1] (the detector's own 0.5 cut), "
            "on ByteTrack's [0, 1] scale, so no normalisation",
        },
        "sequences": {},
    }
    for seq, target in SEQUENCES.items():
        det = read_mot(DATA / seq / "det.txt")
        gt = read_mot(DATA / seq / "gt.txt")
        n = max(gt)
        rate_file = DATA / seq / "frame_rate.txt"
        rate = float(rate_file.read_text().split()[0]) if rate_file.exists() else FRAME_RATE
        scores = np.concatenate([d.confidence for d in det.values()])
        runs: dict[str, Any] = {}

        def run(tracker: Any, det: dict = det, gt: dict = gt, n: int = n) -> dict[str, Any]:
            t0 = time.perf_counter()
            pred = track_sequence(det, tracker, num_frames=n)
            ms = (time.perf_counter() - t0) * 1e3
            return {**_metrics(evaluate_mot(gt, pred, num_frames=n)), "time_ms": round(ms, 1)}

        runs["thermokit ByteTrack (library defaults)"] = run(
            ByteTrack(frame_rate=rate, **BENCH_CONFIG)
        )
        runs["thermokit ByteTrack (reference constants)"] = run(
            ByteTrack(frame_rate=rate, **BYTETRACK_REFERENCE)
        )
        runs["thermokit ByteTrack (defaults, detection boxes)"] = run(
            ByteTrack(frame_rate=rate, output_boxes="detection", **BENCH_CONFIG)
        )
        runs["naive greedy-IoU tracker"] = run(GreedyIoUTracker())
        if peer is not None:
            runs["peer: trackers ByteTrackTracker (defaults)"] = run(
                PeerAdapter(peer, frame_rate=rate)
            )
        ours = runs["thermokit ByteTrack (library defaults)"]["MOTA"]
        peer_mota = runs.get("peer: trackers ByteTrackTracker (defaults)", {}).get("MOTA")
        met = (target is None or ours >= target) and (peer_mota is None or ours >= peer_mota)
        out["sequences"][seq] = {
            "frames": n,
            "frame_rate": rate,
            "detections": int(scores.size),
            "score_range": [round(float(scores.min()), 4), round(float(scores.max()), 4)],
            "target_MOTA": target,
            "target": "MOTA >= target_MOTA (if any) and >= the peer's",
            "target_met": bool(met),
            "runs": runs,
            **({"SORT_paper": SORT_PAPER[seq]} if seq in SORT_PAPER else {}),
        }
    return out


# -- 2. update speed ------------------------------------------------------------------------


def _moving_targets(n: int = 20, frames: int = 250, seed: int = 7) -> list[Detections]:
    rng = np.random.default_rng(seed)
    pos = rng.uniform([60, 60], [1800, 1000], (n, 2))
    vel = rng.normal(0, 3, (n, 2))
    wh = rng.uniform([30, 80], [60, 160], (n, 2))
    out = []
    for t in range(frames):
        c = pos + vel * t + rng.normal(0, 1.0, (n, 2))
        xyxy = np.concatenate([c - wh / 2, c + wh / 2], axis=1).astype(np.float32)
        out.append(Detections(xyxy, rng.uniform(0.3, 1.0, n).astype(np.float32)))
    return out


def _update_time_s(make: Any, frames: list[Detections], warm: int = 50, runs: int = 7) -> float:
    """Median over runs of the mean update time after ``warm`` warm-up frames."""
    times = []
    for _ in range(runs + 1):  # the first run is a warm-up of the interpreter / caches
        tracker = make()
        for f in frames[:warm]:
            tracker.update(f)
        t0 = time.perf_counter()
        for f in frames[warm:]:
            tracker.update(f)
        times.append((time.perf_counter() - t0) / (len(frames) - warm))
    return statistics.median(times[1:])


def bench_speed(peer: tuple[Any, Any] | None) -> dict[str, Any]:
    frames = _moving_targets()
    ours = _update_time_s(ByteTrack, frames)
    naive = _update_time_s(GreedyIoUTracker, frames)
    out: dict[str, Any] = {
        "targets": 20,
        "method": "mean update over 200 frames after 50 warm-up frames; median of 7 runs",
        "thermokit_bytetrack_ms": round(ours * 1e3, 4),
        "naive_greedy_iou_ms": round(naive * 1e3, 4),
        "naive_over_ours": round(naive / ours, 2),
        "target_ms": 0.2,
        "target_met": bool(ours * 1e3 <= 0.2),
    }
    if peer is not None:
        peer_t = _update_time_s(lambda: PeerAdapter(peer), frames)
        out["peer_trackers_bytetrack_ms"] = round(peer_t * 1e3, 4)
        out["peer_over_ours"] = round(peer_t / ours, 2)
    return out


# -- 3. hot-spot detection speed -----------------------------------------------------------


def synthetic_panorama(seed: int = 3, width: int = 770, height: int = 240) -> np.ndarray:
    """°C panorama: cool graded background, 10 warm people (one across the seam), a NaN gap."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:height, 0:width]
    image = 16.0 + 4.0 * rows / height + rng.normal(0, 0.3, (height, width))
    for u in np.r_[np.linspace(40, 700, 9), width - 5]:
        v, h = rng.uniform(120, 150), rng.uniform(70, 100)
        du = (cols - u + width / 2) % width - width / 2  # cyclic column distance
        body = (du / (0.17 * h)) ** 2 + ((rows - v) / (h / 2)) ** 2 < 1
        head = (du / (0.09 * h)) ** 2 + ((rows - (v - 0.55 * h)) / (0.1 * h)) ** 2 < 1
        image[body] = rng.uniform(29, 32) + rng.normal(0, 0.4, body.sum())
        image[head] = 34.0 + rng.normal(0, 0.3, head.sum())
    image[:, 380:384] = np.nan  # an invalid sector between two cameras
    return image.astype(np.float32)


def bench_hotspot() -> dict[str, Any]:
    image = synthetic_panorama()
    detector = HotSpotDetector(wrap=True)
    dets = detector(image)
    ours = median_time_s(lambda: detector(image), runs=7, warmup=5, inner=50)
    base = median_time_s(lambda: threshold_cc_baseline(image), runs=7, warmup=5, inner=50)
    return {
        "image": "770x240 float32 °C, 10 people (one across the seam), 4 NaN columns",
        "detections": len(dets),
        "wrapping_detections": int(np.count_nonzero(dets.xyxy[:, 2] > image.shape[1] - 0.5)),
        "thermokit_hotspot_ms": round(ours * 1e3, 3),
        "baseline_threshold_cc_ms": round(base * 1e3, 3),
        "ours_over_baseline": round(ours / base, 2),
        "target_ms": 2.0,
        "target_met": bool(ours * 1e3 <= 2.0),
    }


def _opencv_distributions() -> list[str]:
    names = []
    for dist in importlib.metadata.distributions():
        name = dist.metadata["Name"] or ""
        if name.lower().startswith("opencv"):
            names.append(f"{name} {dist.version}")
    return sorted(names)


def main() -> None:
    peer, peer_info = load_peer()
    payload = {
        "opencv_distributions": _opencv_distributions(),
        "peer": peer_info,
        "mot15": bench_mot(peer),
        "update_speed": bench_speed(peer),
        "hotspot_speed": bench_hotspot(),
    }
    for seq, res in payload["mot15"].get("sequences", {}).items():
        print(f"{seq}: target MOTA {res['target_MOTA']}, met: {res['target_met']}")
        for name, m in res["runs"].items():
            print(
                f"  {name:58s} MOTA {m['MOTA']:6.2f}  IDF1 {m['IDF1']:6.2f}  HOTA {m['HOTA']:6.2f}"
            )
    s, h = payload["update_speed"], payload["hotspot_speed"]
    print(
        f"update, 20 targets: ours {s['thermokit_bytetrack_ms']:.3f} ms, naive "
        f"{s['naive_greedy_iou_ms']:.3f} ms (naive/ours {s['naive_over_ours']})"
        + (f", peer {s['peer_trackers_bytetrack_ms']:.3f} ms" if "peer_over_ours" in s else "")
    )
    print(
        f"hot-spot 770x240: ours {h['thermokit_hotspot_ms']:.3f} ms, threshold+CC "
        f"{h['baseline_threshold_cc_ms']:.3f} ms (ours/baseline {h['ours_over_baseline']})"
    )
    if not peer_info.get("available"):
        print(f"peer not run: {peer_info['reason']}")
    write_result("bench_tracking", payload)


if __name__ == "__main__":
    main()
