"""Claim (issue #19 item 5): the per-camera chain is fast enough for the node's CPU.

Targets, one core (``cv2.setNumThreads(1)``): the thermal 640×480 chain ≤ 8 ms per frame, the
1 MP (1280×800 HDR) chain ≤ 25 ms per frame — the whole chain of ``examples/node-parking.yaml``
(undistort, stabilise, foreground, blobs, reference point, ground, temperature, WGS84) at full
resolution. Baseline, same frames, same run: a plain ``cv2.createBackgroundSubtractorMOG2`` +
``cv2.findContours`` + bounding boxes on the raw frame (no undistortion, no stabilisation, no
metres) — what a chain costs over the bare minimum.

Frames: a simulated parking recording (``thermokit sim parking``; rendered once into
``--recording`` or a temporary folder). Per-frame times after the first ``--warmup`` frames;
median and p90.

    python -m benchmarks.bench_node_chain [--recording R] [--frames 40] [--seed 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._common import write_result
from thermokit.io import ImageFrame, Recording
from thermokit.node import NodeConfig, build_chain

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "node-parking.yaml"
TARGET_MS = {"thermal": 8.0, "hdr": 25.0}


def _recording(path: Path | None, seed: int, duration_s: float) -> Path:
    if path is not None and (path / "recording.yaml").is_file():
        return path
    from thermokit.sim import simulate

    out = path or Path(tempfile.mkdtemp(prefix="bench_node_chain_")) / "R"
    print(f"rendering parking seed {seed}, {duration_s} s into {out} …")
    simulate("parking", out, seed=seed, duration_s=duration_s, overwrite=True, color_scale=0.125)
    return out


class Mog2Contours:
    """The baseline: MOG2 on the raw 8-bit frame, external contours, their bounding boxes."""

    def __init__(self, thermal: bool) -> None:
        self.mog = cv2.createBackgroundSubtractorMOG2(300, 16.0, False)
        self.thermal = thermal

    def __call__(self, frame: ImageFrame) -> list[tuple[int, int, int, int]]:
        image = frame.image
        if self.thermal:
            g = np.clip((image + 20.0) * 4.0, 0, 255).astype(np.uint8)  # fixed −20 … 44 °C
        else:
            g = np.clip(np.log2(image.astype(np.float32) + 16.0) * 16.0, 0, 255).astype(np.uint8)
        mask = self.mog.apply(g)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        return [cv2.boundingRect(c) for c in contours if cv2.contourArea(c) >= 20]


def _time(fn: Any, frames: list[Any], warmup: int) -> np.ndarray:
    times = []
    for i, f in enumerate(frames):
        t0 = time.perf_counter()
        fn(f)
        if i >= warmup:
            times.append(time.perf_counter() - t0)
    return np.array(times) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--recording", type=Path, default=None)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    folder = _recording(args.recording, args.seed, max(2.0, args.frames / 10 + 0.5))
    rec = Recording.open(folder)
    cfg = NodeConfig.load(EXAMPLE)
    from thermokit.node._resources import load_ground

    ground = load_ground(cfg, folder, ["thermal", "hdr"])
    results: dict[str, Any] = {}
    for cam in ("thermal", "hdr"):
        cfg.cameras[cam]["scale"] = 1.0  # the claim is about the full-resolution chain
        chain = build_chain(cfg, cam, folder, ground=ground)
        frames = [f for _, f in zip(range(args.frames), rec.images(cam), strict=False)]
        w, h = frames[0].image.shape[1], frames[0].image.shape[0]
        chain_ms = _time(chain.process, frames, args.warmup)
        base = Mog2Contours(cam == "thermal")
        base_ms = _time(base, frames, args.warmup)
        med, base_med = float(np.median(chain_ms)), float(np.median(base_ms))
        results[cam] = {
            "resolution_wh": [w, h],
            "frames_timed": int(chain_ms.size),
            "chain_ms_median": round(med, 2),
            "chain_ms_p90": round(float(np.percentile(chain_ms, 90)), 2),
            "baseline_mog2_contours_ms_median": round(base_med, 2),
            "chain_over_baseline": round(med / base_med, 2),
            "target_ms": TARGET_MS[cam],
            "meets_target": med <= TARGET_MS[cam],
            "observations": chain.stats["observations"],
            "skipped": chain.stats["skipped"],
        }
        print(f"{cam} {w}x{h}: chain {med:.2f} ms (p90 {results[cam]['chain_ms_p90']}), "
              f"MOG2+contours {base_med:.2f} ms, target ≤ {TARGET_MS[cam]} ms")  # fmt: skip
    write_result(
        "bench_node_chain",
        {"recording": str(folder), "threads": 1, "config": str(EXAMPLE.name), "results": results},
    )


if __name__ == "__main__":
    main()
