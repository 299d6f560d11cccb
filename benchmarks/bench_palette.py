"""False colour: ``thermal.apply_palette`` against numpy's table lookup, in the same run.

Claim: ``apply_palette`` (one ``cv2.applyColorMap`` with the palette as a user table, the
table built once per name) gives exactly ``palette_lut(name)[image]`` — the naive numpy
fancy-indexing lookup it replaced — and is ≥ 5× faster on a camera frame (320×240) and on a
PanoTherm panorama (776×188); ``cv2.LUT`` on a 3-channel merge (what the panorama view used
before) is measured as a second reference.

Method: one OpenCV thread, warm-up, 7 runs of 200 calls, median; random 8-bit images (seed 0).
Writes ``benchmarks/results/bench_palette.json``.

Run: ``python -m benchmarks.bench_palette``
"""

from __future__ import annotations

import cv2
import numpy as np

from benchmarks._common import median_time_s, write_result
from thermokit.thermal import apply_palette, palette_lut

SIZES_WH = {"frame_320x240": (320, 240), "panorama_776x188": (776, 188)}
PALETTE = "ironbow"
TARGET_SPEEDUP = 5.0


def naive(image_u8: np.ndarray, name: str = PALETTE) -> np.ndarray:
    """The baseline: the old ``apply_palette`` body, a numpy table lookup."""
    return palette_lut(name)[image_u8]


def lut_merge(image_u8: np.ndarray, table: np.ndarray) -> np.ndarray:
    return cv2.LUT(cv2.merge([image_u8, image_u8, image_u8]), table)


def main() -> None:
    cv2.setNumThreads(1)
    rng = np.random.default_rng(0)
    table = palette_lut(PALETTE).reshape(256, 1, 3)
    results: dict[str, dict[str, float]] = {}
    for key, (w, h) in SIZES_WH.items():
        image = rng.integers(0, 256, (h, w), dtype=np.uint8)
        ours_out = apply_palette(image, PALETTE)
        if not np.array_equal(ours_out, naive(image)):
            raise SystemExit("apply_palette differs from the table lookup")
        timings = {
            name: median_time_s(fn, runs=7, warmup=2, inner=200)
            for name, fn in (
                ("ours", lambda image=image: apply_palette(image, PALETTE)),
                ("naive_numpy_lookup", lambda image=image: naive(image)),
                ("cv2_lut_merge", lambda image=image: lut_merge(image, table)),
            )
        }
        results[key] = {
            **{f"{k}_us": 1e6 * v for k, v in timings.items()},
            "speedup_vs_naive": timings["naive_numpy_lookup"] / timings["ours"],
            "speedup_vs_cv2_lut_merge": timings["cv2_lut_merge"] / timings["ours"],
            "identical_to_naive": True,
        }
        r = results[key]
        print(
            f"  {key:18s} ours {r['ours_us']:7.1f} us   naive {r['naive_numpy_lookup_us']:7.1f} us"
            f"   cv2.LUT+merge {r['cv2_lut_merge_us']:7.1f} us   "
            f"×{r['speedup_vs_naive']:.1f} vs naive, ×{r['speedup_vs_cv2_lut_merge']:.1f} vs LUT"
        )
    worst = min(r["speedup_vs_naive"] for r in results.values())
    print(f"  worst speed-up vs naive: ×{worst:.1f} (target ≥ ×{TARGET_SPEEDUP:.0f})")
    write_result(
        "bench_palette",
        {
            "palette": PALETTE,
            "opencv_threads": 1,
            "sizes": results,
            "worst_speedup_vs_naive": worst,
            "target_speedup": TARGET_SPEEDUP,
        },
    )


if __name__ == "__main__":
    main()
