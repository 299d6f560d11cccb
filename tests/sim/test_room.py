"""The ``room`` scenario: recording layout, truth consistency, timing, variants, bad input.

Ground truth is read back from the recording's own files (``groundtruth/``) and checked
against its frames: depth pixels lie on ``scene.ply``, thermal pixels read the mesh's
temperatures, the timing matches ``time.yaml``.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial import cKDTree

from thermokit import ThermokitError
from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.camera import load
from thermokit.geometry import transform_from_quaternion
from thermokit.io import Recording
from thermokit.sim import (
    build_room_scenario,
    build_scenario,
    read_ply,
    room_frames,
    run_room,
    simulate,
    write_ply,
)

DURATION_S = 0.25


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("room") / "walk"
    simulate("room", out, seed=1, duration_s=DURATION_S)
    return out


def _tum(path: Path) -> tuple[np.ndarray, list[np.ndarray]]:
    rows = np.loadtxt(path, comments="#", ndmin=2)
    return rows[:, 0], [transform_from_quaternion(r[4:8], r[1:4]) for r in rows]


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    out = np.zeros_like(v)
    for k in range(3):
        np.add.at(out, f[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def test_recording_layout(walk: Path) -> None:
    rec = Recording.open(walk)
    assert rec.camera_ids == ["depth", "rgb", "thermal"]
    assert rec.kind("depth") == "depth" and rec.kind("rgb") == "color"
    assert rec.kind("thermal") == "thermal"
    assert rec.depth_scale("depth") == 1000.0
    assert rec.radiometry("thermal") is not None
    n = {c: len(list(rec.images(c))) for c in rec.camera_ids}
    assert n["depth"] == 8
    assert 7 <= n["rgb"] <= 8 and 6 <= n["thermal"] <= 7  # 30 / 30 / 25 Hz over 0.25 s
    d = next(rec.images("depth")).image
    assert d.shape == (480, 640) and d.dtype == np.float32
    assert np.isnan(d).any() and 0.5 < float(np.isfinite(d).mean()) < 0.999  # holes
    c = next(rec.images("rgb")).image
    assert c.shape == (480, 640, 3) and c.dtype == np.uint8
    gt = walk / "groundtruth"
    for name in ("cameras/depth.yaml", "cameras/rgb.yaml", "cameras/thermal.yaml", "rig.yaml",
                 "trajectory.txt", "capture_times.csv", "time.yaml", "scene.ply"):  # fmt: skip
        assert (gt / name).is_file(), name
    rig = rec.groundtruth.rig
    assert rig is not None and np.allclose(rig.rig_from_cam["depth"], np.eye(4))
    assert 0.04 < np.linalg.norm(rig.rig_from_cam["thermal"][:3, 3]) < 0.08


def test_trajectory_starts_at_identity_on_the_depth_clock(walk: Path) -> None:
    times, poses = _tum(walk / "groundtruth" / "trajectory.txt")
    assert np.allclose(poses[0], np.eye(4), atol=1e-9)
    stamps = [f.timestamp_s for f in Recording.open(walk).images("depth")]
    assert np.allclose(times, stamps, atol=1e-6)
    steps = [np.linalg.norm(b[:3, 3] - a[:3, 3]) for a, b in itertools.pairwise(poses)]
    assert 0 < max(steps) < 0.05  # smooth: < 1.5 m/s between frames


def test_depth_pixels_lie_on_the_scene_mesh(walk: Path) -> None:
    gt = walk / "groundtruth"
    v, f, props = read_ply(gt / "scene.ply")
    assert set(props) >= {"temperature", "apparent_temperature", "emissivity", "object_id"}
    normals = _vertex_normals(v, f)
    tree = cKDTree(v)
    cam = load(gt / "cameras" / "depth.yaml")
    _, poses = _tum(gt / "trajectory.txt")
    frames = list(Recording.open(walk).images("depth"))
    for k in (0, len(frames) - 1):
        depth = frames[k].image
        rows, cols = np.nonzero(np.isfinite(depth))
        sel = np.random.default_rng(0).choice(len(rows), 4000, replace=False)
        rows, cols = rows[sel], cols[sel]
        rays = cam.unproject(np.stack([cols, rows], 1).astype(float))
        pts_cam = rays * (depth[rows, cols] / rays[:, 2])[:, None]
        pts = pts_cam @ poses[k][:3, :3].T + poses[k][:3, 3]
        _, nearest = tree.query(pts)
        off = np.abs(np.sum((pts - v[nearest]) * normals[nearest], axis=1))
        z = pts_cam[:, 2]
        # within the sensor's noise: σ_z ≈ 1.4 mm · z², quantisation of 1/8 px in disparity
        tol = 0.004 * z**2 + 0.005
        assert np.median(off) < 0.01
        assert np.mean(off < tol) > 0.9, np.mean(off < tol)


def test_thermal_pixels_read_the_radiator_temperature(walk: Path) -> None:
    gt = walk / "groundtruth"
    v, f, props = read_ply(gt / "scene.ply")
    rec = Recording.open(walk)
    classes = rec.metadata["object_classes"]
    radiator_ids = [int(k) for k, name in classes.items() if name == "radiator"]
    cam = load(gt / "cameras" / "thermal.yaml")
    times, poses = _tum(gt / "trajectory_thermal.txt")
    frame = next(rec.images("thermal"))  # the first frame: the window wall and its radiator
    assert not frame.nuc
    pose = poses[frame.frame_index]
    on_radiator = np.isin(props["object_id"], radiator_ids)
    normals = _vertex_normals(v, f)
    pts_cam = (v - pose[:3, 3]) @ pose[:3, :3]
    n_cam = normals @ pose[:3, :3]
    view = pts_cam / np.linalg.norm(pts_cam, axis=1, keepdims=True)
    facing = np.abs(np.sum(n_cam * view, axis=1)) > 0.7
    sel = on_radiator & facing & (pts_cam[:, 2] > 0.3)
    uv, ok = cam.project(pts_cam[sel], return_valid=True)
    inside = ok & cam.in_image(np.nan_to_num(uv, nan=-1e9))
    assert inside.sum() > 200, "the radiator is in view of the first thermal frame"
    uv = uv[inside]
    want = props["apparent_temperature"][sel][inside]
    image = frame.image
    got = image[np.rint(uv[:, 1]).astype(int), np.rint(uv[:, 0]).astype(int)]
    err = got - want
    # the radiator spans ~40 … 58 °C; errors: sensor noise + blur at its outline
    assert float(want.max() - want.min()) > 10
    assert abs(float(np.median(err))) < 0.3
    assert float(np.median(np.abs(err))) < 0.4
    # hot at the top: vertices higher up (−y in the camera) read warmer
    assert np.corrcoef(-pts_cam[sel][inside][:, 1], got)[0, 1] > 0.8
    assert np.allclose(times[frame.frame_index], _capture(walk, "thermal", frame.frame_index))


def _capture(folder: Path, camera_id: str, index: int) -> float:
    t = Recording.open(folder).groundtruth.table("capture_times")
    assert t is not None
    row = (t["camera_id"] == camera_id) & (t["frame_index"] == index)
    return float(t["capture_time_s"][row][0])


def test_timestamps_follow_time_yaml(walk: Path) -> None:
    gt = walk / "groundtruth"
    time = yaml.safe_load((gt / "time.yaml").read_text())
    table = Recording.open(walk).groundtruth.table("capture_times")
    assert table is not None
    cam = table["camera_id"]
    lag = table["timestamp_s"] - table["capture_time_s"]
    assert np.allclose(lag[cam == "depth"], 0.0)
    assert np.allclose(lag[cam == "rgb"], time["rgb"]["offset_s"], atol=1e-9)
    delay = lag[cam == "thermal"] - time["thermal"]["offset_s"]
    assert np.all(delay >= 0) and np.all(delay <= time["thermal"]["delay"]["max_s"] + 1e-12)
    assert 0.04 <= time["thermal"]["offset_s"] <= 0.09
    periods = np.diff(table["capture_time_s"][cam == "thermal"])
    assert np.allclose(periods, 1 / 25)
    # reported timestamps (what the files say) are the same numbers
    stamps = [f.timestamp_s for f in Recording.open(walk).images("thermal")]
    assert np.allclose(stamps, table["timestamp_s"][cam == "thermal"])


def test_thermal_delays_and_nuc_schedule_over_a_minute() -> None:
    sc = build_room_scenario(seed=2, duration_s=60.0)
    th = sc.schedules["thermal"]
    delay = np.array([t.timestamp_s - t.capture_s for t in th]) - sc.thermal_timing.offset_s
    assert delay.min() >= 0
    assert (
        0.6 * sc.thermal_timing.delay_mean_s < np.median(delay) < 2 * sc.thermal_timing.delay_mean_s
    )
    assert np.all(np.diff([t.timestamp_s for t in th]) > 0)  # arrival order = capture order
    windows = np.array(sc.nuc_windows_s)
    assert len(windows) >= 7
    gaps = np.diff(windows[:, 0])
    assert np.all(
        np.abs(gaps - sc.thermal_timing.nuc_interval_s)
        <= 0.1 * sc.thermal_timing.nuc_interval_s + 1e-9
    )
    nuc = np.array([t.nuc for t in th])
    cap = np.array([t.capture_s for t in th])
    inside = np.zeros(len(th), bool)
    for a, b in windows:
        inside |= (cap >= a) & (cap < b)
    assert np.array_equal(nuc, inside)
    assert nuc.sum() == pytest.approx(len(windows) * 0.4 * 25, abs=len(windows))


def test_nuc_frames_are_frozen() -> None:
    sc = build_room_scenario(seed=3, duration_s=0.2)
    th = sc.schedules["thermal"]
    frozen = {2, 3}
    sc.schedules["thermal"] = [dataclasses.replace(t, nuc=t.frame_index in frozen) for t in th]
    images = {f.timing.frame_index: f.image for f in room_frames(sc) if f.camera_id == "thermal"}
    assert np.array_equal(images[2], images[1]) and np.array_equal(images[3], images[1])
    assert not np.array_equal(images[4], images[1])  # live again (the rig moved)


def test_same_seed_same_recording_for_any_worker_count(tmp_path: Path) -> None:
    a = build_room_scenario(seed=4, duration_s=0.1)
    b = build_room_scenario(seed=4, duration_s=0.1)
    fa = list(room_frames(a, workers=1))
    fb = list(room_frames(b, workers=2))
    assert [(f.camera_id, f.timing) for f in fa] == [(f.camera_id, f.timing) for f in fb]
    for x, y in zip(fa, fb, strict=True):
        assert np.array_equal(x.image, y.image)
    c = list(room_frames(build_room_scenario(seed=5, duration_s=0.1)))
    assert not np.array_equal(c[0].image, fa[0].image)


def test_dark_variant_is_dark_with_the_same_depth(tmp_path: Path) -> None:
    lit = list(room_frames(build_room_scenario(seed=6, duration_s=0.15)))
    dark = list(room_frames(build_room_scenario(seed=6, duration_s=0.15, dark=True)))
    rgb_lit = [f.image for f in lit if f.camera_id == "rgb"]
    rgb_dark = [f.image for f in dark if f.camera_id == "rgb"]
    assert np.mean(rgb_lit[-1]) > 60
    assert np.mean(rgb_dark[-1]) < 15  # near black …
    assert np.std(rgb_dark[-1].astype(float)) > 0.5  # … but sensor noise, not a constant
    depth_lit = [f.image for f in lit if f.camera_id == "depth"]
    depth_dark = [f.image for f in dark if f.camera_id == "depth"]
    for x, y in zip(depth_lit, depth_dark, strict=True):
        assert np.array_equal(x, y)  # depth does not need light
    th_lit = [f.image for f in lit if f.camera_id == "thermal"]
    th_dark = [f.image for f in dark if f.camera_id == "thermal"]
    assert np.mean(np.abs(th_lit[0].astype(float) - th_dark[0])) < 20  # counts: same scene


def test_timecal_ball_is_seen_where_the_truth_says(tmp_path: Path) -> None:
    out = tmp_path / "tc"
    run_room(build_room_scenario(seed=7, duration_s=0.2, variant="timecal"), out)
    rec = Recording.open(out)
    gt = out / "groundtruth"
    track = rec.groundtruth.table("target_track")
    assert track is not None
    for cid, pick in (("thermal", lambda im: im > 60.0),
                      ("rgb", lambda im: im.min(axis=2) >= 250)):  # fmt: skip
        cam = load(gt / "cameras" / f"{cid}.yaml")
        _, poses = _tum(gt / f"trajectory_{cid}.txt")
        for frame in list(rec.images(cid))[::3]:
            row = (track["camera_id"] == cid) & (track["frame_index"] == frame.frame_index)
            ball = np.array([track[k][row][0] for k in ("x_m", "y_m", "z_m")])
            pose = poses[frame.frame_index]
            uv = cam.project(((ball - pose[:3, 3]) @ pose[:3, :3])[None])[0]
            rr, cc = np.nonzero(pick(frame.image))
            assert len(rr) > 50
            centroid = np.array([cc.mean(), rr.mean()])
            assert np.linalg.norm(centroid - uv) < 1.5, (cid, centroid, uv)


def test_scene_mesh_temperatures() -> None:
    sc = build_room_scenario(seed=0, duration_s=0.1)
    from thermokit.sim._room_mesh import scene_mesh

    v, f, props = scene_mesh(sc.room.scene, sc.room.meshing, np.eye(4))  # site frame
    edges = np.linalg.norm(v[f[:, 1]] - v[f[:, 0]], axis=1)
    assert np.median(edges) <= 0.0301 and edges.max() < 0.06
    names = sc.metadata["object_classes"]
    t = props["temperature"]
    rad = np.isin(props["object_id"], [k for k, n in names.items() if n == "radiator"])
    top = rad & (v[:, 2] > 0.6)
    bottom = rad & (v[:, 2] < 0.25)
    assert t[top].mean() > t[bottom].mean() + 10
    wall = np.isin(props["object_id"], [k for k, n in names.items() if n == "wall"])
    corner = wall & (np.linalg.norm(v - (1.2, 3.6, 0.9), axis=1) < 0.05)  # a window corner
    mid = wall & (np.linalg.norm(v - (3.5, 3.6, 1.4), axis=1) < 0.1)
    assert t[corner].mean() < t[mid].mean() - 2  # the thermal bridge
    assert np.all(props["emissivity"] > 0) and np.all(props["emissivity"] <= 1)
    app = props["emissivity"] * t + (1 - props["emissivity"]) * sc.room.scene.reflected_c
    assert np.allclose(props["apparent_temperature"], app, atol=1e-4)


def test_ply_round_trip(tmp_path: Path) -> None:
    v = np.random.default_rng(0).normal(size=(5, 3))
    f = np.array([[0, 1, 2], [2, 3, 4]])
    t = np.linspace(10, 50, 5).astype(np.float32)
    write_ply(tmp_path / "m.ply", v, f, {"temperature": t, "object_id": np.arange(5)})
    v2, f2, p2 = read_ply(tmp_path / "m.ply")
    assert np.allclose(v2, v.astype(np.float32)) and np.array_equal(f2, f)
    assert np.array_equal(p2["temperature"], t) and p2["object_id"].dtype == np.int32
    with pytest.raises(InvalidInputError, match="faces"):
        write_ply(tmp_path / "bad.ply", v, np.array([[0, 1, 9]]))
    with pytest.raises(InvalidInputError, match="property"):
        write_ply(tmp_path / "bad.ply", v, f, {"t": np.zeros(3)})
    (tmp_path / "no.ply").write_bytes(b"not a mesh")
    with pytest.raises(ThermokitIOError, match="not a PLY"):
        read_ply(tmp_path / "no.ply")


def test_bad_input(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="duration must be > 0"):
        build_room_scenario(duration_s=-1.0)
    with pytest.raises(InvalidInputError, match="duration must be > 0"):
        build_room_scenario(duration_s=float("nan"))
    with pytest.raises(InvalidInputError, match=r"unknown room variant 'nope'.*walk, timecal"):
        build_room_scenario(variant="nope")
    with pytest.raises(InvalidInputError, match="seed"):
        build_room_scenario(seed=-1)
    with pytest.raises(InvalidInputError, match="room scenario only"):
        simulate("blindspot", tmp_path / "x", dark=True)
    with pytest.raises(InvalidInputError, match="room scenario only"):
        simulate("parking", tmp_path / "x", variant="timecal")
    with pytest.raises(InvalidInputError, match="calibration scenario only"):
        simulate("room", tmp_path / "x", views=3)
    with pytest.raises(InvalidInputError, match="build_room_scenario"):
        build_scenario("room")
    with pytest.raises(ThermokitError, match="not empty"):
        (tmp_path / "full").mkdir()
        (tmp_path / "full" / "f").write_text("x")
        simulate("room", tmp_path / "full", duration_s=0.05)


def test_default_walk_looks_at_walls_from_working_distance() -> None:
    from scipy.spatial.transform import Rotation

    from thermokit.sim import Renderer

    sc = build_room_scenario(seed=0)  # the default 20 s
    assert sc.duration_s == 20.0
    renderer = Renderer(sc.rig.cameras["depth"], supersample=1, psf_sigma_px=0.0)  # type: ignore[arg-type]
    cam = sc.rig.cameras["depth"]
    uv = np.array([[u, v] for u in (160.0, 320.0, 480.0) for v in (120.0, 240.0, 360.0)])
    rays = cam.unproject(uv)
    medians, poses = [], []
    for timing in sc.schedules["depth"][::3]:
        pose = sc.site_from_cam("depth", timing.capture_s)
        dist, _ = renderer.cast(sc.room.scene, pose, rays, timing.capture_s)
        medians.append(float(np.median(dist * rays[:, 2])))
        poses.append(pose)
    medians_a = np.array(medians)
    assert medians_a.min() > 0.7 and medians_a.max() < 4.5
    assert 1.5 < np.median(medians_a) < 3.0
    rot = Rotation.from_matrix(np.array([p[:3, :3] for p in poses]))
    step_deg = np.degrees((rot[1:] * rot[:-1].inv()).magnitude()) / 3  # per depth frame
    step_m = np.linalg.norm(np.diff([p[:3, 3] for p in poses], axis=0), axis=1) / 3
    assert step_deg.max() < 2.5  # ≤ 75°/s: consecutive frames overlap for odometry
    assert step_m.max() < 0.03  # ≤ 0.9 m/s
    # both rooms are visited: the route crosses the shared wall (x = 4.5 … 4.62 m)
    xs = np.array([p[0, 3] for p in poses])
    assert xs.min() < 3.0 and xs.max() > 5.0
