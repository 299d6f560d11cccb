"""False-colour detection: the thresholds of ``io.read_thermal_image`` and the data behind them.

Claim: with ``PALETTE_MAX_MEDIAN_ERROR`` and ``PALETTE_MAX_P90_ERROR``, every known palette on
generated scenes (a ramp, a smooth random field, a blurred noisy chessboard), as PNG and
as JPEG at quality 95 / 90 / 75, is recognised, while colour pictures that are no palette
image (matplotlib's sample photo and logos, smooth random colour fields, drawn colour
shapes, uniform noise) go to luma. The hardest palette images are two-level chessboards in
saturated palettes (jet, turbo) as JPEG (chroma subsampling); misses are listed.

Method: per image the median and 90th percentile distance of the pixels (edges left out) to
the best palette's curve, its kind and, for palette images, the grey error in levels.
Writes ``benchmarks/results/bench_palette_detection.json``.

Run: ``python -m benchmarks.bench_palette_detection``
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import matplotlib
import numpy as np

from benchmarks._common import write_result
from thermokit.io import (
    KNOWN_PALETTES,
    PALETTE_MAX_MEDIAN_ERROR,
    PALETTE_MAX_P90_ERROR,
    grey_from_rgb,
)
from thermokit.io._thermal_image import _best_palette
from thermokit.thermal import palette_lut

QUALITIES = (None, 95, 90, 75)


def _scenes(rng: np.random.Generator) -> dict[str, np.ndarray]:
    h, w = 240, 320
    yy, xx = np.mgrid[0:h, 0:w]
    ramp = (xx * 255 // (w - 1)).astype(np.uint8)
    smooth = cv2.GaussianBlur(rng.normal(0, 1, (h, w)), (0, 0), 12)
    smooth = ((smooth - smooth.min()) / np.ptp(smooth) * 255).astype(np.uint8)
    chess = (((yy // 20) + (xx // 20)) % 2 * 120 + 70).astype(np.uint8)
    chess = cv2.GaussianBlur(chess, (0, 0), 1.2)
    chess = np.clip(chess + rng.normal(0, 3, chess.shape), 0, 255).astype(np.uint8)
    return {"ramp": ramp, "smooth": smooth, "chess": chess}


def _jpeg(rgb: np.ndarray, quality: int | None) -> np.ndarray:
    if quality is None:
        return rgb
    ok, enc = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return np.ascontiguousarray(cv2.imdecode(enc, cv2.IMREAD_COLOR)[:, :, ::-1])


def _others(rng: np.random.Generator) -> dict[str, np.ndarray]:
    folder = Path(matplotlib.get_data_path()) / "sample_data"
    out = {
        name: np.ascontiguousarray(cv2.imread(str(folder / name))[:, :, ::-1])
        for name in ("grace_hopper.jpg", "Minduka_Present_Blue_Pack.png", "logo2.png")
    }
    out["uniform-noise"] = rng.integers(0, 256, (240, 320, 3)).astype(np.uint8)
    for i in range(5):
        f = cv2.GaussianBlur(rng.normal(0, 1, (240, 320, 3)), (0, 0), 8 + 4 * i)
        f = (f - f.min(axis=(0, 1))) / np.ptp(f, axis=(0, 1)) * 255
        out[f"smooth-rgb-{i}"] = f.astype(np.uint8)
    for i in range(3):
        img = np.zeros((240, 320, 3), np.uint8) + rng.integers(0, 256, 3).astype(np.uint8)
        for _ in range(30):
            colour = tuple(int(v) for v in rng.integers(0, 256, 3))
            centre = (int(rng.integers(0, 320)), int(rng.integers(0, 240)))
            cv2.circle(img, centre, int(rng.integers(5, 60)), colour, -1)
        out[f"shapes-{i}"] = _jpeg(img, 85)
    return out


def main() -> None:
    rng = np.random.default_rng(0)
    palette_rows: list[dict[str, Any]] = []
    for name in KNOWN_PALETTES:
        lut = palette_lut(name)
        for scene, grey in _scenes(rng).items():
            for quality in QUALITIES:
                rgb = _jpeg(lut[grey], quality)
                back, info = grey_from_rgb(rgb)
                _, med, p90 = _best_palette(rgb)
                err = np.abs(back.astype(int) - grey)
                if name == "black-hot":
                    err = np.minimum(err, np.abs(255 - back.astype(int) - grey))
                palette_rows.append({
                    "palette": name, "scene": scene, "jpeg_quality": quality,
                    "kind": info.kind, "median": med, "p90": p90,
                    "grey_error_median": float(np.median(err)),
                    "grey_error_p95": float(np.percentile(err, 95)),
                })  # fmt: skip
    other_rows = []
    for label, rgb in _others(rng).items():
        _, info = grey_from_rgb(rgb)
        _, med, p90 = _best_palette(rgb)
        other_rows.append({"image": label, "kind": info.kind, "median": med, "p90": p90})
    found = [r for r in palette_rows if r["kind"] != "false-colour:luma"]
    missed = [r for r in palette_rows if r["kind"] == "false-colour:luma"]
    false_palettes = [r for r in other_rows if r["kind"] != "false-colour:luma"]
    write_result(
        "bench_palette_detection",
        {
            "thresholds": {"median": PALETTE_MAX_MEDIAN_ERROR, "p90": PALETTE_MAX_P90_ERROR},
            "palette_images": len(palette_rows),
            "recognised": len(found),
            "missed": [f"{r['palette']}/{r['scene']}/q{r['jpeg_quality']}" for r in missed],
            "palette_max_median": max(r["median"] for r in palette_rows),
            "palette_max_p90": max(r["p90"] for r in palette_rows),
            "other_images": len(other_rows),
            "others_taken_for_a_palette": [r["image"] for r in false_palettes],
            "others_min_p90": min(r["p90"] for r in other_rows),
            "palette_rows": palette_rows,
            "other_rows": other_rows,
        },
    )


if __name__ == "__main__":
    main()
