"""The ``parking`` test bed: the sensor node's recording layout and its ground truth agree.

One small recording (0.3 s, colour camera at 1/8 scale) is written once per module; the
long-scenario checks (events over 30 s, the HDR contrast at a moment with a car in the aisle)
build the scenario and render single instants instead of writing 30 s.
"""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from matplotlib.path import Path as MplPath
from scipy.spatial.transform import Rotation

from thermokit import InvalidInputError
from thermokit.camera import PinholeCamera, load
from thermokit.io import Recording
from thermokit.sim import build_parking, events_from_tracks, simulate
from thermokit.vehicle import DEFAULT_VEHICLE

CAMS = ("thermal", "hdr", "color")


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def rec(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    out = tmp_path_factory.mktemp("parking") / "R"
    # one render process: the renderers are built once (the hdr camera's 1 MP rays cost ~2 s)
    return simulate("parking", out, seed=1, duration_s=0.2, color_scale=0.125, workers=1)


@pytest.fixture(scope="module")
def long_sc():
    """The 30 s scenario (built, not rendered)."""
    return build_parking(0, 30.0, color_scale=0.125, lighting="sun")


def _pose(row: dict[str, str]) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat([float(row[k]) for k in ("qx", "qy", "qz", "qw")]).as_matrix()
    pose[:3, 3] = [float(row[k]) for k in ("x_m", "y_m", "z_m")]
    return pose


def _project(cam: PinholeCamera, world_from_cam: np.ndarray, pts: np.ndarray) -> np.ndarray:
    cam_from_world = np.linalg.inv(world_from_cam)
    return cam.project(pts @ cam_from_world[:3, :3].T + cam_from_world[:3, 3])


# ----------------------------------------------------------------------------- layout
def test_layout_follows_the_node_contract(rec: Recording) -> None:
    folder = rec.folder
    back = Recording.open(folder)
    assert back.camera_ids == list(CAMS)
    assert [back.kind(c) for c in CAMS] == ["thermal", "hdr", "color"]
    anchor = back.metadata["site_anchor"]
    assert set(anchor) == {"lat_deg", "lon_deg", "alt_m"}
    truth = back.groundtruth.cameras
    assert truth is not None
    sizes = {}
    for cid in CAMS:
        lab = load(folder / "calibration" / f"{cid}.yaml")
        assert isinstance(lab, PinholeCamera)
        np.testing.assert_allclose(lab.K, truth[cid].K)
        np.testing.assert_allclose(lab.distortion.coefficients, truth[cid].distortion.coefficients)
        sizes[cid] = lab.resolution_wh
    assert sizes == {"thermal": (640, 480), "hdr": (1280, 800), "color": (384, 256)}
    fs = cv2.FileStorage(str(folder / "calibration" / "color.yaml"), cv2.FILE_STORAGE_READ)
    tca = {k: fs.getNode("tca_scale").getNode(k).real() for k in "rgb"}
    assert tca["g"] == 1.0 and tca["r"] > 1.0 > tca["b"]
    img = next(back.images("hdr")).image
    assert img.dtype == np.uint16 and img.shape == (800, 1280)
    img = next(back.images("color")).image
    assert img.dtype == np.uint8 and img.shape == (256, 384, 3)
    for name in ("tracks.csv", "camera_poses.csv", "events.csv", "zones.yaml", "rig.yaml",
                 "boxes/thermal.txt", "boxes/hdr.txt", "boxes/color.txt"):  # fmt: skip
        assert (folder / "groundtruth" / name).is_file(), name
    survey = Recording.open(folder / "survey")
    assert survey.camera_ids == list(CAMS)
    assert [len(survey.index(c)[0]) for c in CAMS] == [1, 1, 1]
    points = _csv(folder / "survey" / "points.csv")
    for plane in ("lot", "ramp", "pavement"):
        for kind in ("bucket", "mark"):
            assert sum(p["plane"] == plane and p["kind"] == kind for p in points) >= 6
    planes = yaml.safe_load((folder / "survey" / "planes.yaml").read_text())["cameras"]
    assert set(planes) == set(CAMS)
    for cid in CAMS:
        assert set(planes[cid]) == {"lot", "ramp", "pavement"}


def test_survey_points_are_the_same_spot_in_metres_and_wgs84(rec: Recording) -> None:
    pymap3d = pytest.importorskip("pymap3d")
    anchor = rec.metadata["site_anchor"]
    for p in _csv(rec.folder / "survey" / "points.csv"):
        e, n, _ = pymap3d.geodetic2enu(float(p["lat_deg"]), float(p["lon_deg"]), anchor["alt_m"]
                                       + float(p["z_m"]), anchor["lat_deg"], anchor["lon_deg"],
                                       anchor["alt_m"])  # fmt: skip
        assert abs(e - float(p["x_m"])) < 0.01 and abs(n - float(p["y_m"])) < 0.01


def test_cameras_share_the_trigger_and_shake_as_one_head(rec: Recording) -> None:
    idx = {c: rec.index(c) for c in CAMS}
    np.testing.assert_array_equal(idx["hdr"][0], idx["color"][0])
    assert set(idx["thermal"][0]) <= set(idx["hdr"][0]) and len(idx["hdr"][0]) == 2
    stamps = {c: dict(zip(idx[c][0], idx[c][1], strict=True)) for c in CAMS}
    for k, t in stamps["thermal"].items():
        assert abs(stamps["hdr"][k] - t) <= 1e-3 and abs(stamps["color"][k] - t) <= 1e-3
    rows = _csv(rec.folder / "groundtruth" / "camera_poses.csv")
    by_frame: dict[str, dict[str, np.ndarray]] = {}
    for r in rows:
        by_frame.setdefault(r["frame_index"], {})[r["camera_id"]] = _pose(r)
    rel0 = None
    for poses in by_frame.values():
        rel = [np.linalg.inv(poses["thermal"]) @ poses[c] for c in ("hdr", "color")]
        if rel0 is None:
            rel0 = rel
        for a, b in zip(rel, rel0, strict=True):  # rigid head: fixed mounts under the shake
            np.testing.assert_allclose(a, b, atol=1e-9)
        assert abs(np.linalg.norm(poses["hdr"][:3, 3] - poses["color"][:3, 3]) - 0.45) < 1e-9
    rot = [by_frame[k]["thermal"][:3, :3] for k in sorted(by_frame, key=int)]
    assert np.degrees(Rotation.from_matrix(rot[0].T @ rot[-1]).magnitude()) > 0.005  # it shakes


# ----------------------------------------------------------------------------- survey
def test_buckets_and_marks_are_where_surveyed(rec: Recording) -> None:
    survey = Recording.open(rec.folder / "survey")
    cams = rec.groundtruth.cameras
    rig = rec.groundtruth.rig
    assert cams is not None and rig is not None
    # calm air: the survey's head pose is the recording's pose without the shake
    rows = _csv(rec.folder / "groundtruth" / "camera_poses.csv")
    first = next(r for r in rows if r["camera_id"] == "thermal")
    shaken = _pose(first)
    shake = Rotation.from_rotvec([float(first[k]) for k in ("rx_rad", "ry_rad", "rz_rad")])
    head = shaken.copy()
    head[:3, :3] = shaken[:3, :3] @ shake.as_matrix().T
    points = _csv(rec.folder / "survey" / "points.csv")
    xyz = {p["point_id"]: np.array([float(p[k]) for k in ("x_m", "y_m", "z_m")]) for p in points}
    thermal = next(survey.images("thermal")).image
    hits, seen = 0, 0
    for p in points:
        if p["kind"] != "bucket":
            continue
        (u, v), (u2, v2) = _project(cams["thermal"], head, np.stack(
            [xyz[p["point_id"]], xyz[p["point_id"]] + (0.0, 1.0, 0.0)]))  # fmt: skip
        if not (3 <= u < 637 and 3 <= v < 477 and 3 <= u2 < 637 and 3 <= v2 < 477):
            continue
        seen += 1
        r, c, r2, c2 = round(v), round(u), round(v2), round(u2)
        hits += int(thermal[r - 1 : r + 2, c - 1 : c + 2].max() > 35.0 and thermal[r2, c2] < 25.0)
    assert seen >= 15 and hits >= seen - 1, (seen, hits)
    for cid in ("hdr", "color"):
        image = next(survey.images(cid)).image.astype(np.float64)
        grey = image if image.ndim == 2 else image.mean(axis=2)
        pose = head @ rig.rig_from_cam[cid]
        w, h = cams[cid].resolution_wh
        seen = bright = 0
        for p in points:
            if p["kind"] != "mark":
                continue
            here = xyz[p["point_id"]]
            uv = _project(cams[cid], pose, np.stack([here, here + np.array([0.6, 0.0, 0.0])]))
            if not np.all((uv >= 2) & (uv < (w - 2, h - 2))):
                continue
            seen += 1
            (u, v), (ub, vb) = np.rint(uv).astype(int)
            peak, ground = grey[v - 1 : v + 2, u - 1 : u + 2].max(), grey[vb, ub]
            # hdr: linear counts; colour: sRGB levels
            bright += int(peak > 2.0 * ground if cid == "hdr" else peak > ground + 35.0)
        assert seen >= 15 and bright >= 0.85 * seen, (cid, seen, bright)


def test_plane_polygons_hold_their_points(rec: Recording) -> None:
    planes = yaml.safe_load((rec.folder / "survey" / "planes.yaml").read_text())["cameras"]
    cams = rec.groundtruth.cameras
    rig = rec.groundtruth.rig
    first = next(r for r in _csv(rec.folder / "groundtruth" / "camera_poses.csv"))
    shake = Rotation.from_rotvec([float(first[k]) for k in ("rx_rad", "ry_rad", "rz_rad")])
    head = _pose(first)
    head[:3, :3] = head[:3, :3] @ shake.as_matrix().T
    points = _csv(rec.folder / "survey" / "points.csv")
    for cid in CAMS:
        cam = cams[cid]
        pin = PinholeCamera(cam.K, cam.resolution_wh)  # undistorted image: same K, no lens
        pose = head @ rig.rig_from_cam[cid]
        for p in points:
            uv = _project(pin, pose, np.array([[float(p[k]) for k in ("x_m", "y_m", "z_m")]]))
            if not pin.in_image(uv)[0]:
                continue
            inside = [name for name, poly in planes[cid].items()
                      if MplPath(np.array(poly)).contains_point(uv[0], radius=-1e-6)]  # fmt: skip
            assert p["plane"] in inside, (cid, p["point_id"], inside)


# ----------------------------------------------------------------------------- objects
def test_footprints_project_to_the_box_bottoms(rec: Recording) -> None:
    cams = rec.groundtruth.cameras
    tracks = _csv(rec.folder / "groundtruth" / "tracks.csv")
    poses = {(r["camera_id"], int(r["frame_index"])): _pose(r)
             for r in _csv(rec.folder / "groundtruth" / "camera_poses.csv")}  # fmt: skip
    boxes = rec.groundtruth.boxes
    assert boxes is not None
    checked = {"person": 0, "car": 0}
    for cid in CAMS:
        b = boxes[cid]
        w, h = cams[cid].resolution_wh
        px = w / 640  # tolerances in thermal pixels
        for k in range(len(b["frame_index"])):
            f, oid = int(b["frame_index"][k]), int(b["object_id"][k])
            x0, y0, x1, y1 = b["xyxy"][k]
            if b["visibility"][k] < 0.99 or x0 < 2 or y0 < 2 or x1 > w - 2 or y1 > h - 2:
                continue
            t = next(r for r in tracks if int(r["frame_index"]) == f and int(r["object_id"]) == oid)
            c = np.array([float(t["x_m"]), float(t["y_m"]), float(t["z_m"])])
            heading = float(t["heading_rad"])
            pose = poses[(cid, f)]
            if t["class"] == "person":
                ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
                ring = c + 0.13 * np.c_[np.cos(ang), np.sin(ang), 0 * ang]
                v = _project(cams[cid], pose, ring)[:, 1]
                assert abs(y1 - v.max()) <= 2.5 * px + 1.0, (cid, oid, y1, v.max())
            else:
                fwd = np.array([np.cos(heading), np.sin(heading), 0.0])
                left = np.array([-fwd[1], fwd[0], 0.0])
                hl, hw = DEFAULT_VEHICLE.length_m / 2, DEFAULT_VEHICLE.width_m / 2
                corners = [c + a * hl * fwd + s * hw * left for a in (-1, 1) for s in (-1, 1)]
                v_c = _project(cams[cid], pose, c[None])[0, 1]
                v_near = _project(cams[cid], pose, np.array(corners))[:, 1].max()
                assert v_c < y1 <= v_near + 1.5 * px, (cid, oid, v_c, y1, v_near)
            checked[t["class"]] += 1
    assert checked["person"] >= 6 and checked["car"] >= 6, checked


def test_tracks_stand_on_the_surveyed_planes(long_sc) -> None:
    from thermokit.sim._parking_run import tracks_table

    tracks = tracks_table(long_sc)
    # the planes through the surveyed points (least squares z = a x + b y + c per plane)
    from thermokit.sim._parking_scene import survey_layout

    fit = {}
    for plane in ("lot", "ramp", "pavement"):
        pts = np.array([p[3:] for p in survey_layout() if p[2] == plane])
        coef, *_ = np.linalg.lstsq(np.c_[pts[:, :2], np.ones(len(pts))], pts[:, 2], rcond=None)
        fit[plane] = coef
    on = {"lot": 0, "ramp": 0, "pavement": 0}
    for x, y, z, plane in zip(tracks["x_m"], tracks["y_m"], tracks["z_m"], tracks["plane"],
                              strict=True):  # fmt: skip
        if plane in fit:
            assert abs(z - fit[plane] @ (x, y, 1.0)) < 1e-6
            on[plane] += 1
    assert min(on.values()) > 20  # people and cars on all three planes
    ramp = [c for c, p in zip(tracks["class"], tracks["plane"], strict=True) if p == "ramp"]
    assert "car" in ramp and "person" in ramp  # the cars come over the ramp, a person too


# ----------------------------------------------------------------------------- events
def _events_by_hand(tracks: dict, zones: dict, times: np.ndarray) -> list[tuple]:
    out = []
    ids = np.asarray(tracks["object_id"]).astype(int)
    for oid in np.unique(ids):
        sel = np.flatnonzero(ids == oid)
        t = np.asarray(tracks["time_s"], float)[sel]
        xy = np.c_[np.asarray(tracks["x_m"], float)[sel], np.asarray(tracks["y_m"], float)[sel]]
        cls = str(np.asarray(tracks["class"])[sel][0])
        for zone, poly in zones.items():
            inside = MplPath(np.array(poly)).contains_points(xy, radius=1e-9)
            state = bool(inside[0])
            if state and t[0] > times[0]:
                out.append((round(t[0], 6), "arrive", cls, zone, int(oid)))
            for k in range(1, len(t)):
                if inside[k] != state:
                    out.append((round(t[k], 6), "arrive" if inside[k] else "leave", cls, zone,
                                int(oid)))  # fmt: skip
                    state = bool(inside[k])
            if state and t[-1] < times[-1]:
                out.append((round(t[-1], 6), "leave", cls, zone, int(oid)))
    return sorted(out)


def test_events_are_the_true_tracks_crossing_the_zones(long_sc) -> None:
    from thermokit.sim._parking_run import parking_events, tracks_table

    sc = long_sc
    from thermokit.sim._parking_scene import ZONES as zones

    ev = parking_events(sc)
    got = sorted(zip((round(t, 6) for t in ev["time_s"]), ev["type"], ev["class"], ev["zone"],
                     ev["object_id"], strict=True))  # fmt: skip
    times = np.array([t.capture_s for t in sc.schedule])
    assert got == _events_by_hand(tracks_table(sc), zones, times)
    kinds = {(e[1], e[2]) for e in got}
    assert kinds >= {("arrive", "car"), ("leave", "car"), ("arrive", "person"),
                     ("leave", "person")}  # fmt: skip
    assert sum(e[1] == "arrive" for e in got) >= 5 and sum(e[1] == "leave" for e in got) >= 5
    # a person getting into a car leaves the lot where they vanish (not at a zone edge)
    vanish = [e for e in got if e[1] == "leave" and e[2] == "person" and e[3] == "lot"]
    assert vanish


def test_written_events_match_written_tracks_and_zones(rec: Recording) -> None:
    gt = rec.folder / "groundtruth"
    zones = yaml.safe_load((gt / "zones.yaml").read_text())["zones"]
    tracks = rec.groundtruth.tracks
    times = np.unique(tracks["time_s"])
    ev = events_from_tracks(tracks, zones, times, 0.3)
    rows = _csv(gt / "events.csv")
    assert [(float(r["time_s"]), r["type"], r["class"], r["zone"], int(r["object_id"]))
            for r in rows] == list(zip(ev["time_s"], ev["type"], ev["class"], ev["zone"],
                                        ev["object_id"], strict=True))  # fmt: skip
    with (gt / "events.csv").open() as f:
        assert f.readline().strip() == "time_s,type,class,zone,object_id"


# ----------------------------------------------------------------------------- optics
def test_tca_shifts_red_against_blue_towards_the_border(rec: Recording) -> None:
    image = next(Recording.open(rec.folder / "survey").images("color")).image.astype(np.float32)
    h, w = image.shape[:2]
    k = rec.groundtruth.cameras["color"].K
    win = cv2.createHanningWindow((48, 48), cv2.CV_32F)
    du, dx = [], []
    for v0 in np.linspace(40, h - 48, 5).astype(int):
        for u0 in np.linspace(0, w - 48, 8).astype(int):
            patch = (slice(v0, v0 + 48), slice(u0, u0 + 48))
            (shift, _), _ = cv2.phaseCorrelate(image[..., 2][patch], image[..., 0][patch], win)
            du.append(u0 + 23.5 - k[0, 2])
            dx.append(shift)  # red relative to blue, pixels
    du, dx = np.array(du), np.array(dx)
    slope = float(du @ dx / (du @ du))  # red − blue shift per pixel from the centre
    fs = cv2.FileStorage(str(rec.folder / "calibration" / "color.yaml"), cv2.FILE_STORAGE_READ)
    s_r, s_b = (fs.getNode("tca_scale").getNode(c).real() for c in "rb")
    # (sub-pixel phase correlation of 48 px patches under-reads shifts below a pixel)
    assert abs(slope - (s_r - s_b)) < 0.5 * (s_r - s_b), (slope, s_r - s_b)
    border = np.abs(du) > 0.6 * k[0, 2]
    assert np.mean(np.abs(dx[border])) > 2 * np.mean(np.abs(dx[np.abs(du) < 0.2 * k[0, 2]]))


def _under_car_mask(sc, renderer, cid: str, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of the ground under a car body (site geometry), and of cars."""
    pose = sc.world_from_cam(cid, t)
    depth, index, parts = renderer.trace(sc.world.scene, pose, t)
    rays = np.stack([renderer._rays.x, renderer._rays.y, renderer._rays.z], -1)
    pts = (rays * np.where(np.isfinite(depth), depth, 0)[..., None]) @ pose[:3, :3].T + pose[:3, 3]
    objects = np.array([p.object_index for p in parts] + [-1])[index]
    cls = np.array([o.class_name for o in sc.world.scene.objects] + ["sky"])[objects]
    under = np.zeros(depth.shape, bool)
    for obj in sc.world.scene.objects:
        if obj.class_name == "car" and obj.is_active(t):
            m = obj.world_from_object(t)
            q = (pts - m[:3, 3]) @ m[:3, :3]
            under |= (np.abs(q[..., 0]) < 2.0) & (np.abs(q[..., 1]) < 0.7) & (cls == "ground")
    return under, cls == "car"


def test_hdr_resolves_a_sunlit_scene_of_ten_thousand_to_one(long_sc) -> None:
    from thermokit.sim._parking_light import HdrSensor, grey
    from thermokit.sim._parking_run import _make_shadow, make_parking_renderers, render_visible

    sc = long_sc
    renderers = make_parking_renderers(sc.cameras)
    t = 4.0  # car A drives along the aisle: the low sun glints on its clear coat
    shadow = _make_shadow(sc)
    assert shadow is not None
    rad, _ = render_visible(sc, renderers["hdr"], "hdr", t, shadow, shadow.depth(sc.world.scene, t))
    sensor = HdrSensor(np.random.default_rng(0))
    sensor.capture(grey(rad))
    counts, _ = sensor.capture(grey(rad))
    under, car = _under_car_mask(sc, renderers["hdr"], "hdr", t)
    assert under.sum() > 500 and car.sum() > 5000
    shadow_counts = float(np.median(counts[under]))
    assert counts.max() < 65535 and shadow_counts >= 1.0  # no clipping, the shadow resolved
    assert counts[car].max() / shadow_counts >= 1e4


def test_night_makes_the_colour_camera_dark_and_noisy() -> None:
    from thermokit.sim._parking_run import make_parking_renderers, render_visible
    from thermokit.sim._visible import ColorSensor

    out = {}
    for lighting in ("sun", "shade", "night"):
        sc = build_parking(0, 2.0, color_scale=0.125, lighting=lighting)
        renderer = make_parking_renderers(sc.cameras)["color"]
        rad, _ = render_visible(sc, renderer, "color", 0.5, None, None)
        sensor = ColorSensor(np.random.default_rng(1))
        frames = [sensor.capture(rad) for _ in range(12)]  # the auto-exposure settles
        (a, _), (b, exposure) = frames[-2], frames[-1]
        diff = a.astype(float) - b.astype(float)  # same scene: the difference is the noise
        out[lighting] = (a.mean(), diff.std() / max(a.mean(), 1e-3), exposure)
    assert out["sun"][0] > 60 and out["shade"][0] > 60 and out["night"][0] < 20
    assert out["night"][2] >= 7.9  # at the longest exposure / highest gain
    assert out["night"][1] > 3 * out["sun"][1]  # relatively far noisier


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lighting": "dusk"}, r"unknown lighting 'dusk'.*sun, shade, night"),
        ({"color_scale": 0.0}, r"color scale must be in \(0, 1\]"),
        ({"color_scale": -0.5}, r"color scale must be in \(0, 1\]"),
        ({"color_scale": 1.5}, r"color scale must be in \(0, 1\]"),
        ({"color_scale": float("nan")}, r"color scale must be in \(0, 1\]"),
        ({"color_scale": 0.01}, r"--color-scale >= "),
        ({"drive": "turns"}, "blindspot scenario only"),
    ],
)
def test_bad_options_are_refused(tmp_path: Path, kwargs: dict, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        simulate("parking", tmp_path / "r", duration_s=0.1, **kwargs)
    assert not (tmp_path / "r").exists()


def test_parking_options_elsewhere_are_refused(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="parking scenario only"):
        simulate("blindspot", tmp_path / "b", lighting="night")
    with pytest.raises(InvalidInputError, match="parking scenario only"):
        simulate("room", tmp_path / "r", color_scale=0.5)


def test_cli_refuses_a_bad_colour_scale(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from thermokit.cli import app

    result = CliRunner().invoke(app, ["sim", "parking", "--out", str(tmp_path / "c"),
                                      "--color-scale", "0"])  # fmt: skip
    assert isinstance(result.exception, InvalidInputError)
    assert "--color-scale" in str(result.exception)
    result = CliRunner().invoke(app, ["sim", "parking", "--out", str(tmp_path / "c"),
                                      "--lighting", "moon"])  # fmt: skip
    assert isinstance(result.exception, InvalidInputError)
    assert "--lighting sun | shade | night" in str(result.exception)


@pytest.mark.slow
def test_recording_does_not_depend_on_the_render_processes(tmp_path: Path) -> None:
    def files(folder: Path) -> dict[str, bytes]:
        return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
                if p.is_file()}  # fmt: skip

    kw = {"seed": 2, "duration_s": 1.5, "color_scale": 0.125, "lighting": "night"}
    one = files(simulate("parking", tmp_path / "one", workers=1, **kw).folder)
    two = files(simulate("parking", tmp_path / "two", workers=2, **kw).folder)
    assert one.keys() == two.keys() and [k for k in one if one[k] != two[k]] == []
    assert sum(k.startswith("frames/hdr/") for k in one) == 15  # 10 Hz for 1.5 s
