"""Ground-plane calibration on a drawn survey (tests/calib/_ground_drawn.py: independent truth)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.calib._ground_drawn import DrawnSurvey, mast, write_survey
from tests.tolerances import GROUND_CENTROID_PX, GROUND_LOO_MEDIAN_M, GROUND_TRUTH_M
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
    gc = calibrate_ground(survey.folder, "hdr", skip_bad_planes=True)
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


def test_wgs84_points_give_the_same_calibration(survey: DrawnSurvey, thermal_gc, tmp_path: Path):
    folder = _copy(survey, tmp_path)
    rows = (folder / "points.csv").read_text().splitlines()
    import pymap3d

    out = ["point_id,kind,plane,lat_deg,lon_deg,alt_m"]
    for line in rows[1:]:
        pid, kind, plane, x, y, z, _, _ = line.split(",")
        lat, lon, alt = pymap3d.enu2geodetic(float(x), float(y), float(z), 48.137, 11.575, 520.0)
        out.append(f"{pid},{kind},{plane},{lat:.10f},{lon:.10f},{alt:.4f}")
    (folder / "points.csv").write_text("\n".join(out[:1] + out[1:][::-1]) + "\n")  # reversed order
    pts = read_points(folder / "points.csv", {"lat_deg": 48.137, "lon_deg": 11.575, "alt_m": 520})
    assert len(pts) == len(rows) - 1
    gc = calibrate_ground(folder, "thermal")
    for name in gc.planes("thermal"):
        np.testing.assert_allclose(
            gc.homography("thermal", name),
            thermal_gc.homography("thermal", name),
            rtol=1e-3,
            atol=1e-6,
        )


def test_rough_pose_prior_path(survey: DrawnSurvey, thermal_gc: GroundCalibration):
    rough = np.linalg.inv(survey.cameras["thermal"].cam_from_site).copy()
    rough[:3, 3] += (0.5, -0.4, 0.3)
    gc = calibrate_ground(survey.folder, "thermal", rough_site_from_cam=rough)
    for name in gc.planes("thermal"):
        assert set(gc.plane("thermal", name).point_id) == set(
            thermal_gc.plane("thermal", name).point_id
        )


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
