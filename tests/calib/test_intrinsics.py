"""Intrinsic calibration: exact projected points + noise, drawn images, bad input."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.calib._drawn import random_pose, render_board
from tests.tolerances import (
    INTR_DENSE_PX,
    INTR_FOCAL_REL,
    INTR_PP_PX,
    INTR_RMS_NOISE_REL,
    INTR_STD_AGREEMENT_REL,
)
from thermokit import CalibrationError, InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.calib import (
    BoardDetection,
    IntrinsicsResult,
    calibrate_detections,
    calibrate_intrinsics,
    intrinsics_information,
    load_intrinsics,
    projection_uncertainty_px,
    reprojection_difference_px,
    uncertainty_grid,
    validate_detection,
)
from thermokit.camera import FisheyeDistortion, PinholeCamera, load, save
from thermokit.geometry import apply_transform
from thermokit.sim import panotherm_camera
from thermokit.thermal import ThermalFrame

BOARD = BoardSpec.parse("acircles:4x11:20mm")
NOISE_PX = 0.1
PANOTHERM = panotherm_camera()
#: a Kannala–Brandt lens of the same field of view, for the fisheye model
FISHEYE = PinholeCamera.from_hfov(
    (320, 240), 105.0, FisheyeDistortion([0.02, -0.01, 0.003, -0.001])
)


def _views(camera: PinholeCamera, n: int, seed: int, noise_px: float = NOISE_PX):
    """Exact projections of random board poses + Gaussian pixel noise, as detections."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        pose = random_pose(camera, BOARD, rng, distance_m=(0.2, 0.45), max_tilt_deg=40)
        uv = camera.project(apply_transform(pose, BOARD.object_points()))
        uv = uv + rng.normal(0, noise_px, uv.shape)
        out.append(BoardDetection(BOARD, uv, camera.resolution_wh, "exact", "exact",
                                  validate_detection(BOARD, uv), f"view {k}"))  # fmt: skip
    return out


def _dense_inside(result: IntrinsicsResult, truth: PinholeCamera) -> float:
    """Largest model difference within the radius the board points reach."""
    w, h = truth.resolution_wh
    d = reprojection_difference_px(result.camera, truth, step_px=4.0)
    u = np.unique(np.r_[np.arange(0.0, w - 1, 4.0), w - 1.0])
    v = np.unique(np.r_[np.arange(0.0, h - 1, 4.0), h - 1.0])
    uu, vv = np.meshgrid(u, v)
    pts = np.concatenate([x.image_points for x in result.views])
    r_max = np.linalg.norm(pts - [truth.cx, truth.cy], axis=1).max()
    inside = np.hypot(uu.ravel() - truth.cx, vv.ravel() - truth.cy) <= r_max
    return float(np.nanmax(d[inside]))


@pytest.fixture(scope="module")
def radtan() -> IntrinsicsResult:
    return calibrate_detections(_views(PANOTHERM, 20, seed=0), "radtan5")


@pytest.mark.parametrize(("truth", "model"), [(PANOTHERM, "rational8"), (FISHEYE, "fisheye")])
def test_models_recover_the_lens(truth: PinholeCamera, model: str) -> None:
    result = calibrate_detections(_views(truth, 20, seed=0), model)
    assert result.model == model
    assert result.camera.distortion.kind == ("fisheye" if model == "fisheye" else "radtan")
    assert len(result.camera.distortion.coefficients) == (4 if model == "fisheye" else 8)
    cam = result.camera
    assert abs(cam.fx / truth.fx - 1) <= INTR_FOCAL_REL
    assert abs(cam.fy / truth.fy - 1) <= INTR_FOCAL_REL
    assert np.hypot(cam.cx - truth.cx, cam.cy - truth.cy) <= INTR_PP_PX
    assert _dense_inside(result, truth) <= INTR_DENSE_PX
    assert abs(result.rms_px - np.sqrt(2) * NOISE_PX) <= INTR_RMS_NOISE_REL * np.sqrt(2) * NOISE_PX


def test_radtan5_recovers_the_panotherm_lens(radtan: IntrinsicsResult) -> None:
    cam = radtan.camera
    assert abs(cam.fx / PANOTHERM.fx - 1) <= INTR_FOCAL_REL
    assert abs(cam.fy / PANOTHERM.fy - 1) <= INTR_FOCAL_REL
    assert np.hypot(cam.cx - PANOTHERM.cx, cam.cy - PANOTHERM.cy) <= INTR_PP_PX
    assert _dense_inside(radtan, PANOTHERM) <= INTR_DENSE_PX
    assert abs(radtan.rms_px - np.sqrt(2) * NOISE_PX) <= INTR_RMS_NOISE_REL * np.sqrt(2) * NOISE_PX
    assert len(radtan.views) == 20 and radtan.per_view_rms_px.shape == (20,)
    assert len(radtan.cam_from_board) == 20 and radtan.cam_from_board[0].shape == (4, 4)
    assert set(radtan.std) == {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}
    # these views (board at 0.2–0.45 m) never reach the corners, and the result says so
    # rather than passing silently: the only warning is the projection uncertainty, and the
    # true error there is indeed more than a pixel
    assert len(radtan.warnings) == 1 and "projection uncertainty" in radtan.warnings[0]
    assert not radtan.reliable
    corners = np.array([[0.0, 0.0], [319.0, 0.0], [0.0, 239.0], [319.0, 239.0]])
    rays, ok = radtan.camera.unproject(corners, return_valid=True)
    true_err = np.full(4, np.inf)  # a corner outside the estimated model is wrong too
    true_err[ok] = np.linalg.norm(PANOTHERM.project(rays[ok]) - corners[ok], axis=1)
    assert np.max(true_err) > 1.0
    assert radtan.view_sigma_px is not None
    np.testing.assert_allclose(radtan.view_sigma_px, NOISE_PX, rtol=0.35)


@pytest.mark.parametrize("model", ["radtan5", "fisheye"])
def test_uncertainties_agree_with_an_independent_computation(model: str) -> None:
    """Our Jacobian-based σ (weighted refinement) against an independent σ.

    radtan5: OpenCV's stdDeviationsIntrinsics (computed here from OpenCV's own solution);
    fisheye: the plain fisheye Jacobian without weights.
    """
    truth = PANOTHERM if model == "radtan5" else FISHEYE
    views = _views(truth, 20, seed=1)
    ours = calibrate_detections(views, model, weighted=True).std
    if model == "fisheye":
        other = calibrate_detections(views, model, weighted=False).std
    else:
        obj = [v.object_points.astype(np.float32) for v in views]
        img = [v.image_points.astype(np.float32) for v in views]
        k0 = np.array(PANOTHERM.K, dtype=np.float64)
        d0 = np.asarray(PANOTHERM.distortion.coefficients, dtype=np.float64)
        sd = cv2.calibrateCameraExtended(
            obj, img, PANOTHERM.resolution_wh, k0, d0, flags=cv2.CALIB_USE_INTRINSIC_GUESS
        )[5].ravel()
        other = dict(zip(("fx", "fy", "cx", "cy", "k1", "k2"), sd[:6], strict=True))
    for name in ("fx", "fy", "cx", "cy", "k1", "k2"):
        assert ours[name] > 0
        assert abs(ours[name] / other[name] - 1) <= INTR_STD_AGREEMENT_REL, name


def test_outlier_views_and_points_are_dropped() -> None:
    views = _views(PANOTHERM, 14, seed=2)
    rng = np.random.default_rng(9)
    bad_view = replace(views[3], image_points=views[3].image_points + rng.normal(0, 2.0, (44, 2)))
    moved = views[5].image_points.copy()
    moved[10] += [2.5, -2.0]
    bad_point = replace(views[5], image_points=moved)
    views[3], views[5] = bad_view, bad_point
    result = calibrate_detections(views, "radtan5")
    assert "view 3" not in [v.source for v in result.views]
    dropped = [r for r in result.rejected if r.source == "view 3"]
    assert len(dropped) == 1 and "outlier view" in dropped[0].reason
    k = [v.source for v in result.views].index("view 5")
    assert not result.point_masks[k][10] and result.point_masks[k].sum() == 43
    assert abs(result.camera.fx / PANOTHERM.fx - 1) <= INTR_FOCAL_REL


def test_too_few_views_raise_with_counts_and_hints() -> None:
    with pytest.raises(CalibrationError, match=r"only 3 usable board view\(s\) in 3 frame\(s\)"):
        calibrate_detections(_views(PANOTHERM, 3, seed=3), "radtan5")
    with pytest.raises(CalibrationError, match=r"check the board spec .* polarity .* heated"):
        calibrate_detections([], "radtan5")


def test_mixed_resolutions_are_skipped_and_reported() -> None:
    views = _views(PANOTHERM, 8, seed=4)
    odd = replace(views[0], resolution_wh=(640, 480), source="big.png")
    result = calibrate_detections([*views, odd], "radtan5")
    assert result.camera.resolution_wh == (320, 240) and len(result.views) == 8
    reasons = {r.source: r.reason for r in result.rejected}
    assert "resolution 640×480 differs" in reasons["big.png"]
    assert any("only 8 views used" in w for w in result.warnings)


def test_bad_model_and_boards() -> None:
    views = _views(PANOTHERM, 6, seed=5)
    with pytest.raises(InvalidInputError, match="unknown model 'pinhole'"):
        calibrate_detections(views, "pinhole")
    other = replace(views[0], board=BoardSpec.parse("acircles:4x11:30mm"))
    with pytest.raises(InvalidInputError, match="views of different boards"):
        calibrate_detections([*views, other], "radtan5")


def test_save_and_load_round_trip(radtan: IntrinsicsResult, tmp_path: Path) -> None:
    path = radtan.save(tmp_path / "cam.yaml", camera_id="cam0")
    loaded = load(path)
    assert loaded == radtan.camera
    text = path.read_text()
    assert "rms_px" in text and "views_used: 20" in text and "std_fx" in text
    # the covariance comes back too, as a prior calibrate_rig can refine the camera under
    camera, prior = load_intrinsics(path)
    assert camera == radtan.camera and prior is not None and prior.camera == radtan.camera
    assert radtan.covariance is not None
    np.testing.assert_allclose(
        prior.covariance, (radtan.covariance + radtan.covariance.T) / 2, rtol=1e-12
    )
    assert 'covariance_order: "fx,fy,cx,cy,k1,k2,p1,p2,k3"' in text


def test_load_intrinsics_rejects_a_covariance_that_does_not_fit(
    radtan: IntrinsicsResult, tmp_path: Path
) -> None:
    cam = radtan.camera
    assert load_intrinsics(save(cam, tmp_path / "plain.yaml"))[1] is None  # no covariance
    wrong = save(cam, tmp_path / "wrong.yaml", matrices={"intrinsics_covariance": np.eye(4)})
    with pytest.raises(InvalidInputError, match="9 parameters"):
        load_intrinsics(wrong)
    indefinite = -np.eye(9)
    bad = save(cam, tmp_path / "bad.yaml", matrices={"intrinsics_covariance": indefinite})
    with pytest.raises(InvalidInputError, match="positive definite"):
        load_intrinsics(bad)


def test_calibrate_intrinsics_from_images_skips_bad_frames() -> None:
    """Drawn views plus a constant frame and a NUC frame: the bad ones are reported."""
    rng = np.random.default_rng(6)
    board = BoardSpec.parse("acircles:4x11:20mm")
    images: list[np.ndarray | ThermalFrame] = []
    for _ in range(7):
        pose = random_pose(PANOTHERM, board, rng, distance_m=(0.2, 0.35), max_tilt_deg=35)
        images.append(render_board(PANOTHERM, board, pose, rng)[0])
    images.append(np.full((240, 320), 6000, np.uint16))
    images.append(ThermalFrame(images[0], None, "cam0", 99, 9.9, nuc=True))
    names = [f"f{k}.png" for k in range(len(images))]
    progress = []
    result = calibrate_intrinsics(images, str(board), "radtan5", names=names, min_views=5,
                                  progress=lambda d, t: progress.append(d))  # fmt: skip
    reasons = {r.source: r.reason for r in result.rejected}
    assert "constant frame" in reasons["f7.png"] and "NUC" in reasons["f8.png"]
    assert len(result.views) + len(result.rejected) == 9 and progress[-1] == 9
    assert abs(result.camera.fx / PANOTHERM.fx - 1) < 0.02  # 7 views: a sanity bound only
    with pytest.raises(CalibrationError, match=r"only \d usable board view\(s\) in 9 frame\(s\)"):
        calibrate_intrinsics(images, board, "radtan5", min_views=8)
    with pytest.raises(CalibrationError, match=r"no usable board view|only 0 usable"):
        calibrate_intrinsics(images[7:], board, "radtan5")


def test_reprojection_difference() -> None:
    same = reprojection_difference_px(PANOTHERM, PANOTHERM)
    assert np.nanmax(same) < 1e-9
    k = PANOTHERM.K.copy()
    k[0, 2] += 1.0
    shifted = PinholeCamera(k, PANOTHERM.resolution_wh, PANOTHERM.distortion)
    np.testing.assert_allclose(reprojection_difference_px(shifted, PANOTHERM), 1.0, atol=1e-6)
    with pytest.raises(InvalidInputError, match="different resolution"):
        reprojection_difference_px(PinholeCamera(k, (640, 480)), PANOTHERM)


def test_board_poses_do_not_stay_in_the_planar_ambiguity() -> None:
    """The simulator's calibration session (seed 1, cam0): no pose may stay flipped.

    OpenCV's homography start puts one tilted view on the wrong side of the planar pose
    ambiguity (≈ 60° off), which alone pulls the focal length 0.4 % off.
    """
    from thermokit.sim import calibration_scenario

    scenario = calibration_scenario(1, "acircles:4x11:30mm", views=25, placement="centres")
    table = scenario.tables["board_poses"]
    board = BoardSpec.parse("acircles:4x11:30mm")
    camera = scenario.rig["cam0"]
    rng = np.random.default_rng(7)
    views, truth_poses = [], []
    for k, cams in enumerate(table["cameras"]):
        if cams != "cam0":
            continue
        world_from_board = np.eye(4)
        for i in range(3):
            for j in range(4):
                world_from_board[i, j] = table[f"m{i}{j}"][k]
        cam_from_board = scenario.rig.cam_from_rig("cam0") @ world_from_board
        uv = camera.project(apply_transform(cam_from_board, board.object_points()))
        uv = uv + rng.normal(0, 0.05, uv.shape)
        views.append(BoardDetection(board, uv, camera.resolution_wh, "exact", "exact",
                                    validate_detection(board, uv), f"view {k}"))  # fmt: skip
        truth_poses.append(cam_from_board)
    result = calibrate_detections(views, "radtan5", reject_outliers=False)
    for est, true in zip(result.cam_from_board, truth_poses, strict=True):
        cos = (np.trace(est[:3, :3].T @ true[:3, :3]) - 1) / 2
        assert np.rad2deg(np.arccos(np.clip(cos, -1, 1))) < 10.0  # small, far boards: ~2°
    assert abs(result.camera.fx / camera.fx - 1) <= 4 * result.std["fx"] / camera.fx


def test_projection_uncertainty_predicts_the_scatter_of_repeated_calibrations() -> None:
    """Same 12 board poses, 16 noise draws: the model's error matches the predicted uncertainty.

    The RMS over draws of |estimated − true| model at each grid pixel matches the predicted 1-σ
    uncertainty of each single calibration.
    """
    rng = np.random.default_rng(11)
    poses = [random_pose(PANOTHERM, BOARD, rng, distance_m=(0.2, 0.45), max_tilt_deg=40)
             for _ in range(12)]  # fmt: skip
    w, h = PANOTHERM.resolution_wh
    uu, vv = np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 7))
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    errors, predicted = [], []
    for _ in range(16):
        views = []
        for k, pose in enumerate(poses):
            pts = PANOTHERM.project(apply_transform(pose, BOARD.object_points()))
            pts = pts + rng.normal(0, 0.05, pts.shape)
            views.append(BoardDetection(BOARD, pts, (w, h), "exact", "exact",
                                        validate_detection(BOARD, pts), f"view {k}"))  # fmt: skip
        result = calibrate_detections(views, "radtan5", reject_outliers=False)
        rays, ok = result.camera.unproject(uv, return_valid=True)  # a corner may fold
        err = np.full(len(uv), np.nan)
        err[ok] = np.linalg.norm(PANOTHERM.project(rays[ok]) - uv[ok], axis=1)
        sigma = projection_uncertainty_px(result, uv)
        assert np.array_equal(np.isfinite(sigma), ok) and np.all(sigma[ok] > 0)
        errors.append(err)
        predicted.append(sigma)
    empirical = np.sqrt(np.nanmean(np.square(errors), axis=0))
    ratio = empirical / np.nanmean(predicted, axis=0)
    assert 0.7 <= np.median(ratio) <= 1.4  # 16 draws: the RMS itself scatters by ~15 %


def test_projection_uncertainty_needs_a_covariance(radtan: IntrinsicsResult) -> None:
    u, v, sigma = uncertainty_grid(radtan, 40.0)
    assert sigma.shape == (len(v), len(u)) and u[-1] == 319 and v[-1] == 239
    assert sigma[len(v) // 2, len(u) // 2] < sigma[0, 0]  # the corners are the least certain
    assert projection_uncertainty_px(radtan, np.zeros((0, 2))).shape == (0,)
    with pytest.raises(InvalidInputError, match="no parameter covariance"):
        projection_uncertainty_px(replace(radtan, covariance=None), np.zeros((1, 2)))
    with pytest.raises(InvalidInputError, match="uv"):
        projection_uncertainty_px(radtan, np.zeros((3, 3)))


def test_intrinsics_information_per_view() -> None:
    """The information of a calibration's intrinsics, from all views or with some left out.

    All views: the inverse of the calibration's covariance. Some views left out: the
    information of a calibration on the others alone (to the linearisation, a few %).
    """
    views = _views(PANOTHERM, 20, seed=8)
    full = calibrate_detections(views, "radtan5")
    assert full.covariance is not None and len(full.views) == 20
    info = intrinsics_information(full)
    inverse = np.linalg.inv(full.covariance)
    assert np.abs(info - inverse).max() <= 1e-8 * np.abs(inverse).max()
    rest = calibrate_detections(views[8:], "radtan5")
    assert rest.covariance is not None
    sigma_left_out = np.sqrt(np.diag(np.linalg.inv(intrinsics_information(full, range(8)))))
    sigma_rest = np.sqrt(np.diag(rest.covariance))
    np.testing.assert_allclose(sigma_left_out, sigma_rest, rtol=0.1)
    assert np.all(sigma_left_out > 1.1 * np.sqrt(np.diag(full.covariance)))
    plain = calibrate_detections(views, "radtan5", weighted=False)
    with pytest.raises(InvalidInputError, match="no per-view noise levels"):
        intrinsics_information(plain)


def test_weighted_refinement_reaches_the_minimum() -> None:
    """An independent solver finds nothing better: every parameter moves < 0.001 σ.

    The solver is MINPACK's Levenberg–Marquardt on the same weighted residuals, started at our
    solution. (The earlier LSMR-based refinement stopped 0.002–0.006 σ short here, 0.6 σ on a
    real-size checkerboard calibration.)
    """
    from scipy.optimize import least_squares

    res = calibrate_detections(_views(PANOTHERM, 20, seed=3), "radtan5")
    assert res.view_sigma_px is not None
    obj = res.board.object_points()
    n_int = 4 + len(res.camera.distortion.coefficients)
    k = res.camera.K
    x0 = np.concatenate(
        [np.r_[k[0, 0], k[1, 1], k[0, 2], k[1, 2], res.camera.distortion.coefficients]]
        + [np.r_[cv2.Rodrigues(p[:3, :3])[0].ravel(), p[:3, 3]] for p in res.cam_from_board]
    )

    def residuals(x: np.ndarray) -> np.ndarray:
        kk = np.array([[x[0], 0.0, x[2]], [0.0, x[1], x[3]], [0.0, 0.0, 1.0]])
        out = []
        for v, view in enumerate(res.views):
            m = res.point_masks[v]
            pose = x[n_int + 6 * v : n_int + 6 * v + 6]
            uv, _ = cv2.projectPoints(obj[m], pose[:3], pose[3:], kk, x[4:n_int])
            out.append((uv.reshape(-1, 2) - view.image_points[m]).ravel() / res.view_sigma_px[v])
        return np.concatenate(out)

    fit = least_squares(residuals, x0, method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    sigma = np.array(list(res.std.values()))
    assert np.max(np.abs(fit.x[:n_int] - x0[:n_int]) / sigma) < 1e-3


@pytest.mark.parametrize(
    ("truth", "model", "fix"),
    [(PANOTHERM, "radtan5", ("k3",)), (PANOTHERM, "rational8", ("k4", "k5", "k6")),
     (FISHEYE, "fisheye", ("k4",))],
)  # fmt: skip
def test_fixed_terms_stay_at_zero(
    truth: PinholeCamera, model: str, fix: tuple[str, ...], tmp_path: Path
) -> None:
    result = calibrate_detections(_views(truth, 12, seed=21), model, fix=fix)
    names = {"radtan5": "k1 k2 p1 p2 k3", "rational8": "k1 k2 p1 p2 k3 k4 k5 k6",
             "fisheye": "k1 k2 k3 k4"}[model].split()  # fmt: skip
    coeffs = dict(zip(names, result.camera.distortion.coefficients, strict=True))
    for term in fix:
        assert coeffs[term] == 0.0 and result.std[term] == 0.0
    assert all(coeffs[t] != 0.0 for t in names if t not in fix)
    assert abs(result.camera.fx / truth.fx - 1) <= 0.02
    # the file keeps the covariance with the fixed terms' zero rows, and reads back
    result.save(tmp_path / "cam.yaml")
    _, prior = load_intrinsics(tmp_path / "cam.yaml")
    assert prior is not None and prior.covariance.shape == (4 + len(names),) * 2


def test_fix_names_the_terms_of_the_model() -> None:
    views = _views(PANOTHERM, 6, seed=5)
    with pytest.raises(InvalidInputError, match=r"k5: the distortion terms of the radtan5 model "
                                                r"are k1, k2, p1, p2, k3"):  # fmt: skip
        calibrate_detections(views, "radtan5", fix=("k5",))
    with pytest.raises(InvalidInputError, match="fisheye model are k1, k2, k3, k4"):
        calibrate_detections(views, "fisheye", fix=("p1", "p2"))
    with pytest.raises(InvalidInputError, match="p1 and p2 are fixed together"):
        calibrate_detections(views, "radtan5", fix=("p1",))


@pytest.mark.parametrize(
    ("model", "fix", "advice"),
    [("rational8", (), "use --model radtan5"), ("radtan5", (), "with --fix k3"),
     ("radtan5", ("k3",), "--fix p1 --fix p2"), ("fisheye", (), "with --fix k4")],
)  # fmt: skip
def test_ill_determined_distortion_advice_fits_the_model(
    model: str, fix: tuple[str, ...], advice: str
) -> None:
    from thermokit.calib._intrinsics import _warnings

    std = {"fx": 0.1, "fy": 0.1, "cx": 0.1, "cy": 0.1, "k1": 0.01, "k2": 5.4}
    out = _warnings(30, 1.0, std, PANOTHERM, 0.1, model, fix)
    (line,) = [w for w in out if "ill-determined" in w]
    assert f"the {model} model" in line and advice in line
    assert "use radtan5" not in line or model == "rational8"
