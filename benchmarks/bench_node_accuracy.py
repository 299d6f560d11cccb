"""Claims (issue #19 items 5–7): the node localises and reports what happens on a parking lot.

Targets, against ``R/groundtruth/`` of ``thermokit sim parking`` (30 s):

1. **Localisation**: people within 40 m of the mast: median ≤ 0.25 m, p95 ≤ 0.75 m; cars:
   median ≤ 0.5 m. Per frame, the reported OOIs that a camera detected at that frame are
   matched to the true objects (Hungarian on distance, within 2 m); errors are the
   horizontal distances of matched pairs; ``coverage`` is the fraction of true samples
   (within 40 m, in view) matched.
2. **Events**: arrive / leave vs ``groundtruth/events.csv``: precision and recall ≥ 0.95, a
   match being the same type, zone and class within 1 s (Hungarian on |Δt|).

The node runs exactly as the check runs it: ``replay(R, examples/node-parking.yaml)`` (the
ground calibrated from ``R/survey/``). Baseline, same recordings, same run: thermal only,
bottom-centre of the box without the car footprint and without fusion (one camera).

The node's thresholds were chosen on seed 1 (``--tune-seeds``); the figures that count are
those of the held-out seeds (``--seeds``, default 2 and 3).

    python -m benchmarks.bench_node_accuracy [--seeds 2 3] [--tune-seeds 1] [--duration 30]
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from benchmarks._common import write_result
from thermokit.node import NodeConfig, replay

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "node-parking.yaml"
RANGE_M = 40.0
MATCH_M = 2.0
EVENT_S = 1.0


def _render(seed: int, duration_s: float, cache: Path) -> Path:
    out = cache / f"parking_s{seed}_d{duration_s:g}"
    if (out / "recording.yaml").is_file():
        return out
    from thermokit.sim import simulate

    print(f"rendering parking seed {seed} ({duration_s} s) into {out} …")
    simulate("parking", out, seed=seed, duration_s=duration_s, overwrite=True, color_scale=0.125)
    return out


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def _mast_xy(folder: Path) -> np.ndarray:
    rows = _read_csv(folder / "groundtruth" / "camera_poses.csv")
    r = rows[0]
    return np.array([float(r["x_m"]), float(r["y_m"])])


def localisation(folder: Path, out: Path) -> dict[str, Any]:
    truth = _read_csv(folder / "groundtruth" / "tracks.csv")
    mast = _mast_xy(folder)
    by_t: dict[float, list[tuple[str, np.ndarray]]] = {}
    for r in truth:
        xy = np.array([float(r["x_m"]), float(r["y_m"])])
        if np.hypot(*(xy - mast)) <= RANGE_M:
            by_t.setdefault(round(float(r["time_s"]), 3), []).append((r["class"], xy))
    oois: dict[float, list[np.ndarray]] = {}
    for line in (out / "oois.jsonl").read_text().splitlines():
        o = json.loads(line)
        if o["cameras"]:
            oois.setdefault(round(o["t"], 3), []).append(np.array([o["x_m"], o["y_m"]]))
    t_node = np.array(sorted(oois))
    errors: dict[str, list[float]] = {"person": [], "car": []}
    samples: dict[str, int] = {"person": 0, "car": 0}
    for t, objs in by_t.items():
        for cls, _ in objs:
            samples[cls] = samples.get(cls, 0) + 1
        if not len(t_node):
            continue
        k = int(np.argmin(np.abs(t_node - t)))
        if abs(t_node[k] - t) > 0.03:
            continue
        det = np.array(oois[float(t_node[k])])
        tru = np.array([xy for _, xy in objs])
        d = np.hypot(*(tru[:, None, :] - det[None]).transpose(2, 0, 1))
        rows, cols = linear_sum_assignment(d)
        for r, c in zip(rows, cols, strict=True):
            if d[r, c] <= MATCH_M:
                errors.setdefault(objs[r][0], []).append(float(d[r, c]))
    res: dict[str, Any] = {}
    for cls, e in errors.items():
        a = np.array(e)
        res[cls] = {
            "samples": samples.get(cls, 0),
            "matched": int(a.size),
            "coverage": round(a.size / max(samples.get(cls, 0), 1), 3),
            "median_m": round(float(np.median(a)), 3) if a.size else None,
            "p95_m": round(float(np.percentile(a, 95)), 3) if a.size else None,
        }
    return res


def events(folder: Path, out: Path) -> dict[str, Any]:
    truth = [
        r
        for r in _read_csv(folder / "groundtruth" / "events.csv")
        if r["type"] in ("arrive", "leave")
    ]
    node = [json.loads(s) for s in (out / "events.jsonl").read_text().splitlines()]
    node = [e for e in node if e["type"] in ("arrive", "leave")]

    def match(with_class: bool) -> tuple[int, list[float]]:
        if not truth or not node:
            return 0, []
        cost = np.full((len(truth), len(node)), 1e6)
        for i, g in enumerate(truth):
            for j, e in enumerate(node):
                same = g["type"] == e["type"] and g["zone"] == e["zone"]
                if with_class:
                    same = same and g["class"] == e["class"]
                dt = abs(float(g["time_s"]) - e["t"])
                if same and dt <= EVENT_S:
                    cost[i, j] = dt
        r, c = linear_sum_assignment(cost)
        ok = cost[r, c] < 1e6
        return int(ok.sum()), [float(x) for x in cost[r, c][ok]]

    res: dict[str, Any] = {"truth": len(truth), "reported": len(node)}
    for name, wc in (("with_class", True), ("type_zone_only", False)):
        tp, dts = match(wc)
        res[name] = {
            "matched": tp,
            "precision": round(tp / max(len(node), 1), 3),
            "recall": round(tp / max(len(truth), 1), 3),
            "dt_median_s": round(float(np.median(dts)), 3) if dts else None,
        }
    return res


def _baseline_config(cfg: NodeConfig) -> NodeConfig:
    base = copy.deepcopy(cfg)
    base.cameras = {"thermal": base.cameras["thermal"]}
    base.fusion = {**base.fusion, "car_footprint": False}
    return base


def run_seed(seed: int, duration_s: float, cache: Path) -> dict[str, Any]:
    folder = _render(seed, duration_s, cache)
    cfg = NodeConfig.load(EXAMPLE)
    out: dict[str, Any] = {"seed": seed}
    for name, c in (("node", cfg), ("baseline_thermal_bottom_centre", _baseline_config(cfg))):
        d = cache / f"out_s{seed}_{name}"
        summary = replay(folder, c, d)
        out[name] = {
            "localisation": localisation(folder, d),
            "events": events(folder, d),
            "skipped": {k: v["skipped"] for k, v in summary.cameras.items()},
            "replay_s": round(summary.seconds, 1),
        }
        print(f"seed {seed} {name}: {json.dumps(out[name])}")
    return out


def _verdict(held: list[dict[str, Any]]) -> dict[str, Any]:
    def worst(path: list[str], fn: Any) -> Any:
        vals = []
        for r in held:
            v: Any = r["node"]
            for p in path:
                v = v.get(p) if isinstance(v, dict) else None
            vals.append(v)
        vals = [v for v in vals if v is not None]
        return fn(vals) if vals else None

    return {
        "person_median_m": worst(["localisation", "person", "median_m"], max),
        "person_p95_m": worst(["localisation", "person", "p95_m"], max),
        "car_median_m": worst(["localisation", "car", "median_m"], max),
        "event_precision": worst(["events", "with_class", "precision"], min),
        "event_recall": worst(["events", "with_class", "recall"], min),
        "targets": {
            "person_median_m": 0.25,
            "person_p95_m": 0.75,
            "car_median_m": 0.5,
            "event_precision": 0.95,
            "event_recall": 0.95,
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--tune-seeds", type=int, nargs="*", default=[1])
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument(
        "--cache", type=Path, default=Path(tempfile.gettempdir()) / "bench_node_accuracy"
    )
    args = ap.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    tuned = [run_seed(s, args.duration, args.cache) for s in args.tune_seeds]
    held = [run_seed(s, args.duration, args.cache) for s in args.seeds]
    write_result(
        "bench_node_accuracy",
        {
            "duration_s": args.duration,
            "config": EXAMPLE.name,
            "tuned_on": tuned,
            "held_out": held,
            "held_out_worst": _verdict(held),
        },
    )


if __name__ == "__main__":
    main()
