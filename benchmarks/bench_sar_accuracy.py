"""Where the projected colour of a hot bulb lands vs the bulb (simulated workcell, ~1.7 m).

Per frame: the simulated depth (noise, dropouts, 1 mm steps) and thermal frame (sensor
noise) go through ``SarProjection`` with the TRUE calibration (this session: no calibration
step yet, so calibration error is not in the first figure). In the projector image the
colour is turned back into °C (``ColourScale.temperature_from_rgb``), each bulb's blob is
found near where the true bulb projects (window ± 30 px; weights = °C above the half-peak
level) and its centroid is back-projected through the true projector onto the board plane;
the distance to the bulb's true centre is the error. Target (issue #22): ≤ 3 mm mean (the
paper: 11.2 mm). The blob parameters were set on seed 0; the figures are seeds 1–3. The default mesh
raster and the faster square splat are both measured.

Third figure (latency): the grinding spot moves at 8 cm/s and the depth camera stamps its
frames 45 ms late. For depth frames every 0.1 s, the thermal frame is chosen by
``ThermalSync`` with the true latency and with none; the hottest part of the projected spot
(centroid of the pixels ≥ 95 % of its peak) is back-projected onto the workpiece's top and
compared with where the spot is at the depth frame's capture time.

Second figure (sensitivity): the same with the thermal↔depth extrinsics perturbed by the
issue's calibration targets (0.2°, 3 mm) and the projector↔depth extrinsics by 0.1°, 2 mm
(random directions per seed).

    python -m benchmarks.bench_sar_accuracy
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from benchmarks._common import write_result
from thermokit.geometry import invert_transform
from thermokit.sar import ColourScale, SarProjection, SarSetup, ThermalSync
from thermokit.sim import Workcell
from thermokit.sim._scenario_workcell import DEPTH_LATENCY_S
from thermokit.sim._workcell_scene import WORKPIECE_HI

SEEDS = (1, 2, 3)
TIMES_S = (0.5, 1.5, 2.5, 3.5)
WINDOW_PX = 30
PAPER_MM = 11.2


def _perturb(m: np.ndarray, rng: np.random.Generator, deg: float, metres: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    shift = rng.normal(size=3)
    shift *= metres / np.linalg.norm(shift)
    out = m.copy()
    out[:3, :3] = Rotation.from_rotvec(np.deg2rad(deg) * axis).as_matrix() @ m[:3, :3]
    out[:3, 3] += shift
    return out


def bulb_errors_mm(
    cell: Workcell, setup: SarSetup, true_setup: SarSetup, t: float, splat: str = "mesh"
) -> np.ndarray:
    """(30,) distance (mm) of each bulb's projected blob from the bulb, on the board plane."""
    scale = ColourScale(20.0, 75.0)
    counts = cell.thermal_sensor.counts_from_temperature(cell.thermal_c(t))
    thermal = cell.thermal_sensor.radiometry.celsius_from_counts(counts).astype(np.float32)
    frame = SarProjection(setup, scale, splat=splat)(cell.depth_m(t), thermal)
    bulbs = cell.bulb_points_depth()
    proj = true_setup.projector
    p_from_d = true_setup.projector_from_depth
    uv_true = proj.project(bulbs @ p_from_d[:3, :3].T + p_from_d[:3, 3])
    # the board plane (truth): through the bulb centres
    centre = bulbs.mean(0)
    normal = np.linalg.svd(bulbs - centre)[2][2]
    d_from_p = invert_transform(p_from_d)
    errors = []
    for b, (u, v) in enumerate(uv_true):
        c0, r0 = round(u), round(v)
        win = frame.image_rgb[
            r0 - WINDOW_PX : r0 + WINDOW_PX + 1, c0 - WINDOW_PX : c0 + WINDOW_PX + 1
        ]
        temp = scale.temperature_from_rgb(win).astype(np.float64)
        board = np.nanmedian(np.concatenate([temp[:3].ravel(), temp[-3:].ravel()]))
        peak = np.nanmax(temp)
        w = np.nan_to_num(np.clip(temp - 0.5 * (board + peak), 0, None))
        rr, cc = np.mgrid[r0 - WINDOW_PX : r0 + WINDOW_PX + 1, c0 - WINDOW_PX : c0 + WINDOW_PX + 1]
        uv = np.array([(w * cc).sum(), (w * rr).sum()]) / w.sum()
        ray = d_from_p[:3, :3] @ proj.unproject(uv[None])[0]
        origin = d_from_p[:3, 3]
        s = (normal @ (centre - origin)) / (normal @ ray)
        errors.append(1e3 * np.linalg.norm(origin + s * ray - bulbs[b]))
    return np.array(errors)


def spot_errors_mm(cell: Workcell, latency_s: float) -> np.ndarray:
    """Per depth frame: projected spot (hottest 5 %) vs the spot at the depth capture time, mm."""
    setup = SarSetup.from_rig(cell.rig)
    sensor = cell.thermal_sensor
    sched = [t for t in sensor.schedule(0.0, 3.0) if not t.dropped]
    sync = ThermalSync(latency_s, "nearest", max_gap_s=0.1, history=len(sched))
    for k, t in enumerate(sched):  # the image is its index: rendered when chosen
        sync.add(t.timestamp_s, np.full((1, 1), k, np.float32), t.nuc)
    scale = ColourScale(20.0, 120.0)
    proj, p_from_d = setup.projector, setup.projector_from_depth
    d_from_p = invert_transform(p_from_d)
    # the workpiece's top, depth frame: a point and the normal
    top = cell.to_depth(np.array([[0.0, 0.0, WORKPIECE_HI[2]], [0.0, 0.0, WORKPIECE_HI[2] + 1]]))
    normal = top[1] - top[0]
    errors = []
    for t_d in np.arange(0.5, 2.6, 0.1):
        match = sync.at(t_d + DEPTH_LATENCY_S)
        if match is None:
            continue
        t_th = sched[int(match.image_c[0, 0])].capture_s
        frame = SarProjection(setup, scale)(cell.depth_m(t_d), cell.thermal_c(t_th))
        truth = cell.spot_depth(t_d)
        uv0 = proj.project((p_from_d[:3, :3] @ truth + p_from_d[:3, 3])[None])[0]
        c0, r0 = round(uv0[0]), round(uv0[1])
        r, win = 60, frame.temperature_c
        temp = win[r0 - r : r0 + r + 1, c0 - r : c0 + r + 1].astype(np.float64)
        hot = np.nan_to_num(temp) >= 0.95 * np.nanmax(temp)
        rr, cc = np.nonzero(hot)
        uv = np.array([cc.mean() + c0 - r, rr.mean() + r0 - r])
        ray = d_from_p[:3, :3] @ proj.unproject(uv[None])[0]
        o = d_from_p[:3, 3]
        hit = o + ray * ((normal @ (top[0] - o)) / (normal @ ray))
        errors.append(1e3 * np.linalg.norm(hit - truth))
    return np.array(errors)


def main() -> None:
    res: dict[str, object] = {"seeds": list(SEEDS), "times_s": list(TIMES_S),
                              "calibration": "true (simulator ground truth)"}  # fmt: skip
    all_true, all_noisy, all_sq = [], [], []
    for seed in SEEDS:
        cell = Workcell(seed=seed, rgb_scale=0.1)
        true_setup = SarSetup.from_rig(cell.rig)
        rng = np.random.default_rng(100 + seed)
        noisy = SarSetup(true_setup.depth, true_setup.thermal, true_setup.projector,
                         _perturb(true_setup.thermal_from_depth, rng, 0.2, 0.003),
                         _perturb(true_setup.projector_from_depth, rng, 0.1, 0.002))  # fmt: skip
        e_true = np.concatenate([bulb_errors_mm(cell, true_setup, true_setup, t) for t in TIMES_S])
        e_noisy = np.concatenate([bulb_errors_mm(cell, noisy, true_setup, t) for t in TIMES_S])
        e_sq = np.concatenate([bulb_errors_mm(cell, true_setup, true_setup, t, "square")
                               for t in TIMES_S])  # fmt: skip
        all_sq.append(e_sq)
        dist = float(np.linalg.norm(cell.bulb_points_depth(), axis=1).mean())
        res[f"seed{seed}"] = {
            "mean_mm": float(e_true.mean()),
            "p95_mm": float(np.percentile(e_true, 95)),
            "max_mm": float(e_true.max()),
            "noisy_calibration_mean_mm": float(e_noisy.mean()),
            "square_splat_mean_mm": float(e_sq.mean()),
            "bulb_distance_m": dist,
        }
        print(
            f"seed {seed}: bulbs at {dist:.2f} m, true calibration {e_true.mean():.2f} mm mean "
            f"(p95 {np.percentile(e_true, 95):.2f}, max {e_true.max():.2f}); perturbed "
            f"calibration {e_noisy.mean():.2f} mm mean; square splat {e_sq.mean():.2f} mm mean"
        )
        all_true.append(e_true)
        all_noisy.append(e_noisy)
    lat_on, lat_off = [], []
    for seed in SEEDS:
        cell = Workcell(seed=seed, rgb_scale=0.1)
        on, off = spot_errors_mm(cell, cell.latency_s), spot_errors_mm(cell, 0.0)
        lat_on.append(on)
        lat_off.append(off)
        print(f"seed {seed}: moving spot {on.mean():.2f} mm mean with latency compensation "
              f"({1e3 * cell.latency_s:.1f} ms), {off.mean():.2f} mm without")  # fmt: skip
    on_all, off_all = np.concatenate(lat_on), np.concatenate(lat_off)
    res.update(spot_compensated_mean_mm=float(on_all.mean()),
               spot_uncompensated_mean_mm=float(off_all.mean()))  # fmt: skip
    t_all, n_all = np.concatenate(all_true), np.concatenate(all_noisy)
    res.update(mean_mm=float(t_all.mean()), median_mm=float(np.median(t_all)),
               p95_mm=float(np.percentile(t_all, 95)), max_mm=float(t_all.max()),
               noisy_calibration_mean_mm=float(n_all.mean()),
               noisy_calibration_p95_mm=float(np.percentile(n_all, 95)), target_mm=3.0,
               paper_mm=PAPER_MM, ratio_to_paper=float(t_all.mean() / PAPER_MM),
               square_splat_mean_mm=float(np.concatenate(all_sq).mean()),
               samples=len(t_all))  # fmt: skip
    print(f"all ({len(t_all)} bulb sightings): {t_all.mean():.2f} mm mean, median "
          f"{np.median(t_all):.2f}, p95 {np.percentile(t_all, 95):.2f} (target ≤ 3 mm, paper "
          f"{PAPER_MM} mm: {t_all.mean() / PAPER_MM:.2f}×); with calibration errors at the "
          f"issue's targets: {n_all.mean():.2f} mm mean; moving spot {on_all.mean():.2f} mm with "
          f"latency compensation vs {off_all.mean():.2f} mm without")  # fmt: skip
    write_result("bench_sar_accuracy", res)


if __name__ == "__main__":
    main()
