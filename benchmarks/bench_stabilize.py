"""Claims (issue #19 item 4): stabilising a shaking mast camera against a reference frame.

1. **Speed**: ≤ 10 ms per 1 MP frame on one core and ≥ 5× a plain ORB + ``findHomography``
   + ``warpPerspective`` baseline, same frames, same run (both warp the frame).
2. **Accuracy**: residual ground-plane jitter ≤ 0.3 px RMS on the simulated windy mast
   (``thermokit.sim.parking_scenario``: 0.15° RMS wind shake, its ground truth rotation per
   frame). The residual is measured on a grid of ground pixels: where the estimated map puts
   them in the reference frame vs where the true shake does. Seed 1 is the seed the defaults
   were chosen on; seeds 2 and 3 are held out.
3. **Real thermal video**: inlier matches between consecutive frames of
   ``../shared/data/thermal_video/optris`` (hand-held, 382×288; target ≥ 200), thermokit vs
   the ORB baseline.

Frames are rendered by the simulator's renderer with an undistorted pinhole of the mast
camera's pose (the node undistorts before it stabilises): the 320×240 thermal mast camera
for accuracy and a 1280×800 (1.02 MP) camera for speed, with 0.05 K sensor noise.

    python -m benchmarks.bench_stabilize [--frames 40] [--seeds 1 2 3]
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._common import write_result
from thermokit.camera import PinholeCamera
from thermokit.sim import Renderer, parking_scenario
from thermokit.stabilize import Stabilizer
from thermokit.thermal import agc

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "thermal_video" / "optris"
NOISE_K = 0.05


class OrbBaseline:
    """Plain ORB on the AGC image, Hamming cross-check matching, RANSAC homography, warp."""

    def __init__(self, nfeatures: int = 1000, warp: bool = True) -> None:
        self.orb = cv2.ORB_create(nfeatures)
        self.warp = warp
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
        self.ref: tuple[Any, Any] | None = None
        self.range: tuple[float, float] | None = None

    def _warped(self, image: np.ndarray, hmat: np.ndarray) -> np.ndarray | None:
        h, w = image.shape[:2]
        return cv2.warpPerspective(image, hmat, (w, h)) if self.warp else None

    def update(self, image: np.ndarray) -> tuple[np.ndarray, int, np.ndarray | None]:
        if self.range is None:
            self.range = (float(np.percentile(image, 1)), float(np.percentile(image, 99)))
        g = agc(image, range_=self.range)
        kp, des = self.orb.detectAndCompute(g, None)
        eye = np.eye(3)
        if self.ref is None:
            self.ref = (kp, des)
            return eye, len(kp), self._warped(image, eye)
        kr, dr = self.ref
        if des is None or dr is None:
            return eye, 0, self._warped(image, eye)
        m = self.matcher.match(des, dr)
        if len(m) < 4:
            return eye, 0, self._warped(image, eye)
        src = np.float32([kp[x.queryIdx].pt for x in m])
        dst = np.float32([kr[x.trainIdx].pt for x in m])
        hmat, mask = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
        if hmat is None:
            return eye, 0, self._warped(image, eye)
        return hmat, int(mask.sum()), self._warped(image, hmat)


def render_shaken(seed: int, resolution_wh: tuple[int, int], n: int, fps: float = 9.0):
    """(images, true ref_from_frame maps, camera, ground-pixel grid) of the windy mast."""
    sc = parking_scenario(seed, max(10.0, n / fps + 1.0))
    mast = sc.rig["thermal"]
    if tuple(resolution_wh) == tuple(mast.resolution_wh):
        cam = PinholeCamera(mast.K, mast.resolution_wh)
    else:
        hfov = 2 * np.degrees(np.arctan(mast.resolution_wh[0] / (2 * mast.fx)))
        cam = PinholeCamera.from_hfov(resolution_wh, float(hfov))
    renderer = Renderer(cam, supersample=1)
    rng = np.random.default_rng(seed)
    k = np.asarray(cam.K, np.float64)
    k_inv = np.linalg.inv(k)
    times = np.arange(n) / fps
    images, truth = [], []
    s0 = sc.cam_shake(0.0)
    for t in times:
        out = renderer.render(sc.scene, sc.world_from_cam("thermal", float(t)), float(t))
        noise = rng.normal(0.0, NOISE_K, out.temperature_c.shape)
        images.append((out.temperature_c + noise).astype(np.float32))
        truth.append(k @ s0.T @ sc.cam_shake(float(t)) @ k_inv)
    # ground pixels: the lower 55 % of the image (the lot; the upper part holds the building)
    w, h = cam.resolution_wh
    gx, gy = np.meshgrid(np.linspace(0.05 * w, 0.95 * w, 12), np.linspace(0.45 * h, 0.97 * h, 8))
    return images, truth, cam, np.c_[gx.ravel(), gy.ravel()]


def _rms_residual(est: np.ndarray, true: np.ndarray, grid: np.ndarray) -> float:
    a = cv2.perspectiveTransform(grid[None].astype(np.float64), est)[0]
    b = cv2.perspectiveTransform(grid[None].astype(np.float64), true)[0]
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def accuracy(seed: int, n: int) -> dict[str, Any]:
    images, truth, cam, grid = render_shaken(seed, (320, 240), n)
    out: dict[str, Any] = {}
    raw = [_rms_residual(np.eye(3), t, grid) for t in truth[1:]]
    out["shake_rms_px"] = float(np.sqrt(np.mean(np.square(raw))))
    tools: dict[str, Any] = {
        "thermokit_homography": Stabilizer(warp=False),
        "thermokit_rotation": Stabilizer(mode="rotation", camera=cam, warp=False),
        "orb_baseline": OrbBaseline(),
    }
    for name, tool in tools.items():
        res = []
        for image, true in zip(images, truth, strict=True):
            o = tool.update(image)
            est = o.ref_from_frame if isinstance(tool, Stabilizer) else o[0]
            res.append(_rms_residual(est, true, grid))
        r = np.asarray(res[1:])
        out[name] = {
            "residual_rms_px": float(np.sqrt(np.mean(r**2))),
            "residual_p95_px": float(np.percentile(r, 95)),
            "residual_max_px": float(r.max()),
            **(
                {"failed": tool.failed, "refreshes": tool.refreshes}
                if isinstance(tool, Stabilizer)
                else {}
            ),
        }
    return out


def speed(n: int) -> dict[str, Any]:
    """Per-frame time at 1 MP, with the warp (the stabilised image) and for the map alone."""
    images, truth, _, grid = render_shaken(1, (1280, 800), n)
    out: dict[str, Any] = {"resolution_wh": [1280, 800], "frames": n}
    for warp in (True, False):
        tools: dict[str, Any] = {
            "thermokit": Stabilizer(warp=warp),
            "orb_baseline": OrbBaseline(warp=warp),
        }
        per: dict[str, list[float]] = {k: [] for k in tools}
        residual: dict[str, list[float]] = {k: [] for k in tools}
        for tool in tools.values():  # warm-up: the reference frame
            tool.update(images[0])
        for image, true in zip(images[1:], truth[1:], strict=True):
            for name, tool in tools.items():  # the tools take turns: load hits both alike
                t0 = time.perf_counter()
                o = tool.update(image)
                per[name].append(time.perf_counter() - t0)
                est = o.ref_from_frame if isinstance(tool, Stabilizer) else o[0]
                residual[name].append(_rms_residual(est, true, grid))
        key = "with_warp" if warp else "map_only"
        row: dict[str, Any] = {}
        for name, times in per.items():
            r = np.asarray(residual[name])
            row[name] = {"ms_median": 1000 * float(np.median(times[1:])),
                         "ms_p90": 1000 * float(np.percentile(times[1:], 90)),
                         "residual_rms_px": float(np.sqrt(np.mean(r**2)))}  # fmt: skip
        row["speedup"] = row["orb_baseline"]["ms_median"] / row["thermokit"]["ms_median"]
        out[key] = row
    return out


def real_video() -> dict[str, Any] | None:
    from thermokit.io import read_image

    files = sorted(SHARED.glob("frame*.png"))
    if not files:
        return None
    images = [read_image(f) for f in files]
    out: dict[str, Any] = {"frames": len(images), "resolution_wh": list(images[0].shape[::-1])}
    for name in ("thermokit", "orb_baseline"):
        inl = []
        for a, b in itertools.pairwise(images):
            if name == "thermokit":
                st = Stabilizer(warp=False)
                st.update(a)
                o = st.update(b)
                inl.append(o.inliers if o.ok else 0)
            else:
                base = OrbBaseline()
                base.update(a)
                inl.append(base.update(b)[1])
        arr = np.asarray(inl)
        out[name] = {"inliers_median": float(np.median(arr)), "inliers_min": int(arr.min()),
                     "inliers_p10": float(np.percentile(arr, 10)),
                     "pairs_at_least_200": int((arr >= 200).sum()), "pairs": len(arr)}  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    args = parser.parse_args()
    cv2.setNumThreads(1)
    result: dict[str, Any] = {"targets": {"ms_per_1mp_frame": 10.0, "speedup": 5.0,
                                          "residual_rms_px": 0.3, "real_inliers": 200},
                              "tuned_seed": 1}  # fmt: skip
    result["accuracy"] = {}
    for seed in args.seeds:
        acc = accuracy(seed, args.frames)
        result["accuracy"][f"seed_{seed}"] = acc
        print(f"seed {seed}: shake {acc['shake_rms_px']:.2f} px RMS -> homography "
              f"{acc['thermokit_homography']['residual_rms_px']:.3f} px, rotation "
              f"{acc['thermokit_rotation']['residual_rms_px']:.3f} px, ORB baseline "
              f"{acc['orb_baseline']['residual_rms_px']:.3f} px", flush=True)  # fmt: skip
    sp = speed(args.frames)
    result["speed"] = sp
    for key in ("with_warp", "map_only"):
        row = sp[key]
        print(f"1 MP {key}: thermokit {row['thermokit']['ms_median']:.2f} ms "
              f"({row['thermokit']['residual_rms_px']:.3f} px), ORB baseline "
              f"{row['orb_baseline']['ms_median']:.2f} ms (×{row['speedup']:.1f})",
              flush=True)  # fmt: skip
    real = real_video()
    result["real_video"] = real
    if real is not None:
        t, o = real["thermokit"], real["orb_baseline"]
        print(f"real video: inliers median {t['inliers_median']:.0f} (min {t['inliers_min']}), "
              f"ORB {o['inliers_median']:.0f} (min {o['inliers_min']}); pairs >= 200: "
              f"{t['pairs_at_least_200']}/{t['pairs']}", flush=True)  # fmt: skip
    write_result("bench_stabilize", result)


if __name__ == "__main__":
    main()
