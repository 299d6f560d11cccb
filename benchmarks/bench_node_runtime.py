"""Claim (issue #19 item 8): the whole node fits the machine — 3 cameras at 10 Hz, real time.

Targets: the node (a process per camera chain + the fusion process + the supervisor) uses
≤ 1.5 of this machine's 2 cores on average while it streams, and frame → event latency
p99 ≤ 150 ms. Input: a simulated parking recording (``thermokit sim parking``: thermal
640×480, HDR 1280×800, colour at ``--color-scale`` of 6 MP; the config processes HDR at 0.5
and colour at 0.25 of the recorded size) replayed at its recorded pace (10 Hz) by
``run_node(..., recording=R)`` with ``examples/node-parking.yaml``.

Baseline, same recording, same run: the in-process ``thermokit.node.replay`` (no processes,
no sockets, as fast as possible, one OpenCV thread like each of the node's processes): its
CPU per camera frame. The runtime's CPU per camera
frame it processed over it is the price of the processes, protobuf and ZeroMQ (both read
the PNGs; per camera frame, because a chain that falls behind drops frames).

CPU is measured from ``/proc`` over every process of this benchmark's tree (the fork server's
children included), in the window from the first to the last frame set written; latencies
are the fusion's (capture of a set's earliest frame → its OOIs / events written and
published). The load average of the machine is recorded: other work on it slows the
chains, and a chain that falls behind drops (and counts) frames instead of adding latency.

    python -m benchmarks.bench_node_runtime [--recording R] [--seed 3] [--duration 20]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from benchmarks._common import write_result

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "node-parking.yaml"
TARGET_CORES = 1.5
TARGET_EVENT_P99_S = 0.150
_TICK = os.sysconf("SC_CLK_TCK")


def _tree_cpu_s(root: int) -> float:
    """CPU seconds (user + system) of ``root`` and all its live descendants, from /proc."""
    parent: dict[int, int] = {}
    cpu: dict[int, float] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(d)] = int(fields[1])
        cpu[int(d)] = (int(fields[11]) + int(fields[12])) / _TICK
    total = 0.0
    for pid, value in cpu.items():
        p = pid
        while p > 1:
            if p == root:
                total += value
                break
            p = parent.get(p, 0)
    return total


def _recording(path: Path | None, seed: int, duration_s: float, color_scale: float) -> Path:
    if path is not None and (path / "recording.yaml").is_file():
        return path
    from thermokit.sim import simulate

    out = path or Path(tempfile.mkdtemp(prefix="bench_node_runtime_")) / "R"
    print(f"rendering parking seed {seed}, {duration_s} s into {out} …")
    simulate(
        "parking", out, seed=seed, duration_s=duration_s, overwrite=True,
        color_scale=color_scale,
    )  # fmt: skip
    return out


def _baseline(folder: Path) -> dict[str, Any]:
    """The in-process replay: CPU seconds per frame set (one OpenCV thread, as the node's)."""
    import cv2

    from thermokit.node import NodeConfig, replay

    cv2.setNumThreads(1)

    out = Path(tempfile.mkdtemp(prefix="bench_node_replay_"))
    cfg = NodeConfig.load(EXAMPLE)
    from thermokit.node._resources import load_ground

    ground = load_ground(cfg, folder, list(cfg.cameras))  # outside the timing, as below
    cpu0, t0 = time.process_time(), time.perf_counter()
    summary = replay(folder, cfg, out, ground=ground)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - t0
    frames = sum(int(c["processed"]) + int(c["skipped"]) for c in summary.cameras.values())
    return {
        "frame_sets": summary.frame_sets,
        "camera_frames": frames,
        "events": summary.events,
        "cpu_s": round(cpu, 3),
        "wall_s": round(wall, 3),
        "cpu_ms_per_frame_set": round(1e3 * cpu / max(1, summary.frame_sets), 2),
        "cpu_ms_per_camera_frame": round(1e3 * cpu / max(1, frames), 2),
    }


def _runtime(folder: Path) -> dict[str, Any]:
    from thermokit.node._runtime import run_node

    out = Path(tempfile.mkdtemp(prefix="bench_node_run_"))
    oois = out / "oois.jsonl"
    marks: dict[str, tuple[float, float, int]] = {}
    done = threading.Event()
    me = os.getpid()

    def sample() -> None:  # CPU of the tree when the first / last frame set is written
        last_size = 0
        while not done.is_set():
            size = oois.stat().st_size if oois.is_file() else 0
            if size > last_size:
                lines = oois.read_text().count("\n") if size else 0
                mark = (time.monotonic(), _tree_cpu_s(me), lines)
                marks.setdefault("first", mark)
                # a write after the chains exited (the final flush) sees less CPU in the
                # live tree: the window ends at the last mark of the live node
                if mark[1] >= marks.get("last", mark)[1]:
                    marks["last"] = mark
                last_size = size
            time.sleep(0.25)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    summary = run_node(EXAMPLE, out=out, recording=folder)
    done.set()
    sampler.join(2)
    (t1, c1, _), (t2, c2, _) = marks["first"], marks["last"]
    f = summary.fusion
    window = t2 - t1
    cores = (c2 - c1) / window if window > 0 else float("nan")
    sets_in_window = int(f.get("frame_sets", 0))
    chains = {
        name.removeprefix("chain/"): {
            k: int(p.counters.get(k, 0))
            for k in ("frames_read", "frames_processed", "frames_dropped", "frames_bad")
        }
        | {"restarts": p.restarts, "cpu_s": round(p.cpu_s, 2)}
        for name, p in summary.processes.items()
        if name.startswith("chain/")
    }
    processed = sum(c["frames_processed"] + c["frames_bad"] for c in chains.values())
    return {
        "wall_s": round(summary.wall_s, 2),
        "camera_frames_processed": processed,
        "cpu_ms_per_camera_frame": round(1e3 * (c2 - c1) / max(1, processed), 2),
        "streaming_window_s": round(window, 2),
        "cores_streaming": round(cores, 3),
        "cores_whole_run_incl_startup": round(summary.cores, 3),
        "frame_sets": sets_in_window,
        "partial_sets": int(f.get("partial_sets", 0)),
        "dropped_sets": int(f.get("dropped_sets", 0)),
        "events": int(f.get("events", 0)),
        "cpu_ms_per_frame_set": round(1e3 * (c2 - c1) / max(1, sets_in_window), 2),
        "latency_p50_ms": round(1e3 * f.get("latency_p50_s", 0), 1),
        "latency_p99_ms": round(1e3 * f.get("latency_p99_s", 0), 1),
        "event_latency_p50_ms": round(1e3 * f.get("event_latency_p50_s", 0), 1),
        "event_latency_p99_ms": round(1e3 * f.get("event_latency_p99_s", 0), 1),
        "event_sets": int(f.get("event_sets", 0)),
        "chains": chains,
        "fusion_cpu_s": round(summary.processes["fusion"].cpu_s, 2),
        "output": str(out),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--recording", type=Path, default=None)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--color-scale", type=float, default=0.125)
    args = ap.parse_args()
    folder = _recording(args.recording, args.seed, args.duration, args.color_scale)
    load_before = os.getloadavg()
    runtime = _runtime(folder)
    load_after = os.getloadavg()
    base = _baseline(folder)
    ratio = runtime["cpu_ms_per_camera_frame"] / base["cpu_ms_per_camera_frame"]
    p99 = runtime["event_latency_p99_ms"] / 1e3 if runtime["event_sets"] else None
    result = {
        "recording": str(folder),
        "config": EXAMPLE.name,
        "load_average_1min_before_after": [round(load_before[0], 2), round(load_after[0], 2)],
        "runtime": runtime,
        "baseline_in_process_replay": base,
        "runtime_cpu_per_camera_frame_over_replay": round(ratio, 2),
        "targets": {"cores": TARGET_CORES, "event_latency_p99_s": TARGET_EVENT_P99_S},
        "meets_cores": runtime["cores_streaming"] <= TARGET_CORES,
        "meets_event_latency_p99": None if p99 is None else p99 <= TARGET_EVENT_P99_S,
    }
    print(json.dumps(result, indent=2))
    write_result("bench_node_runtime", result)


if __name__ == "__main__":
    main()
