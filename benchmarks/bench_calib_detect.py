"""Claim: board detection's early exits make frames without a board ≥ 3× faster.

Frames with one are faster too, for every board kind, without losing a detection or accuracy.

Data: the ``thermokit.sim`` calibration recordings of ``bench_calib_rig`` (PanoTherm rig,
4 cameras × 148 frames, of which 25–35 per camera show the whole board), one per board kind
of ``benchmarks._calib_common.BOARDS``, cached in a temporary folder or ``--cache DIR``.

Two variants in the same run, on the same frames:

- ``ours``: :func:`thermokit.calib.detect_views` as shipped;
- ``baseline``: the same with the early exits disabled — every crowded candidate set up to
  ``8 n + 50`` blobs searched by ``cv2.findCirclesGrid`` (no search of separate crowds),
  CLAHE tried on every frame (the detection path before the early exits; the exact
  speed-ups — vectorised validation, shared MSER regions — stay on, so the ratio
  understates the gain over the previous code).

Per variant: detected views per camera, the point RMS against the recording's true
projections (``groundtruth/corners.csv``, up to the board's symmetries), the frames both
detect with identical points, and frames/s on frames with and without a fully visible
board (median of ≥ 5 runs over ``--timing-frames`` frames of each kind, one thread).

    python -m benchmarks.bench_calib_detect [--boards KIND …] [--seed 1] [--stride 2]
        [--timing-frames 8] [--cache DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._calib_common import BOARDS, merged_boards, simulated_recording
from benchmarks._common import median_time_s, write_result
from thermokit.boards import BoardSpec
from thermokit.calib import _detect_circles, _detection, board_symmetries, detect_views, find_board
from thermokit.io import Recording


@contextlib.contextmanager
def early_exits_disabled() -> Iterator[None]:
    """The detection path before the early exits (see the module docstring)."""
    saved = (
        _detect_circles._MAX_CANDIDATES_FACTOR,
        _detect_circles._MAX_CANDIDATES_EXTRA,
        _detection.CLAHE_MIN_STEP_NOISE,
    )
    _detect_circles._MAX_CANDIDATES_FACTOR, _detect_circles._MAX_CANDIDATES_EXTRA = 8, 50
    _detection.CLAHE_MIN_STEP_NOISE = float("-inf")
    try:
        yield
    finally:
        (
            _detect_circles._MAX_CANDIDATES_FACTOR,
            _detect_circles._MAX_CANDIDATES_EXTRA,
            _detection.CLAHE_MIN_STEP_NOISE,
        ) = saved


def true_points(rec: Recording, board: BoardSpec) -> dict[str, np.ndarray]:
    """``camera/frame`` → (N, 2) true projections, for frames showing the whole board."""
    c = rec.groundtruth.corners
    assert c is not None
    out = {}
    for cid in rec.camera_ids:
        m = (c["camera_id"] == cid) & (c["target"] == "board") & (c["visible"] == 1)
        for fi in np.unique(c["frame_index"][m]):
            mm = m & (c["frame_index"] == fi)
            if mm.sum() == board.n_points:
                order = np.argsort(c["point_index"][mm])
                out[f"{cid}/{int(fi)}"] = np.stack([c["u_px"][mm][order],
                                                    c["v_px"][mm][order]], 1)  # fmt: skip
    return out


def _rms(board: BoardSpec, uv: np.ndarray, truth: np.ndarray) -> float:
    return min(float(np.sqrt(np.mean(np.sum((uv[p] - truth) ** 2, axis=1))))
               for p in board_symmetries(board))  # fmt: skip


def run_variant(frames: list, board: BoardSpec, truth: dict[str, np.ndarray]) -> dict[str, Any]:
    dets, _ = detect_views(frames, board)
    per_cam: dict[str, int] = {}
    for d in dets:
        per_cam[d.source.split("/")[0]] = per_cam.get(d.source.split("/")[0], 0) + 1
    errors = [_rms(board, d.image_points, truth[d.source]) for d in dets if d.source in truth]
    return {
        "detected": len(dets),
        "detected_per_camera": per_cam,
        "detected_without_truth": sum(d.source not in truth for d in dets),
        "rms_px": {"mean": float(np.mean(errors)), "worst": float(np.max(errors))}
        if errors
        else None,
        "points": {d.source: d.image_points for d in dets},
    }


def frames_per_s(frames: list, board: BoardSpec) -> float:
    def once() -> None:
        for f in frames:
            find_board(f, board)

    return len(frames) / median_time_s(once, runs=5, warmup=1)


def run_board(rec: Recording, board: BoardSpec, stride: int, n_timing: int) -> dict[str, Any]:
    truth = true_points(rec, board)
    frames = [f for cid in rec.camera_ids for k, f in enumerate(rec.frames(cid)) if k % stride == 0]
    with_board = [f for f in frames if f"{f.camera_id}/{f.frame_index}" in truth]
    without = [f for f in frames if f"{f.camera_id}/{f.frame_index}" not in truth]
    pick = np.random.default_rng(0)
    timing = {
        "board": [with_board[i] for i in sorted(pick.choice(len(with_board), n_timing, False))],
        "no_board": [without[i] for i in sorted(pick.choice(len(without), n_timing, False))],
    }
    out: dict[str, Any] = {"frames": len(frames), "frames_with_board": len(with_board)}
    for name, ctx in (("ours", contextlib.nullcontext()), ("baseline", early_exits_disabled())):
        with ctx:
            row = run_variant(frames, board, truth)
            row["frames_per_s"] = {k: frames_per_s(v, board) for k, v in timing.items()}
        out[name] = row
    ours, base = out["ours"].pop("points"), out["baseline"].pop("points")
    both = set(ours) & set(base)
    out["comparison"] = {
        "lost": sorted(set(base) - set(ours)),
        "gained": sorted(set(ours) - set(base)),
        "identical_points": sum(np.array_equal(ours[s], base[s]) for s in both),
        "max_point_change_px": max(
            (float(np.abs(ours[s] - base[s]).max()) for s in both), default=0.0
        ),
        "speedup": {
            k: out["ours"]["frames_per_s"][k] / out["baseline"]["frames_per_s"][k] for k in timing
        },
    }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--boards", nargs="+", default=list(BOARDS), choices=list(BOARDS))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--stride", type=int, default=2, help="every k-th frame per camera")
    parser.add_argument("--timing-frames", type=int, default=8)
    parser.add_argument("--cache", type=Path, default=None)
    args = parser.parse_args()
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="tk_bench_det_") as tmp:
        cache = args.cache or Path(tmp)
        for kind in args.boards:
            board = BoardSpec.parse(BOARDS[kind])
            rec = simulated_recording(cache, args.seed, str(board))
            row = run_board(rec, board, args.stride, args.timing_frames)
            cmp_, o, b = row["comparison"], row["ours"], row["baseline"]
            print(f"{board}: detected {o['detected']} (baseline {b['detected']}), lost "
                  f"{len(cmp_['lost'])}, gained {len(cmp_['gained'])}, rms "
                  f"{o['rms_px']['mean']:.4f}/{o['rms_px']['worst']:.4f} px (baseline "
                  f"{b['rms_px']['mean']:.4f}/{b['rms_px']['worst']:.4f}); frames/s no board "
                  f"{o['frames_per_s']['no_board']:.1f} vs {b['frames_per_s']['no_board']:.1f} "
                  f"(×{cmp_['speedup']['no_board']:.2f}), board "
                  f"{o['frames_per_s']['board']:.1f} vs {b['frames_per_s']['board']:.1f} "
                  f"(×{cmp_['speedup']['board']:.2f})", flush=True)  # fmt: skip
            results[kind] = {"board": str(board), **row}
    boards = merged_boards("bench_calib_detect", results)
    write_result("bench_calib_detect", {"seed": args.seed, "stride": args.stride,
                                        "boards": boards})  # fmt: skip


if __name__ == "__main__":
    main()
