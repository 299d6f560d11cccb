"""360° stitching: throughput against OpenCV's stitching module, seam accuracy, equalisation.

Claims (panorama issue), all in this run:

- compose 4 × 320×240 uint8 → full 360° panorama on one core (``cv2.setNumThreads(1)``):
  ≥ 2500 panoramas/s (issue 23; the panorama issue asked ≥ 1000), into a new array per call
  and into a preallocated ``out=``;
- ≥ 35× faster (issue 23; the panorama issue asked 15×) than composing every frame set with
  OpenCV's stitching module at the same
  output size (cameras known): ``cv2.PyRotationWarper('cylindrical', f)`` warps of each image
  and its mask, ``cv2.detail_FeatherBlender`` (which needs CV_16SC3 images), back to 8 bit;
  also against the same without the per-frame mask warps (masks cached) and against a plain
  numpy nearest-neighbour LUT + float feather blend;
- seam misalignment of a point 5 m away with the ground-truth rig: ≤ 0.5 px;
- mean absolute difference across the seams of 8-bit AGC frames with / without the
  radiometric equalisation;
- the PanoTherm pipeline's stitch stage (raw-count ThermalFrames → °C per camera → float32
  panorama), split into the counts → °C conversion and the composition, and the
  equaliser's fit + apply (reported, no target).

Frames: a short simulated ``blindspot`` recording (seed 1). Method: warm-up, ≥ 7 runs,
median; ratios from the same run. Writes ``benchmarks/results/bench_pano.json``.

Run: ``python -m benchmarks.bench_pano``
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from benchmarks._common import median_time_s, write_result
from thermokit.camera import Rig
from thermokit.io import Recording
from thermokit.pano import RadiometricEqualizer, Stitcher
from thermokit.sim import simulate
from thermokit.thermal import agc

# rig frame (x fwd, y left, z up) → OpenCV's stitching world (x right, y down, z forward)
_CV_FROM_RIG = np.array([[0.0, -1, 0], [0, 0, -1], [1, 0, 0]])


class OpenCvStitching:
    """OpenCV's stitching-module composition with known cameras, per frame set.

    Each camera is warped in a world frame turned to face it (so no warped image wraps
    around ±180°) and placed at its azimuth; the camera straddling the panorama's seam is fed
    to the blender in two parts, rows outside the panorama are cropped (the blender does not
    clip). The module's cameras are pinholes: with ``undistort`` each frame is first remapped
    to an ideal pinhole of the lens' field of view, without it the distortion is ignored
    (cheaper, and a third of the panorama stays empty).
    """

    def __init__(self, rig: Rig, stitcher: Stitcher, *, warp_masks: bool, undistort: bool) -> None:
        cam = stitcher.camera
        self.w, self.h = cam.resolution_wh
        self.warper = cv2.PyRotationWarper("cylindrical", float(cam.focal_px))
        self.roi = (-self.w // 2, -round(cam.cy), self.w, self.h)
        self.warp_masks = warp_masks
        self.plan = []
        self.undistort = {}
        for name in rig.names:
            rot = _CV_FROM_RIG @ rig.rig_from_cam[name][:3, :3]
            axis = rig.rig_from_cam[name][:3, 2]
            yaw = float(np.arctan2(axis[1], axis[0]))
            turn = np.array(
                [[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]]
            )
            k = rig[name].K.astype(np.float32)
            if undistort:  # the module has no lens model: undistort to a wide pinhole first
                c = rig[name]
                hfov = np.deg2rad(c.fov_deg()[0])
                f = (c.width / 2) / np.tan(hfov / 2)
                new_k = np.array([[f, 0, c.cx], [0, f, c.cy], [0, 0, 1.0]])
                self.undistort[name] = cv2.initUndistortRectifyMap(
                    c.K, c.distortion.coefficients, None, new_k, c.resolution_wh, cv2.CV_16SC2
                )
                k = new_k.astype(np.float32)
            r = (turn @ rot).astype(np.float32)
            ones = np.full((rig[name].height, rig[name].width), 255, np.uint8)
            tl, mask = self.warper.warp(ones, k, r, cv2.INTER_NEAREST, cv2.BORDER_CONSTANT)
            x0 = tl[0] + round(-yaw * cam.focal_px)
            self.plan.append((name, k, r, ones, mask, x0, tl[1]))

    def _parts(self, x0: int, width: int) -> list[tuple[int, int, int]]:
        left, right = -self.w // 2, self.w // 2
        if x0 < left:
            cut = left - x0
            return [(0, cut, x0 + self.w), (cut, width, left)]
        if x0 + width > right:
            cut = right - x0
            return [(0, cut, x0), (cut, width, left)]
        return [(0, width, x0)]

    def compose(self, frames: dict[str, np.ndarray]) -> np.ndarray:
        blender = cv2.detail_FeatherBlender()
        blender.prepare(self.roi)
        for name, k, r, ones, mask, x0, y0 in self.plan:
            frame = frames[name]
            if name in self.undistort:
                frame = cv2.remap(frame, *self.undistort[name], cv2.INTER_LINEAR)
            bgr = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
            _, warped = self.warper.warp(bgr, k, r, cv2.INTER_LINEAR, cv2.BORDER_REFLECT)
            if self.warp_masks:
                _, mask = self.warper.warp(ones, k, r, cv2.INTER_NEAREST, cv2.BORDER_CONSTANT)
            warped16 = warped.astype(np.int16)
            # the blender does not clip: keep the rows inside the panorama's
            r0 = max(0, self.roi[1] - y0)
            r1 = min(warped.shape[0], self.roi[1] + self.roi[3] - y0)
            for c0, c1, x in self._parts(x0, warped.shape[1]):
                blender.feed(
                    np.ascontiguousarray(warped16[r0:r1, c0:c1]),
                    np.ascontiguousarray(mask[r0:r1, c0:c1]), (x, y0 + r0),
                )  # fmt: skip
        dst, _ = blender.blend(None, None)
        return cv2.cvtColor(np.clip(dst, 0, 255).astype(np.uint8), cv2.COLOR_BGR2GRAY)


class NumpyLut:
    """Plain numpy: nearest-neighbour LUT gathers from the stacked frames + float feather."""

    def __init__(self, stitcher: Stitcher) -> None:
        h, w = stitcher.camera.height, stitcher.camera.width
        self.idx, self.weight = [], []
        for k, name in enumerate(stitcher.names):
            mx, my, _ = stitcher.maps(name)
            cam = stitcher.rig[name]
            flat = np.clip(np.rint(my), 0, cam.height - 1) * cam.width + np.clip(
                np.rint(mx), 0, cam.width - 1
            )
            self.idx.append((k * cam.width * cam.height + flat).astype(np.int64).ravel())
            self.weight.append(stitcher.weights(name).ravel().astype(np.float32))
        self.names = stitcher.names
        self.shape = (h, w)

    def compose(self, frames: dict[str, np.ndarray]) -> np.ndarray:
        stack = np.concatenate([frames[n].ravel() for n in self.names]).astype(np.float32)
        out = np.zeros(self.shape[0] * self.shape[1], np.float32)
        for idx, wgt in zip(self.idx, self.weight, strict=True):
            out += stack[idx] * wgt
        return out.reshape(self.shape).astype(np.uint8)


def blob_image(rig: Rig, name: str, point_rig: np.ndarray, sigma_px: float = 1.2):
    """Camera ``name``'s image of one point: a Gaussian blob at its exact projection.

    None when the camera does not see it at least 6 px inside the image.
    """
    cam = rig[name]
    cam_from_rig = rig.cam_from_rig(name)
    p = (cam_from_rig[:3, :3] @ point_rig + cam_from_rig[:3, 3])[None]
    uv, ok = cam.project(p, return_valid=True)
    if not (ok[0] and cam.in_image(uv, margin_px=6)[0]):
        return None
    yy, xx = np.mgrid[0 : cam.height, 0 : cam.width]
    return np.exp(-((xx - uv[0, 0]) ** 2 + (yy - uv[0, 1]) ** 2) / (2 * sigma_px**2)).astype(
        np.float32
    )


def centroid(image: np.ndarray, u0: float, v0: float, width: int) -> np.ndarray:
    cols = np.arange(int(u0) - 10, int(u0) + 11)
    rows = np.arange(max(0, int(v0) - 10), min(image.shape[0], int(v0) + 11))
    patch = image[np.ix_(rows, np.mod(cols, width))].astype(np.float64)
    return np.array([(patch.sum(0) * cols).sum(), (patch.sum(1) * rows).sum()]) / patch.sum()


def seam_misalignment(rig: Rig, stitcher: Stitcher, distance_m: float) -> np.ndarray:
    """Per point in an overlap: |centroid of camera A's stitched blob − camera B's|, pixels.

    One point at a time (its blob alone in both camera images), at a horizontal distance
    ``distance_m`` from the rig axis, across each overlap and from the ground to above the
    horizon.
    """
    out = []
    for strip in stitcher._strips:
        a, b = (stitcher.names[k] for k in strip.cams[:2])
        for frac in (0.3, 0.5, 0.7):
            u = strip.c0 + frac * (strip.c1 - strip.c0)
            az = float(stitcher.camera.azimuth_from_u(np.array([u]))[0])
            for z in (-1.5, -1.0, -0.5, 0.0, 0.3):
                p = np.array([distance_m * np.cos(az), distance_m * np.sin(az), z])
                ia, ib = blob_image(rig, a, p), blob_image(rig, b, p)
                if ia is None or ib is None:
                    continue
                guess, ok = stitcher.project(p[None])
                if not ok[0]:
                    continue
                ca = centroid(stitcher.compose({a: ia}).image, *guess[0], stitcher.camera.width)
                cb = centroid(stitcher.compose({b: ib}).image, *guess[0], stitcher.camera.width)
                out.append(float(np.hypot(*(ca - cb))))
    return np.array(out)


def main() -> None:
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        rec = simulate("blindspot", Path(tmp) / "rec", seed=1, duration_s=0.6)
        rig = rec.groundtruth.rig
        sets = [fs for fs in Recording.open(rec.folder).frame_sets(0.02) if not fs.missing()]
        celsius = [{c: f.celsius() for c, f in fs.frames.items()} for fs in sets]
        sets = [fs for fs in sets[:1]]  # kept (loaded) for the stitch-stage figure
    stitcher = Stitcher(rig)
    w, h = stitcher.camera.resolution_wh
    frames8 = {c: agc(img, "percentile") for c, img in celsius[0].items()}
    frames_c = celsius[0]
    print(f"panorama {w}×{h}, {stitcher}")

    # ---- throughput (one core)
    t_ours = median_time_s(lambda: stitcher.compose(frames8), runs=9, inner=200)
    out8 = np.empty((h, w), np.uint8)
    t_ours_out = median_time_s(lambda: stitcher.compose(frames8, out=out8), runs=9, inner=200)
    t_ours_c = median_time_s(lambda: stitcher.compose(frames_c), runs=9, inner=100)
    module = OpenCvStitching(rig, stitcher, warp_masks=True, undistort=True)
    module_cached = OpenCvStitching(rig, stitcher, warp_masks=False, undistort=True)
    module_raw = OpenCvStitching(rig, stitcher, warp_masks=True, undistort=False)
    lut = NumpyLut(stitcher)
    assert module.compose(frames8).shape == (h, w) == lut.compose(frames8).shape
    coverage = {
        "ours": float(stitcher.valid_mask.mean()),
        "opencv_module_undistorted": float((module.compose(frames8) > 0).mean()),
        "opencv_module_raw_pinhole": float((module_raw.compose(frames8) > 0).mean()),
    }
    t_module = median_time_s(lambda: module.compose(frames8), runs=7, inner=10)
    t_cached = median_time_s(lambda: module_cached.compose(frames8), runs=7, inner=10)
    t_raw = median_time_s(lambda: module_raw.compose(frames8), runs=7, inner=10)
    t_lut = median_time_s(lambda: lut.compose(frames8), runs=7, inner=10)
    throughput = {
        "ours_uint8_panoramas_per_s": 1.0 / t_ours,
        "ours_uint8_preallocated_out_panoramas_per_s": 1.0 / t_ours_out,
        "ours_float32_panoramas_per_s": 1.0 / t_ours_c,
        "opencv_stitching_module_panoramas_per_s": 1.0 / t_module,
        "opencv_stitching_masks_cached_panoramas_per_s": 1.0 / t_cached,
        "opencv_stitching_raw_pinhole_panoramas_per_s": 1.0 / t_raw,
        "numpy_lut_float_feather_panoramas_per_s": 1.0 / t_lut,
        "speedup_vs_opencv_stitching_module": t_module / t_ours,
        "speedup_vs_opencv_stitching_masks_cached": t_cached / t_ours,
        "speedup_vs_opencv_stitching_raw_pinhole": t_raw / t_ours,
        "speedup_vs_numpy_lut": t_lut / t_ours,
        "speedup_preallocated_out_vs_opencv_stitching_module": t_module / t_ours_out,
        "target_panoramas_per_s": 2500.0,
        "target_speedup": 35.0,
    }
    for k, v in throughput.items():
        print(f"  {k:48s} {v:10.1f}")

    # ---- seam misalignment of points 5 m away (ground-truth rig)
    seams = {}
    for radius in (5.0, None):
        st = stitcher if radius == 5.0 else Stitcher(rig, stitcher.camera, projection_radius_m=None)
        for dist in (2.0, 5.0, 15.0):
            m = seam_misalignment(rig, st, dist)
            key = f"radius_{'inf' if radius is None else '5m'}_point_{dist:g}m"
            seams[key] = {"max_px": float(m.max()), "mean_px": float(m.mean()), "points": len(m)}
            print(f"  seam misalignment {key:28s} max {m.max():.3f} px, mean {m.mean():.3f} px")
    seams["target_max_px_point_5m"] = 0.5

    # ---- radiometric equalisation of per-camera 8-bit AGC frames
    eq = RadiometricEqualizer(stitcher)
    before, after = [], []
    for frames in celsius[:10]:
        f8 = {c: agc(img, "percentile") for c, img in frames.items()}
        result = eq.fit(f8)
        before.append(eq.seam_difference(f8))
        after.append(eq.seam_difference(eq.apply(f8, result)))
    equalisation = {
        "seam_mean_abs_diff_levels_without": float(np.mean(before)),
        "seam_mean_abs_diff_levels_with": float(np.mean(after)),
        "frame_sets": len(before),
    }
    print(f"  seam mean |Δ| 8-bit AGC: {np.mean(before):.2f} without, {np.mean(after):.2f} with")
    t_fit = median_time_s(lambda: eq(frames8), runs=5, inner=3)
    equalisation["fit_and_apply_ms"] = 1000 * t_fit

    # ---- the pipeline's stitch stage: raw-count ThermalFrames (with radiometry) → °C pano
    counts = sets[0]
    t_stage = median_time_s(lambda: stitcher.compose(counts), runs=9, inner=50)
    t_convert = median_time_s(
        lambda: [f.celsius() for f in counts.frames.values()], runs=9, inner=50
    )
    stage = {
        "compose_counts_frame_set_ms": 1000 * t_stage,
        "of_which_counts_to_celsius_ms": 1000 * t_convert,
        "compose_float32_celsius_ms": 1000 * t_ours_c,
    }
    print(
        f"  stitch stage (counts → °C → pano): {1000 * t_stage:.3f} ms, of which counts → °C "
        f"{1000 * t_convert:.3f} ms"
    )
    write_result(
        "bench_pano",
        {
            "panorama_wh": [w, h],
            "projection_radius_m": stitcher.projection_radius_m,
            "opencv_threads": 1,
            "throughput": throughput,
            "coverage_fraction": coverage,
            "seam_misalignment": seams,
            "equalisation": equalisation,
            "pipeline_stitch_stage": stage,
        },
    )


if __name__ == "__main__":
    main()
