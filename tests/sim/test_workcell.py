"""The workcell scenario: truth consistency of the devices, the scene and the recording."""

from __future__ import annotations

import numpy as np
import pytest

from tests import tolerances as tol
from thermokit import InvalidInputError
from thermokit.camera import load, load_transform
from thermokit.geometry import invert_transform
from thermokit.io import Recording
from thermokit.sim import Workcell, build_scenario, simulate, simulate_workcell
from thermokit.sim._workcell_scene import BULB_BOARD, bulb_c


@pytest.fixture(scope="module")
def cell() -> Workcell:
    return Workcell(seed=3, rgb_scale=0.2)


def test_devices_match_the_issue(cell: Workcell) -> None:
    cams = cell.cameras
    assert cams["thermal"].resolution_wh == (382, 288)
    assert cams["depth"].resolution_wh == (640, 480)
    assert cams["projector"].resolution_wh == (1920, 1200)
    assert cams["thermal"].fov_deg()[0] == pytest.approx(62.0, abs=0.1)  # (tangential terms)
    hfov, vfov = cams["depth"].fov_deg()
    assert hfov == pytest.approx(58.0, abs=0.01) and vfov == pytest.approx(45.0, abs=0.5)
    # world = depth camera frame
    assert np.allclose(cell.rig.rig_from_cam["depth"], np.eye(4))
    # the devices stand apart (own tripods), 1–2 m from the bulbs
    centres = {k: v[:3, 3] for k, v in cell.rig.rig_from_cam.items()}
    assert np.linalg.norm(centres["thermal"] - centres["depth"]) > 0.1
    assert np.linalg.norm(centres["projector"] - centres["depth"]) > 0.1
    dist = np.linalg.norm(cell.bulb_points_depth(), axis=1)
    assert dist.min() > 1.0 and dist.max() < 2.0


def test_bulb_projects_onto_its_hot_pixel(cell: Workcell) -> None:
    t = 0.5
    thermal = cell.thermal_c(t)
    cam = cell.cameras["thermal"]
    thermal_from_depth = invert_transform(cell.rig.rig_from_cam["thermal"])
    pts = cell.bulb_points_depth() @ thermal_from_depth[:3, :3].T + thermal_from_depth[:3, 3]
    uv = cam.project(pts)
    assert cam.in_image(uv, margin_px=5).all()
    board_c = float(np.median(thermal[np.round(uv[:, 1]).astype(int) + 4,
                                      np.round(uv[:, 0]).astype(int)]))  # fmt: skip
    for u, v in uv:
        r0, c0 = round(v), round(u)
        win = thermal[r0 - 3 : r0 + 4, c0 - 3 : c0 + 4].astype(np.float64)
        w = np.clip(win - board_c, 0, None)
        rr, cc = np.mgrid[r0 - 3 : r0 + 4, c0 - 3 : c0 + 4]
        centroid = np.array([(w * cc).sum(), (w * rr).sum()]) / w.sum()
        assert np.hypot(*(centroid - (u, v))) < tol.SAR_BULB_THERMAL_PX
        assert win.max() > board_c + 20  # a hot bulb (~62 °C) on a ~24 °C board
    assert bulb_c(0.0) < bulb_c(10.0)


def test_depth_sees_the_bulbs_where_they_are(cell: Workcell) -> None:
    z = cell.true_depth_m(0.3)
    pts = cell.bulb_points_depth()
    uv = cell.cameras["depth"].project(pts)
    got = z[np.round(uv[:, 1]).astype(int), np.round(uv[:, 0]).astype(int)]
    assert np.abs(got - pts[:, 2]).max() < 0.003  # the board is tilted: < half a pixel off
    noisy = cell.depth_m(0.3)
    assert 0.0005 < np.isnan(noisy).mean() < 0.01  # dropouts
    diff = (noisy - z)[np.isfinite(noisy)]
    assert 0.0005 < diff.std() < 0.01
    assert np.allclose(noisy[np.isfinite(noisy)] * 1000, np.round(noisy[np.isfinite(noisy)] * 1000),
                       atol=1e-3)  # fmt: skip


def test_hot_spot_moves_and_motor_heats(cell: Workcell) -> None:
    a, b = cell.spot_depth(0.2), cell.spot_depth(0.7)
    assert 0.03 < np.linalg.norm(b - a) < 0.05  # 8 cm/s for 0.5 s
    cam = cell.cameras["thermal"]
    thermal_from_depth = invert_transform(cell.rig.rig_from_cam["thermal"])
    for t, p in ((0.2, a), (0.7, b)):
        img = cell.thermal_c(t)
        uv = cam.project((thermal_from_depth[:3, :3] @ p + thermal_from_depth[:3, 3])[None])[0]
        r, c = np.unravel_index(np.argmax(img), img.shape)
        assert np.hypot(c - uv[0], r - uv[1]) < 2.0  # the hottest pixel is the spot
        assert img.max() > 70


def test_recording_round_trip(tmp_path) -> None:
    out = tmp_path / "wc"
    rec = simulate_workcell(out, seed=2, duration_s=0.25, projector_poses=0)
    rec = Recording.open(out)
    assert rec.camera_ids == ["thermal", "depth", "rgb"]
    assert rec.kind("depth") == "depth" and rec.kind("rgb") == "color"
    depth = list(rec.images("depth"))
    rgb = list(rec.images("rgb"))
    thermal = list(rec.images("thermal"))
    assert len(depth) == len(rgb) >= 7 and len(thermal) >= 6
    assert depth[0].image.dtype == np.float32 and depth[0].image.shape == (480, 640)
    assert rgb[0].image.shape == (1024, 1280, 3)
    gt = out / "groundtruth"
    for name in ("thermal", "depth", "rgb", "projector"):
        assert (gt / "cameras" / f"{name}.yaml").is_file()
    assert load(gt / "cameras" / "projector.yaml").resolution_wh == (1920, 1200)
    cell_from_depth = load_transform(gt / "cell.yaml")
    assert cell_from_depth[2, 3] > 0.5  # the depth camera stands above the table
    bulbs = rec.groundtruth.table("bulbs")
    assert bulbs is not None and len(bulbs["bulb"]) == BULB_BOARD.n_points * len(depth)
    assert rec.metadata["latency_s"] == pytest.approx(0.045, abs=0.01)
    # depth stamps are late by the latency: the first depth frame's stamp - its capture time
    cap = rec.groundtruth.table("capture_times")
    assert cap is not None
    # the same seed gives the same recording
    again = simulate_workcell(tmp_path / "again", seed=2, duration_s=0.25, projector_poses=0)
    d2 = next(Recording.open(again.folder).images("depth")).image
    assert np.array_equal(d2, depth[0].image, equal_nan=True)


def test_workcell_errors(tmp_path) -> None:
    with pytest.raises(InvalidInputError, match="depth and colour cameras"):
        build_scenario("workcell")
    with pytest.raises(InvalidInputError, match="calibration scenario only"):
        simulate("workcell", tmp_path / "x", views=3)
    with pytest.raises(InvalidInputError, match="rgb_scale"):
        Workcell(0, rgb_scale=3.0)
    with pytest.raises(InvalidInputError, match="seed"):
        Workcell(-1)


def test_projected_pattern_lands_where_the_projector_points(cell: Workcell) -> None:
    # a bright square around the projector pixel of one bulb, black elsewhere: the colour
    # camera sees it lit at the bulb's pixel and only ambient light far from it
    proj, rgb = cell.cameras["projector"], cell.cameras["rgb"]
    p_from_d = invert_transform(cell.rig.rig_from_cam["projector"])
    r_from_d = invert_transform(cell.rig.rig_from_cam["rgb"])
    bulb = cell.bulb_points_depth()[12]
    u, v = proj.project((p_from_d[:3, :3] @ bulb + p_from_d[:3, 3])[None])[0]
    pattern = np.zeros((1200, 1920), np.uint8)
    pattern[int(v) - 30 : int(v) + 31, int(u) - 30 : int(u) + 31] = 255
    dark = cell.rgb(0.2, np.zeros_like(pattern)).astype(float)
    lit = cell.rgb(0.2, pattern).astype(float)
    ur, vr = rgb.project((r_from_d[:3, :3] @ bulb + r_from_d[:3, 3])[None])[0]
    r0, c0 = round(vr), round(ur)
    assert lit[r0, c0].sum() > 2.5 * dark[r0, c0].sum()  # ambient 25 %: lit ≈ 4× dark
    far = np.abs(lit - dark).sum(-1)
    far[r0 - 15 : r0 + 16, c0 - 15 : c0 + 16] = 0
    assert np.percentile(far, 99) < 25  # elsewhere only sensor noise (σ 2 per channel)
    assert np.abs(lit[r0, c0] - dark[r0, c0]).sum() > 100
    with pytest.raises(InvalidInputError, match="projector pattern"):
        cell.rgb(0.2, np.zeros((10, 10), np.uint8))


def test_projector_shadow(cell: Workcell) -> None:
    # under a white pattern, the wall behind the bulb board is partly in the board's shadow
    white = np.full((1200, 1920), 255, np.uint8)
    lit = cell.rgb(0.2, white).astype(float).sum(-1)
    amb = cell.rgb(0.2).astype(float).sum(-1)  # ambient light only = 100 %
    ratio = lit / np.maximum(amb, 1)
    # lit surfaces reach ~1.0 of the ambient-only picture, shadowed ones ~0.25
    assert (ratio > 0.85).mean() > 0.3 and ((ratio > 0.15) & (ratio < 0.4)).mean() > 0.01


def test_gray_code_captures_decode_to_the_true_projector_pixel(tmp_path) -> None:
    import cv2

    out = simulate_workcell(tmp_path / "gc", seed=1, duration_s=0.05, rgb_scale=0.1,
                            gray_code=True, projector_poses=0).folder  # fmt: skip
    rec = Recording.open(out)
    table = rec.groundtruth.table("gray_code")
    assert table is not None and list(table["pattern"][-2:]) == ["white", "black"]
    frames = [f.image for f in rec.images("rgb_gray")]
    assert len(frames) == len(table["pattern"]) == 46
    grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    gc = cv2.structured_light.GrayCodePattern.create(1920, 1200)
    gc.setWhiteThreshold(5)
    gc.setBlackThreshold(10)
    cell = Workcell(seed=1, rgb_scale=0.1)
    rig = cell.rig
    rgb, proj = rig.cameras["rgb"], rig.cameras["projector"]
    # camera pixels on the bulb board: the 3D point each sees, then its projector pixel
    d_from_r = rig.rig_from_cam["rgb"]
    r_from_d = invert_transform(d_from_r)
    hits, errs = 0, []
    for b in cell.bulb_points_depth()[::5]:
        uv = rgb.project((r_from_d[:3, :3] @ b + r_from_d[:3, 3])[None])[0]
        x, y = round(uv[0]), round(uv[1])
        err, pix = gc.getProjPixel(grey[:44], x, y)
        if err:
            continue
        hits += 1
        ray = rgb.unproject(np.array([[x, y]], float))[0]
        # the surface point seen at this camera pixel: cast it with the depth camera's truth
        # (the board plane through the bulbs)
        pts = cell.bulb_points_depth()
        c = pts.mean(0)
        n = np.linalg.svd(pts - c)[2][2]
        o, d = d_from_r[:3, 3], d_from_r[:3, :3] @ ray
        p = o + d * ((n @ (c - o)) / (n @ d))
        q = proj.project((rig.cam_from_rig("projector")[:3, :3] @ p
                          + rig.cam_from_rig("projector")[:3, 3])[None])[0]  # fmt: skip
        errs.append(np.hypot(*(np.asarray(pix, float) - q)))
    assert hits >= 4 and max(errs) <= 1.0  # nearest projector pixel: ≤ √2 / 2
