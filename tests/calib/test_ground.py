"""Ground-plane calibration on a drawn survey (tests/calib/_ground_drawn.py: independent truth)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.calib._ground_drawn import DrawnSurvey, mast, write_survey
from tests.tolerances import (
    GROUND_CENTROID_PX,
    GROUND_LOO_MEDIAN_M,
    GROUND_POSE_PX,
    GROUND_TRUTH_M,
    GROUND_WGS84_M,
)
from thermokit import CalibrationError, InvalidInputError, PatternNotFoundError, ThermokitIOError
from thermokit.calib import GroundCalibration, calibrate_ground, find_targets, read_points
from thermokit.calib._ground_homography import fit_plane


@pytest.fixture(scope="module")
def survey(tmp_path_factory: pytest.TempPathFactory) -> DrawnSurvey:
    cams = [
        mast("thermal", "thermal", (320, 240), 50.0, 0.0),
        mast("hdr", "hdr", (480, 300), 60.0, 0.2),
    ]
    folder = tmp_path_factory.mktemp("ground") / "survey"
    return write_survey(folder, cams, np.random.default_rng(7), per_plane=6)


@pytest.fixture(scope="module")
def thermal_gc(survey: DrawnSurvey) -> GroundCalibration:
    return calibrate_ground(survey.folder, "thermal")


def _true_ground_uv(survey: DrawnSurvey, cid: str, xyz: np.ndarray) -> np.ndarray:
    c = survey.cameras[cid]
    pc = xyz @ c.cam_from_site[:3, :3].T + c.cam_from_site[:3, 3]
    return ((pc / pc[:, 2:3]) @ c.camera.K.T)[:, :2]


def _copy(survey: DrawnSurvey, tmp_path: Path) -> Path:
    dst = tmp_path / "survey"
    shutil.copytree(survey.folder, dst)
    return dst


def test_thermal_buckets_calibrate_every_plane(survey: DrawnSurvey, thermal_gc: GroundCalibration):
    gc = thermal_gc
    assert gc.cameras == ("thermal",)
    assert set(gc.planes("thermal")) == {"pavement", "lot", "ramp"}
    for name in gc.planes("thermal"):
        p = gc.plane("thermal", name)
        assert p.points_used >= 5
        assert np.nanmedian(gc.loo_error_m("thermal", name)) < GROUND_LOO_MEDIAN_M
        # the truth: where each surveyed ground point really is in the image, mapped back
        uv = _true_ground_uv(survey, "thermal", p.xyz_m)
        xyz, _names = gc.image_to_site("thermal", uv)
        err = np.linalg.norm(xyz - p.xyz_m, axis=1)
        assert np.nanmedian(err) < GROUND_TRUTH_M, name
    true_pos = np.linalg.inv(survey.cameras["thermal"].cam_from_site)[:3, 3]
    est_pos = np.linalg.inv(gc.camera("thermal").cam_from_site)[:3, 3]
    assert np.linalg.norm(true_pos - est_pos) < 0.1


def test_bucket_height_is_corrected(survey: DrawnSurvey, thermal_gc: GroundCalibration):
    p = thermal_gc.plane("thermal", "lot")
    truth = _true_ground_uv(survey, "thermal", p.xyz_m)
    raw = np.median(np.linalg.norm(p.uv - truth, axis=1))  # blob centres: above the base
    moved = np.median(np.linalg.norm(p.ground_uv - truth, axis=1))
    assert moved < 0.5 and raw > 2 * moved


def test_hdr_marks_in_sun_and_shade(survey: DrawnSurvey):
    # one image file and explicit files (the folder path is the thermal tests')
    f = survey.folder
    gc = calibrate_ground(
        f / "frames" / "hdr" / "000000.png", "hdr", f / "calibration" / "hdr.yaml",
        points=f / "points.csv", planes=f / "planes.yaml", kind="hdr", skip_bad_planes=True,
    )  # fmt: skip
    p = gc.plane("hdr", "lot")
    uv = _true_ground_uv(survey, "hdr", p.xyz_m)
    xyz, names = gc.image_to_site("hdr", uv)
    assert set(names) == {"lot"}
    assert np.median(np.linalg.norm(xyz - p.xyz_m, axis=1)) < GROUND_TRUTH_M
    shaded = (p.xyz_m[:, 0] > -2) & (p.xyz_m[:, 0] < 3) & (p.xyz_m[:, 1] > 14)
    assert p.inlier[shaded].all()


def test_save_load_round_trip(thermal_gc: GroundCalibration, tmp_path: Path):
    path = thermal_gc.save(tmp_path / "ground.yaml")
    back = GroundCalibration.load(path)
    assert back.cameras == thermal_gc.cameras
    for name in thermal_gc.planes("thermal"):
        np.testing.assert_allclose(
            back.homography("thermal", name), thermal_gc.homography("thermal", name), rtol=1e-12
        )
        np.testing.assert_allclose(
            back.loo_error_m("thermal", name), thermal_gc.loo_error_m("thermal", name)
        )
    uv = np.array([[160.0, 150.0], [300.0, 100.0]])
    np.testing.assert_allclose(
        back.image_to_site("thermal", uv)[0], thermal_gc.image_to_site("thermal", uv)[0]
    )


def test_image_to_site_and_back(thermal_gc: GroundCalibration):
    gc = thermal_gc
    uv = np.array([[160.0, 200.0], [280.0, 80.0], [60.0, 120.0], [-50.0, 10.0]])
    xyz, names = gc.image_to_site("thermal", uv)
    assert names[-1] == "" and np.isnan(xyz[-1]).all()
    assert (names[:3] != "").all()
    back = gc.site_to_image("thermal", xyz[:3])
    np.testing.assert_allclose(back, uv[:3], atol=1e-6)
    assert gc.image_to_site("thermal", np.zeros((0, 2)))[0].shape == (0, 3)
    with pytest.raises(InvalidInputError, match="shape"):
        gc.image_to_site("thermal", np.zeros(2))
    with pytest.raises(InvalidInputError, match="no ground calibration for camera 'hdr'"):
        gc.planes("hdr")


@settings(max_examples=40, deadline=None)
@given(st.floats(0.05, 0.95), st.floats(0.05, 0.95))
def test_image_to_site_round_trip(thermal_gc: GroundCalibration, a: float, b: float):
    p = thermal_gc.plane("thermal", "lot")
    lo, hi = p.polygon_uv.min(axis=0), p.polygon_uv.max(axis=0)
    uv = (lo + np.array([a, b]) * (hi - lo))[None]
    xyz, names = thermal_gc.image_to_site("thermal", uv)
    if names[0] == "":
        assert np.isnan(xyz).all()
        return
    np.testing.assert_allclose(thermal_gc.site_to_image("thermal", xyz), uv, atol=1e-6)
    assert abs(xyz[0, 2] - thermal_gc.plane("thermal", names[0]).z_at(xyz[:, :2])[0]) < 1e-9


def test_site_to_image_above_the_ground_uses_the_pose(
    survey: DrawnSurvey, thermal_gc: GroundCalibration
):
    p = thermal_gc.plane("thermal", "lot")
    heads = p.xyz_m + np.array([0.0, 0.0, 1.7])  # a person's head above each lot bucket
    uv = thermal_gc.site_to_image("thermal", heads)
    np.testing.assert_allclose(uv, _true_ground_uv(survey, "thermal", heads), atol=GROUND_POSE_PX)


def test_wgs84_points_are_site_metres(survey: DrawnSurvey, tmp_path: Path):
    import pymap3d

    anchor = {"lat_deg": 48.137, "lon_deg": 11.575, "alt_m": 520.0}
    site = read_points(survey.folder / "points.csv")
    lines = ["point_id,kind,plane,lat_deg,lon_deg,alt_m"]
    for pid, kind, plane, (x, y, z) in zip(site.point_id, site.kind, site.plane, site.xyz_m,
                                           strict=True):  # fmt: skip
        lat, lon, alt = pymap3d.enu2geodetic(x, y, z, *anchor.values())
        lines.append(f"{pid},{kind},{plane},{lat:.10f},{lon:.10f},{alt:.4f}")
    path = tmp_path / "wgs84.csv"
    path.write_text("\n".join(lines[:1] + lines[1:][::-1]) + "\n")  # another order, too
    ll = read_points(path, anchor)
    order = [list(ll.point_id).index(p) for p in site.point_id]
    np.testing.assert_allclose(ll.xyz_m[order], site.xyz_m, atol=GROUND_WGS84_M)
    assert list(ll.plane[order]) == list(site.plane)


def test_too_few_points_on_a_plane_is_refused(survey: DrawnSurvey, tmp_path: Path):
    folder = _copy(survey, tmp_path)
    lines = (folder / "points.csv").read_text().splitlines()
    ramp_b = [ln for ln in lines[1:] if ",bucket,ramp," in ln]
    keep = [lines[0]] + [ln for ln in lines[1:] if ln not in ramp_b[3:]]
    (folder / "points.csv").write_text("\n".join(keep) + "\n")
    with pytest.raises(CalibrationError, match=r"plane 'ramp'.*needs ≥ 4.*--skip-bad-planes"):
        calibrate_ground(folder, "thermal")
    gc = calibrate_ground(folder, "thermal", skip_bad_planes=True)
    assert "ramp" not in gc.planes("thermal") and "lot" in gc.planes("thermal")


def test_a_missing_target_is_named(survey: DrawnSurvey, tmp_path: Path):
    folder = _copy(survey, tmp_path)
    with (folder / "points.csv").open("a") as f:
        f.write("B99,bucket,lot,-1.0,16.5,0.0,0,0\n")  # surveyed, but no bucket there
    gc = calibrate_ground(folder, "thermal")
    why = dict(gc.camera("thermal").missing)
    assert "B99" in why and "not found at" in why["B99"]


def test_no_target_at_all(survey: DrawnSurvey, tmp_path: Path):
    from thermokit.calib import calibrate_camera_ground
    from thermokit.camera import load

    cam = load(survey.folder / "calibration" / "thermal.yaml")
    pts = read_points(survey.folder / "points.csv")
    flat = np.full((240, 320), 12.0, np.float32)
    with pytest.raises(PatternNotFoundError, match="no bucket found in camera 'thermal'"):
        calibrate_camera_ground(
            flat,
            "thermal",
            cam,
            pts,
            {"lot": np.array([[0, 0], [9, 0], [9, 9]])},
            camera_id="thermal",
        )


def test_collinear_and_flipped_are_refused(rng: np.random.Generator):
    xy = np.c_[np.linspace(0, 10, 6), np.linspace(0, 5, 6)] + rng.normal(0, 1e-3, (6, 2))
    g = np.array([[20.0, -3, 300], [1, -15, 400], [0.001, 0.01, 1]])
    uv = (np.c_[xy, np.ones(6)] @ g.T)[:, :2] / (np.c_[xy, np.ones(6)] @ g.T)[:, 2:]
    with pytest.raises(CalibrationError, match="on one line"):
        fit_plane(uv, xy)
    xy = rng.uniform(0, 10, (6, 2))
    hom = np.c_[xy, np.ones(6)] @ g.T
    uv = hom[:, :2] / hom[:, 2:]
    fit_plane(uv, xy)  # seen from above: fine
    with pytest.raises(CalibrationError, match="flips the plane"):
        fit_plane(uv, xy * [-1.0, 1.0])  # x mirrored: the plane seen from below
    with pytest.raises(CalibrationError, match="needs ≥ 4"):
        fit_plane(uv[:3], xy[:3])


def test_find_targets_sub_pixel_and_gates(rng: np.random.Generator):
    s = 8
    yy, xx = np.mgrid[: 120 * s, : 160 * s]
    fine = np.full(xx.shape, 10.0)
    centres = [(40.37, 50.81), (110.62, 70.24)]
    for cu, cv in centres:
        fine[((xx + 0.5) / s - 0.5 - cu) ** 2 + ((yy + 0.5) / s - 0.5 - cv) ** 2 <= 16] = 55.0
    fine[(np.abs((xx + 0.5) / s - 80) < 12) & (np.abs((yy + 0.5) / s - 20) < 1.5)] = 55.0  # a line
    import cv2

    img = cv2.resize(fine, (160, 120), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 0.7) + rng.normal(0, 0.05, img.shape)
    det = find_targets(img.astype(np.float32), "thermal", focal_px=100.0, range_m=(3.0, 30.0))
    assert len(det) == 2
    order = np.argsort(det.uv[:, 0])
    np.testing.assert_allclose(det.uv[order], centres, atol=GROUND_CENTROID_PX)
    assert det.rejected  # the line: a candidate, rejected by a gate
    dark = find_targets((100.0 - img).astype(np.float32), "thermal", focal_px=100.0,
                        range_m=(3.0, 30.0), polarity="dark")  # fmt: skip
    assert len(dark) == 2
    with pytest.raises(InvalidInputError, match="polarity"):
        find_targets(img, "thermal", focal_px=100.0, polarity="up")
    with pytest.raises(InvalidInputError, match="uint16"):
        find_targets(img, "hdr", focal_px=100.0)


def test_survey_files_errors(survey: DrawnSurvey, tmp_path: Path):
    folder = _copy(survey, tmp_path)
    (folder / "points.csv").write_text("point_id,kind\nA,bucket\n")
    with pytest.raises(ThermokitIOError, match="needs x_m,y_m"):
        calibrate_ground(folder, "thermal")
    (folder / "points.csv").unlink()
    with pytest.raises(ThermokitIOError, match="--points"):
        calibrate_ground(folder, "thermal")
    with pytest.raises(InvalidInputError, match="lat/lon only"):
        p = tmp_path / "ll.csv"
        p.write_text("point_id,lat_deg,lon_deg\nA,48.1,11.5\n")
        read_points(p)
