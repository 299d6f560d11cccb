"""Cost and accuracy of the thermal part of ``thermokit map``, with ablations.

Claims (issue #21): the thermal part (thermal poses + raycast per-vertex fusion) costs
≤ 20 % wall time on top of the plain odometry + fusion (+ mesh) on the same frames, same run;
per-vertex temperature error median ≤ 0.5 K, p95 ≤ 1.5 K against the truth. Ablations on the
same mesh and trajectory: NUC frames used, no incidence limit, nearest-pose and linear poses
instead of the spline.

Data: ``--recording R`` (a ``thermokit sim room`` recording; truth = the nearest vertex of
``R/groundtruth/scene.ply``, property ``temperature``), else the synthetic box room of the
mapping tests (``tests/mapping/_synth.py``: raycast depth/colour/thermal, 12 ms thermal
clock offset, NUC frames frozen and 8 K off; truth = the analytic field at each vertex).

    python -m benchmarks.bench_mapping_thermal [--recording R] [--frames N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._common import write_result


def _truth(recording: Path | None) -> Any:
    if recording is None:
        from tests.mapping import _synth

        return _synth.temperature_at
    from scipy.spatial import cKDTree

    from thermokit.mapping import read_ply

    v, _, props = read_ply(recording / "groundtruth" / "scene.ply")
    tree = cKDTree(v)
    temp = props["temperature"]

    def lookup(points: np.ndarray) -> np.ndarray:
        return temp[tree.query(points)[1]]

    return lookup


def _geometry_m(mesh: Any, recording: Path | None) -> dict[str, float]:
    """Distance of the map's vertices to the true surface (median, p95), metres."""
    import open3d as o3d

    if recording is None:
        from tests.mapping import _synth

        v, f = _synth.scene_mesh()
    else:
        from thermokit.mapping import read_ply

        v, f, _ = read_ply(recording / "groundtruth" / "scene.ply")
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32)))
    d = scene.compute_distance(o3d.core.Tensor(mesh.vertices_m.astype(np.float32))).numpy()
    return {"median_m": float(np.median(d)), "p95_m": float(np.percentile(d, 95))}


def _errors(mesh: Any, temperature: np.ndarray, truth: Any) -> dict[str, float]:
    ok = np.isfinite(temperature)
    err = np.abs(temperature[ok] - truth(mesh.vertices_m[ok]))
    return {
        "median_k": float(np.median(err)) if len(err) else float("nan"),
        "p95_k": float(np.percentile(err, 95)) if len(err) else float("nan"),
        "coverage": float(ok.mean()),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recording", type=Path, default=None)
    ap.add_argument("--frames", type=int, default=40, help="depth frames of the synthetic room")
    ap.add_argument("--plain-runs", type=int, default=3, help="runs of odometry + fusion")
    args = ap.parse_args(argv)
    from thermokit.apps.mapping import MappingOptions, thermal_poses
    from thermokit.io import Recording
    from thermokit.mapping import (
        ReconstructionConfig,
        TemperatureProjector,
        ThermalView,
        extract_mesh,
        open_rgbd,
        reconstruct,
        thermal_frames,
    )

    tmp = None
    source = args.recording
    if source is None:
        from tests.mapping import _synth

        tmp = tempfile.TemporaryDirectory()
        source = Path(tmp.name) / "rec"
        _synth.write_recording(
            source,
            n_depth=args.frames,
            size_wh=(320, 240),
            thermal_wh=(160, 120),
            nuc_every=10,
            thermal_offset_s=0.012,
        )
        options = MappingOptions(
            reconstruction=ReconstructionConfig(method="point-to-plane"),
        )
        data = f"synthetic box room, {args.frames} depth frames 320x240, thermal 160x120 @ 25 Hz"
    else:
        options = MappingOptions()
        data = f"{source} (thermokit sim room)"
    truth = _truth(args.recording)
    frames = list(open_rgbd(source))

    plain_times, recon, mesh = [], None, None
    for _ in range(max(1, args.plain_runs)):
        t0 = time.perf_counter()
        recon = reconstruct(frames, options.reconstruction)
        mesh = extract_mesh(
            recon.grid,
            weight_threshold=options.weight_threshold,
            max_triangles=options.max_triangles,
        )
        plain_times.append(time.perf_counter() - t0)
    assert recon is not None and mesh is not None
    rec = Recording.open(source)
    images = list(thermal_frames(rec, "thermal"))

    def thermal_part(opts: MappingOptions) -> Any:
        poses, _, camera = thermal_poses(rec, recon.trajectory, opts)
        proj = TemperatureProjector(
            mesh,
            max_incidence_deg=opts.max_incidence_deg,
            skip_nuc=opts.skip_nuc,
            stride=opts.ray_stride,
            outlier_k=opts.outlier_k,
        )
        for frame in images:
            t, pose = poses[frame.frame_index]
            if pose is not None:
                proj.add(ThermalView(frame.image, pose, camera, frame.nuc, frame.frame_index, t))
        return proj.result()

    thermal_times = []
    result = None
    for _ in range(5):
        t0 = time.perf_counter()
        result = thermal_part(options)
        thermal_times.append(time.perf_counter() - t0)
    assert result is not None
    plain_s, thermal_s = statistics.median(plain_times), statistics.median(thermal_times)
    out: dict[str, Any] = {
        "data": data,
        "depth_frames": len(frames),
        "thermal_frames": len(images),
        "nuc_frames": int(sum(f.nuc for f in images)),
        "plain_odometry_fusion_mesh_s": plain_s,
        "thermal_part_s": thermal_s,
        "thermal_extra_ratio": thermal_s / plain_s,
        "target_extra_ratio": 0.20,
        "runs": {"plain": len(plain_times), "thermal": len(thermal_times)},
        "ate_rmse_m": None,
        "temperature": _errors(mesh, result.temperature_c, truth),
        "geometry_vertex_to_truth": _geometry_m(mesh, args.recording),
        "ablations": {},
    }
    seq = open_rgbd(source)
    if seq.reference is not None:
        from thermokit.mapping import absolute_trajectory_error

        out["ate_rmse_m"] = absolute_trajectory_error(recon.trajectory, seq.reference)["rmse_m"]
    for name, opts in (
        ("no NUC skipping", replace(options, skip_nuc=False)),
        ("no incidence limit", replace(options, max_incidence_deg=None)),
        ("nearest pose", replace(options, pose_method="nearest")),
        ("linear pose", replace(options, pose_method="linear")),
        ("no outlier rejection", replace(options, outlier_k=None)),
    ):
        out["ablations"][name] = _errors(mesh, thermal_part(opts).temperature_c, truth)
    for k, v in out.items():
        print(f"{k}: {v}")
    write_result("bench_mapping_thermal" + ("" if args.recording is None else "_room"), out)
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
