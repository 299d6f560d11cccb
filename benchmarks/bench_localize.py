"""Registration and metric localisation on the simulated ``blindspot`` scenario.

Claims (panorama issue), all in this run:

- registration from the hood marker: ≤ 1 cm and ≤ 0.2° — on the recordings as simulated
  (renderer anti-aliasing 2×) and on 8× anti-aliased renders of the same scenes;
- ground position error from ground-truth boxes (the geometry alone), people 2–15 m away,
  feet visible: ≤ 2 % of the distance; feet hidden (1.7 m fallback): ≤ 6 %; height error
  (ground-truth boxes): ≤ 5 %;
- the same three with the boxes of ``thermokit.detect.HotSpotDetector``: reported.

Ground-truth boxes: every surface sample of a person (the simulator's own part geometry)
projected into the panorama through the stitch (``Stitcher.project``), its bottom clipped at
the first pixel the ego car (its parts, ray-cast) or the panorama's lower edge hides. Baseline
in the same run: the central model (rays from the rig origin, i.e. a stitch at infinity).
Writes ``benchmarks/results/bench_localize.json``.

Run: ``python -m benchmarks.bench_localize``
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from benchmarks._common import write_result
from thermokit.calib import HoodMarker, register_marker
from thermokit.detect import HotSpotDetector
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.io import Recording
from thermokit.localize import Localizer
from thermokit.pano import Stitcher
from thermokit.sim import Renderer, blindspot_scenario, make_renderers, simulate

_PEOPLE = ("person", "static_person")


# ----------------------------------------------------------------------------- registration
def _marker(metadata: dict) -> HoodMarker:
    md = metadata["hood_marker"]
    return HoodMarker(md["size_m"], (*md["centre_vehicle_m"], md["height_m"]),
                      dictionary=md["dictionary"], marker_id=md["id"])  # fmt: skip


def _pose_error(truth: np.ndarray, estimate: np.ndarray) -> tuple[float, float]:
    err = invert_transform(truth) @ estimate
    return 1000 * float(np.linalg.norm(err[:3, 3])), float(np.rad2deg(rotation_angle_rad(err)))


def registration(seeds: tuple[int, ...]) -> dict:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            rec = simulate("blindspot", Path(tmp) / f"s{seed}", seed=seed, duration_s=0.15)
            rec = Recording.open(rec.folder)
            views = [{c: f.celsius() for c, f in fs.frames.items() if f is not None}
                     for fs in rec.frame_sets(0.02)]  # fmt: skip
            gt = rec.groundtruth
            reg = register_marker(gt.rig, views, _marker(rec.metadata))
            mm, deg = _pose_error(gt.registration, reg.vehicle_from_rig)
            scenario = blindspot_scenario(seed, 0.15)
            image = Renderer(scenario.rig["cam0"], supersample=8).render(
                scenario.scene, scenario.world_from_cam("cam0", 0.02), 0.02
            )
            reg8 = register_marker(scenario.rig, [{"cam0": image.temperature_c}],
                                   _marker(scenario.metadata))  # fmt: skip
            mm8, deg8 = _pose_error(scenario.vehicle_from_rig, reg8.vehicle_from_rig)
            rows.append((seed, mm, deg, mm8, deg8, reg.n_views))
            aa = scenario.supersample
            print(f"  registration seed {seed}: recorded ({aa}× AA, {reg.n_views} views) "
                  f"{mm:.1f} mm {deg:.3f}°, 8× AA render {mm8:.1f} mm {deg8:.3f}°")  # fmt: skip
    arr = np.array(rows)
    return {
        "seeds": list(seeds),
        "recorded_scenario_antialias": {"max_mm": arr[:, 1].max(), "max_deg": arr[:, 2].max(),
                                  "per_seed_mm": arr[:, 1].tolist(),
                                  "per_seed_deg": arr[:, 2].tolist()},
        "rendered_8x_antialias": {"max_mm": arr[:, 3].max(), "max_deg": arr[:, 4].max(),
                                  "per_seed_mm": arr[:, 3].tolist(),
                                  "per_seed_deg": arr[:, 4].tolist()},
        "scenario_supersample": blindspot_scenario(seeds[0], 0.15).supersample,
        "target_mm": 10.0,
        "target_deg": 0.2,
    }  # fmt: skip


# ----------------------------------------------------------------------------- localisation
def _car_mask(stitcher: Stitcher, vehicle_from_rig: np.ndarray, ego) -> np.ndarray:
    """(H, W) bool: the panorama pixel's ray hits the ego car (its own parts, ray-cast)."""
    uv = stitcher.camera.pixel_grid()
    origins, dirs, _ = stitcher.rays(uv)
    o_v = origins @ vehicle_from_rig[:3, :3].T + vehicle_from_rig[:3, 3]
    d_v = dirs @ vehicle_from_rig[:3, :3].T
    hit = np.zeros(len(uv), bool)
    for part in ego.parts:
        local_from_vehicle = invert_transform(part.object_from_part)
        o_l = o_v @ local_from_vehicle[:3, :3].T + local_from_vehicle[:3, 3]
        d_l = (d_v @ local_from_vehicle[:3, :3].T).astype(np.float32)
        for origin in np.unique(o_l.round(9), axis=0):
            sel = np.all(np.isclose(o_l, origin, atol=1e-8), axis=1)
            t = part.shape.intersect(tuple(float(v) for v in origin),
                                     (d_l[sel, 0], d_l[sel, 1], d_l[sel, 2]))  # fmt: skip
            hit[np.nonzero(sel)[0][np.isfinite(t)]] = True
    return hit.reshape(stitcher.camera.height, stitcher.camera.width)


def _gt_box(stitcher: Stitcher, person, world_from_rig: np.ndarray, t_s: float):
    """Wrap-aware panorama box of all surface samples; None if not fully in the panorama."""
    rig_from_world = invert_transform(world_from_rig)
    rig_from_object = rig_from_world @ person.world_from_object(t_s)
    pts = np.concatenate([
        p.shape.surface_samples() @ (rig_from_object @ p.object_from_part)[:3, :3].T
        + (rig_from_object @ p.object_from_part)[:3, 3] for p in person.parts
    ])  # fmt: skip
    uv, ok = stitcher.project(pts)
    if ok.mean() < 0.5:
        return None
    uv = uv[ok]
    cam = stitcher.camera
    u0 = float(cam.u_from_azimuth(np.arctan2(rig_from_object[1, 3], rig_from_object[0, 3])))
    du = cam.cyclic_du(np.full(len(uv), u0), uv[:, 0])
    x1 = u0 + du.min()
    if x1 < -0.5:
        x1 += cam.width
    elif x1 >= cam.width - 0.5:
        x1 -= cam.width
    # the extremes of the projected surface are the box edges (as the simulator's MOT boxes)
    return np.array([x1, uv[:, 1].min(), x1 + np.ptp(du), uv[:, 1].max()])


def _clip_at_floor(box: np.ndarray, floor_row: np.ndarray, width: int) -> tuple[np.ndarray, bool]:
    """Bottom of the visible part: the first hidden pixel below the box's centre columns."""
    centre, quarter = (box[0] + box[2]) / 2, (box[2] - box[0]) / 4
    cols = np.mod(np.rint(centre + np.array([-quarter, 0, quarter])).astype(int), width)
    floor = float(floor_row[cols].min()) - 0.5
    if box[3] > floor - 1.5:
        out = box.copy()
        out[3] = floor - 0.5
        return out, True
    return box, False


def _iou_cyclic(a: np.ndarray, b: np.ndarray, width: int) -> float:
    best = 0.0
    for shift in (-width, 0, width):
        bx1, bx2 = b[0] + shift, b[2] + shift
        iw = max(0.0, min(a[2], bx2) - max(a[0], bx1))
        ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
        inter = iw * ih
        union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
        best = max(best, inter / union if union > 0 else 0.0)
    return best


def _summary(rel: list[float]) -> dict:
    if not rel:
        return {"n": 0}
    a = 100 * np.asarray(rel)
    return {"n": len(a), "median_pct": float(np.median(a)), "mean_pct": float(np.mean(a)),
            "p95_pct": float(np.percentile(a, 95)), "max_pct": float(a.max())}  # fmt: skip


def localisation(seed: int, times_s: np.ndarray) -> dict:
    scenario = blindspot_scenario(seed, float(times_s.max()) + 1.0)
    rig, vehicle_from_rig = scenario.rig, scenario.vehicle_from_rig
    stitcher = Stitcher(rig)
    ego = next(o for o in scenario.scene.objects if o.class_name == "car" and not o.tracked)
    car = _car_mask(stitcher, vehicle_from_rig, ego)
    mask = stitcher.valid_mask & ~car
    kwargs = {"valid_mask": mask, "body_radius_m": 0.14}
    loc = Localizer(stitcher.camera, vehicle_from_rig, ray_model=stitcher, **kwargs)
    central = Localizer(stitcher.camera, vehicle_from_rig, **kwargs)  # baseline: rig origin
    unbounded = dict(kwargs, max_relative_sigma=1e6)
    loc_any = Localizer(stitcher.camera, vehicle_from_rig, ray_model=stitcher, **unbounded)
    floor_row = loc._floor_row
    detector = HotSpotDetector(wrap=True, valid_mask=mask)
    renderers = make_renderers(scenario)
    people = [o for o in scenario.scene.objects if o.class_name in _PEOPLE]
    keys = ("visible", "visible_central", "height", "hidden", "hidden_any", "hidden_true_height",
            "det_visible", "det_height", "det_hidden")  # fmt: skip
    res: dict[str, list[float]] = {k: [] for k in keys}
    counts = {"gt_boxes": 0, "hidden": 0, "hidden_flagged": 0, "detections_matched": 0}
    w = stitcher.camera.width
    for t in times_s:
        world_from_rig = scenario.world_from_rig(float(t))
        vehicle_from_world = invert_transform(scenario.world_from_vehicle(float(t)))
        boxes, truth, heights, hidden = [], [], [], []
        for person in people:
            if not person.is_active(float(t)):
                continue
            pos = (vehicle_from_world @ person.world_from_object(float(t)))[:2, 3]
            if not 2.0 <= np.hypot(*pos) <= 15.0:
                continue
            box = _gt_box(stitcher, person, world_from_rig, float(t))
            if box is None:
                continue
            box, is_hidden = _clip_at_floor(box, floor_row, w)
            boxes.append(box)
            truth.append(pos)
            heights.append(person.height_m)
            hidden.append(is_hidden)
        if not boxes:
            continue
        boxes, truth, heights = np.array(boxes), np.array(truth), np.array(heights)
        hidden = np.array(hidden)
        dist = np.hypot(*truth.T)
        out = loc.localize(boxes)
        out_c = central.localize(boxes)
        out_any = loc_any.localize(boxes)
        counts["gt_boxes"] += len(boxes)
        counts["hidden"] += int(hidden.sum())
        for i in range(len(boxes)):
            err = np.linalg.norm(out["ground_xy_m"][i] - truth[i]) / dist[i]
            if not out["fallback_height"][i]:
                if out["valid"][i]:
                    res["visible"].append(err)
                    res["height"].append(abs(out["height_m"][i] - heights[i]) / heights[i])
                if out_c["valid"][i]:
                    res["visible_central"].append(
                        np.linalg.norm(out_c["ground_xy_m"][i] - truth[i]) / dist[i]
                    )
            else:
                if out["valid"][i]:
                    res["hidden"].append(err)
                else:
                    counts["hidden_flagged"] += 1
                if out_any["valid"][i] or np.isfinite(out_any["ground_xy_m"][i, 0]):
                    res["hidden_any"].append(
                        np.linalg.norm(out_any["ground_xy_m"][i] - truth[i]) / dist[i]
                    )
                exact = Localizer(stitcher.camera, vehicle_from_rig, ray_model=stitcher,
                                  person_height_m=float(heights[i]), **unbounded)  # fmt: skip
                o2 = exact.localize(boxes[i : i + 1])
                if o2["valid"][0]:
                    res["hidden_true_height"].append(
                        np.linalg.norm(o2["ground_xy_m"][0] - truth[i]) / dist[i]
                    )
        # the hot-spot detector on the °C panorama of noise-free renders
        frames = {}
        for cid in rig.names:
            r = renderers[cid].render(
                scenario.scene, scenario.world_from_cam(cid, float(t)), float(t)
            )
            frames[cid] = r.temperature_c
        pano = stitcher.compose(frames)
        det = detector(pano.image)
        if len(det) == 0:
            continue
        dloc = loc.localize(det.xyxy)
        used = set()
        for i in range(len(boxes)):
            ious = [_iou_cyclic(boxes[i], d, w) for d in det.xyxy]
            j = int(np.argmax(ious))
            if ious[j] < 0.3 or j in used or not dloc["valid"][j]:
                continue
            used.add(j)
            counts["detections_matched"] += 1
            err = np.linalg.norm(dloc["ground_xy_m"][j] - truth[i]) / dist[i]
            if dloc["fallback_height"][j]:
                res["det_hidden"].append(err)
            else:
                res["det_visible"].append(err)
                res["det_height"].append(abs(dloc["height_m"][j] - heights[i]) / heights[i])
    summary = {k: _summary(v) for k, v in res.items()}
    for k, v in summary.items():
        if v["n"]:
            print(f"  {k:20s} n={v['n']:4d} median {v['median_pct']:6.2f} %  "
                  f"p95 {v['p95_pct']:6.2f} %  max {v['max_pct']:7.2f} %")  # fmt: skip
    print(f"  {counts}")
    return {
        "seed": seed,
        "times_s": times_s.tolist(),
        "counts": counts,
        "errors_relative": summary,
        "keys": {
            "visible": "GT boxes, feet visible: |xy − truth| / distance",
            "visible_central": "baseline: same boxes, rays from the rig origin (stitch at ∞)",
            "height": "GT boxes, feet visible: |height − truth| / truth",
            "hidden": "GT boxes, feet hidden, 1.7 m fallback, estimates not flagged",
            "hidden_any": "same, including estimates flagged uncertain",
            "hidden_true_height": "same boxes, fallback given each person's true height",
            "det_visible": "hot-spot detector boxes matched to GT (IoU ≥ 0.3), feet visible",
            "det_height": "hot-spot detector boxes, height",
            "det_hidden": "hot-spot detector boxes, fallback",
        },
        "targets_pct": {"visible": 2.0, "hidden": 6.0, "height": 5.0},
    }


def main() -> None:
    cv2.setNumThreads(1)
    reg = registration((1, 2, 3, 4))
    loc = localisation(1, np.arange(0.25, 20.0, 0.75))
    write_result("bench_localize", {"registration": reg, "localisation": loc})


if __name__ == "__main__":
    main()
