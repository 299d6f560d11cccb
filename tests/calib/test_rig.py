"""calibrate_rig: recover a known 4-camera rig from projected overlap views (+ noise)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.calib._drawn import random_pose
from tests.tolerances import (
    RIG_LOOP_CLOSURE_DEG,
    RIG_RMS_NOISE_REL,
    RIG_ROTATION_DEG,
    RIG_TRANSLATION_M,
    TRANSFORM_ATOL,
)
from thermokit import CalibrationError, InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.calib import (
    BoardDetection,
    RigResult,
    board_symmetries,
    calibrate_detections,
    calibrate_rig,
    pnp_cam_from_board,
    reprojection_difference_px,
    validate_detection,
)
from thermokit.calib._report import write_report
from thermokit.camera import PinholeCamera, Rig, load
from thermokit.geometry import (
    apply_transform,
    invert_transform,
    rotation_angle_rad,
    transform_from,
)
from thermokit.sim import panotherm_rig

BOARD = BoardSpec.parse("acircles:4x11:30mm")
NOISE_PX = 0.1


@dataclass(frozen=True)
class _View:
    image_points: np.ndarray
    source: str

    def __len__(self) -> int:
        return len(self.image_points)


def _pair_pose(
    rig: Rig, a: str, b: str, rng: np.random.Generator, board: BoardSpec = BOARD
) -> np.ndarray:
    """rig_from_board with the whole pattern inside both cameras."""
    axes = rig.rig_from_cam[a][:3, 2] + rig.rig_from_cam[b][:3, 2]
    for _ in range(5000):
        d = Rotation.from_euler("zy", rng.uniform([-4, -15], [4, 10]), degrees=True).apply(
            axes / np.linalg.norm(axes)
        )
        z = d
        x = np.cross([0, 0, -1.0], z)
        x /= np.linalg.norm(x)
        rot = np.stack([x, np.cross(z, x), z], 1)
        rot = rot @ Rotation.from_euler("xyz", rng.uniform(-30, 30, 3), degrees=True).as_matrix()
        centre = rng.uniform(1.0, 1.6) * d
        pose = transform_from(rot, centre - rot @ board.center_m)
        ok = True
        for c in (a, b):
            pts = apply_transform(rig.cam_from_rig(c) @ pose, board.object_points())
            uv, valid = rig[c].project(pts, return_valid=True)
            ok &= bool(valid.all() and rig[c].in_image(uv, 3.0).all())
        if ok:
            return pose
    raise AssertionError("no board pose fits both cameras")


def _instants(
    rig: Rig,
    rng: np.random.Generator,
    per_pair: int,
    noise_px: float = NOISE_PX,
    board: BoardSpec = BOARD,
) -> list[dict[str, _View]]:
    names = rig.names
    out = []
    for k, a in enumerate(names):
        b = names[(k + 1) % len(names)]
        for i in range(per_pair):
            pose = _pair_pose(rig, a, b, rng, board)
            views = {}
            for c in (a, b):
                uv = rig[c].project(apply_transform(rig.cam_from_rig(c) @ pose,
                                                    board.object_points()))  # fmt: skip
                views[c] = _View(uv + rng.normal(0, noise_px, uv.shape), f"{c}/{a}+{b}/{i}")
            out.append(views)
    return out


def _detection(camera: PinholeCamera, uv: np.ndarray, source: str) -> BoardDetection:
    """Exact-point view of BOARD as a validated detection."""
    return BoardDetection(BOARD, uv, camera.resolution_wh, "exact", "exact",
                          validate_detection(BOARD, uv), source)  # fmt: skip


def _single_views(
    camera: PinholeCamera, rng: np.random.Generator, n: int, prefix: str
) -> list[BoardDetection]:
    """``n`` single-camera views of BOARD at 0.6–1.6 m, sources ``prefix0``, ``prefix1``, ….

    Exact projections + NOISE_PX noise.
    """
    out = []
    for k in range(n):
        pose = random_pose(camera, BOARD, rng, distance_m=(0.6, 1.6))
        uv = camera.project(apply_transform(pose, BOARD.object_points()))
        out.append(_detection(camera, uv + rng.normal(0, NOISE_PX, uv.shape), f"{prefix}{k}"))
    return out


@pytest.fixture(scope="module")
def truth_and_result() -> tuple[Rig, RigResult]:
    rng = np.random.default_rng(7)
    rig = panotherm_rig(rng)
    instants = _instants(rig, rng, per_pair=16)
    return rig, calibrate_rig(instants, BOARD, dict(rig.cameras), "cam0")


def test_recovers_known_rig(truth_and_result: tuple[Rig, RigResult]) -> None:
    truth, result = truth_and_result
    assert result.instants == 64
    for c in truth.names:
        est = result.rig.cam_from_cam("cam0", c)
        true = truth.cam_from_cam("cam0", c)
        err_deg = np.rad2deg(rotation_angle_rad(invert_transform(true) @ est))
        assert err_deg <= RIG_ROTATION_DEG, (c, err_deg)
        assert np.linalg.norm(est[:3, 3] - true[:3, 3]) <= RIG_TRANSLATION_M, c
    # rig frame = reference camera frame
    np.testing.assert_allclose(result.rig.rig_from_cam["cam0"], np.eye(4), atol=TRANSFORM_ATOL)
    noise_rms = np.sqrt(2) * NOISE_PX
    assert abs(result.rms_px - noise_rms) <= RIG_RMS_NOISE_REL * noise_rms
    assert set(result.per_camera_rms_px) == set(truth.names)
    assert result.loop_closure_after_rad is not None
    assert np.rad2deg(result.loop_closure_after_rad) <= RIG_LOOP_CLOSURE_DEG
    assert result.loop_closure_before_rad is not None and result.loop_closure_before_rad > 0
    assert result.pair_views == dict.fromkeys(
        ["cam0+cam1", "cam1+cam2", "cam2+cam3", "cam0+cam3"], 16
    )
    assert result.warnings == []


def test_joint_step_improves_on_chaining(truth_and_result: tuple[Rig, RigResult]) -> None:
    """The chained pairwise estimate (before the joint step) is worse for the far camera."""
    truth, result = truth_and_result
    chained = result.pairwise_from_pnp["cam0+cam1"] @ result.pairwise_from_pnp["cam1+cam2"]
    true = truth.cam_from_cam("cam0", "cam2")
    est = result.rig.cam_from_cam("cam0", "cam2")
    err_chain = rotation_angle_rad(invert_transform(true) @ chained)
    err_joint = rotation_angle_rad(invert_transform(true) @ est)
    assert err_joint < err_chain


def test_rig_from_reference_and_save(tmp_path, truth_and_result: tuple[Rig, RigResult]) -> None:
    truth, result = truth_and_result
    path = result.save(tmp_path / "rig.yaml")
    loaded = load(path)
    assert isinstance(loaded, Rig) and loaded.names == truth.names
    for c in truth.names:
        np.testing.assert_allclose(loaded.rig_from_cam[c], result.rig.rig_from_cam[c], atol=1e-9)
    assert "loop_closure_after_deg" in path.read_text()
    report = write_report(result, tmp_path / "report")
    assert "Rig calibration" in report.read_text()
    assert (tmp_path / "report" / "rig_top_down.png").stat().st_size > 1000


def test_rig_from_reference_is_applied() -> None:
    rng = np.random.default_rng(3)
    rig = panotherm_rig(rng)
    instants = _instants(rig, rng, per_pair=2, noise_px=0.0)
    base = rig.rig_from_cam["cam0"]
    result = calibrate_rig(
        instants, BOARD, dict(rig.cameras), rig_from_reference=base, circle_bias=False
    )  # exact centres, not centroids
    for c in rig.names:  # noise-free views: the true rig in its own frame
        np.testing.assert_allclose(result.rig.rig_from_cam[c], rig.rig_from_cam[c], atol=1e-6)
    # headings for tables and plots: the vehicle frame's own (z up) …
    assert result.plan_axes() == (0, 1)
    headings = result.heading_deg()
    for c, yaw in rig.yaw_deg().items():
        assert abs((headings[c] - yaw + 180) % 360 - 180) < 1e-3
    # … and in the reference camera's frame, about its vertical: the ring's 90° steps (to
    # the mounting errors and cam0's downward tilt, a few degrees)
    own = calibrate_rig(instants, BOARD, dict(rig.cameras))
    assert own.plan_axes() == (0, 2)
    steps = sorted(abs(h) for h in own.heading_deg().values())
    np.testing.assert_allclose(steps, [0, 90, 90, 180], atol=3.0)


def test_pnp_exact() -> None:
    rig = panotherm_rig()
    cam = rig["cam0"]
    rng = np.random.default_rng(1)
    pose = invert_transform(rig.rig_from_cam["cam0"]) @ _pair_pose(rig, "cam0", "cam1", rng)
    uv = cam.project(apply_transform(pose, BOARD.object_points()))
    est = pnp_cam_from_board(cam, BOARD, uv)
    assert est is not None
    np.testing.assert_allclose(est, pose, atol=1e-7)


def test_disconnected_camera_raises() -> None:
    rng = np.random.default_rng(5)
    rig = panotherm_rig(rng)
    instants = [v for v in _instants(rig, rng, per_pair=1) if "cam2" not in v]
    with pytest.raises(CalibrationError, match=r"\['cam2'\] share no board views"):
        calibrate_rig(instants, BOARD, dict(rig.cameras))


def test_bad_inputs_raise() -> None:
    rig = panotherm_rig()
    with pytest.raises(InvalidInputError, match="reference camera 'front'"):
        calibrate_rig([], BOARD, dict(rig.cameras), reference="front")
    view = _View(np.zeros((BOARD.n_points, 2)), "x")
    with pytest.raises(InvalidInputError, match=r"views of cameras \['cam9'\]"):
        calibrate_rig([{"cam0": view, "cam9": view}], BOARD, dict(rig.cameras))


def test_open_ring_warns_and_wrong_point_count_is_rejected() -> None:
    rng = np.random.default_rng(11)
    rig = panotherm_rig(rng)
    instants = [v for v in _instants(rig, rng, per_pair=3) if set(v) != {"cam0", "cam3"}]
    instants.append({"cam0": _View(np.zeros((5, 2)), "short"), "cam1": instants[0]["cam1"]})
    result = calibrate_rig(instants, BOARD, dict(rig.cameras))
    assert result.loop_closure_before_rad is None and result.loop_closure_after_rad is None
    assert any("ring is not closed" in w for w in result.warnings)
    assert [r.source for r in result.rejected] == ["short"]


def test_distortion_field_of_report() -> None:
    from thermokit.calib._report import distortion_field_px
    from thermokit.camera import PinholeCamera, RadTanDistortion

    k = np.array([[200.0, 0, 159.5], [0, 200.0, 119.5], [0, 0, 1]])
    uv, delta = distortion_field_px(PinholeCamera(k, (320, 240)))
    assert uv.shape == delta.shape
    np.testing.assert_allclose(delta, 0.0, atol=1e-9)
    barrel = PinholeCamera(k, (320, 240), RadTanDistortion([-0.3, 0.05, 0, 0, 0]))
    uv, delta = distortion_field_px(barrel)
    radial = uv - [159.5, 119.5]
    far = np.linalg.norm(radial, axis=1) > 50
    # barrel: a distorted pixel lies nearer the centre than its undistorted position
    assert np.all(np.sum(delta[far] * radial[far], axis=1) < 0)


def test_intrinsics_refined_with_the_rig_under_their_own_prior() -> None:
    """Rough intrinsics refined with the rig under their own covariance end up closer to the truth.

    Intrinsics from 15 single-camera views each (0.1 px noise) are off (σ(fx) ≈ 0.5 %, edges
    poorly constrained); fixed, their error goes into the extrinsics (and some edge views fail
    PnP). Refined with the rig under a prior from their own covariance, the overlap views pull
    them back: extrinsics and lens models come out closer to the truth.
    """
    rng = np.random.default_rng(21)
    truth = panotherm_rig(rng)
    results = {
        c: calibrate_detections(_single_views(truth[c], rng, 15, f"{c}/"), "radtan5")
        for c in truth.names
    }
    instants = _instants(truth, rng, per_pair=6)
    cams = {c: r.camera for c, r in results.items()}
    fixed = calibrate_rig(instants, BOARD, cams, "cam0")
    joint = calibrate_rig(instants, BOARD, cams, "cam0", intrinsics=results)

    def worst_mm(result: RigResult) -> float:
        return max(1000 * np.linalg.norm(result.rig.cam_from_cam("cam0", c)[:3, 3]
                                         - truth.cam_from_cam("cam0", c)[:3, 3])
                   for c in truth.names)  # fmt: skip

    def model_diff_px(result: RigResult) -> float:  # median over the image, all cameras
        return float(np.median([np.nanmedian(reprojection_difference_px(result.rig[c], truth[c]))
                                for c in truth.names]))  # fmt: skip

    assert worst_mm(joint) < 0.5 * worst_mm(fixed)
    assert joint.rms_px < fixed.rms_px
    assert model_diff_px(joint) < model_diff_px(fixed)
    assert all(fixed.rig[c] is cams[c] for c in truth.names)  # fixed: intrinsics untouched
    assert fixed.intrinsics == {} and set(joint.intrinsics) == set(truth.names)
    assert all(joint.intrinsics[c] is results[c] for c in truth.names)
    with pytest.raises(InvalidInputError, match="not the calibration of"):
        calibrate_rig(instants, BOARD, {**cams, "cam1": truth["cam1"]}, intrinsics=results)


@pytest.mark.parametrize("per_pair", [6, 1])
def test_cameras_of_an_instant_agree_on_a_symmetric_board(per_pair: int) -> None:
    """A symmetric circle grid labelled the other way round in some instants: the rig is right.

    The grid maps onto itself under a half turn; when a camera labels it the other way round in
    some instants (a board rolled ≈ 90° in the image), the rig must still come out right — by
    consensus over instants, or for a single shared view by the closer camera pair.
    """
    board = BoardSpec.parse("circles:5x6:50mm")
    rng = np.random.default_rng(5)
    truth = panotherm_rig(rng)
    instants = _instants(truth, rng, per_pair=per_pair, board=board)
    obj = board.object_points()[:, :2]
    half_turn = next(
        p
        for p in board_symmetries(board)[1:]  # the proper rotation
        if np.linalg.det((obj - obj.mean(0)).T @ (obj[p] - obj.mean(0))) > 0
    )
    for k, inst in enumerate(instants):
        if k % 2 == 0:  # every other instant: the second camera uses the other labelling
            cid = sorted(inst)[1]
            relabelled = np.empty_like(inst[cid].image_points)
            relabelled[half_turn] = inst[cid].image_points
            inst[cid] = _View(relabelled, inst[cid].source)
    result = calibrate_rig(instants, board, dict(truth.cameras), "cam0")
    for c in truth.names:
        est, true = result.rig.cam_from_cam("cam0", c), truth.cam_from_cam("cam0", c)
        assert np.rad2deg(rotation_angle_rad(invert_transform(true) @ est)) <= 1.0, c
        assert np.linalg.norm(est[:3, 3] - true[:3, 3]) <= 0.01, c


def test_the_prior_leaves_out_the_views_the_rig_uses_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """An intrinsics prior holds only the information of the views that are not in the rig.

    When a camera's intrinsics were calibrated on views that are also overlap views of the rig,
    the prior holds only the information of its other views (no view counts twice); intrinsics
    calibrated on other views keep their covariance as the prior.
    """
    from thermokit.calib import _rig
    from thermokit.calib._uncertainty import intrinsics_information

    rng = np.random.default_rng(4)
    truth = panotherm_rig(rng)
    instants = _instants(truth, rng, per_pair=4)
    shared = [{c: _detection(truth[c], v.image_points, v.source) for c, v in inst.items()}
              for inst in instants]  # fmt: skip
    results = {}
    for c in truth.names:
        own = _single_views(truth[c], rng, 12, f"{c}/own/")
        overlap = [inst[c] for inst in shared if c in inst]
        results[c] = calibrate_detections(own + overlap, "radtan5")
    cams = {c: r.camera for c, r in results.items()}
    made: list[dict] = []
    real = _rig._priors

    class _Made(Exception):
        pass

    def spy(intrinsics, cameras, in_rig):
        made.append(real(intrinsics, cameras, in_rig))
        raise _Made  # the priors are what this test checks: skip the joint optimisation

    monkeypatch.setattr(_rig, "_priors", spy)
    with pytest.raises(_Made):
        calibrate_rig(shared, BOARD, cams, "cam0", intrinsics=results)
    with pytest.raises(_Made):
        calibrate_rig(instants, BOARD, cams, "cam0", intrinsics=results)  # other view objects
    with_shared, other_objects = made
    for c, (_, w, _) in with_shared.items():
        res = results[c]
        idx = [k for k, v in enumerate(res.views) if "/own/" not in v.source]
        assert len(idx) == 8
        expected = intrinsics_information(res, exclude=idx)
        np.testing.assert_allclose(w.T @ w, expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())
        full = np.linalg.inv(res.covariance)
        assert np.trace(full) > 1.2 * np.trace(expected)  # the overlap views were in Σ⁻¹
        # the same points and labels in other objects are the same views
        np.testing.assert_allclose(other_objects[c][1], w, rtol=1e-12, atol=0)
    # intrinsics from views the rig does not use: the calibration's own covariance
    untouched = real(results, cams, {})
    for c, (_, w, _) in untouched.items():
        inverse = np.linalg.inv(results[c].covariance)
        np.testing.assert_allclose(w.T @ w, inverse, rtol=1e-6, atol=1e-9 * np.abs(inverse).max())


@pytest.mark.parametrize(("pitch_mm", "small"), [(12, True), (45, False)])
def test_few_shared_views_warning_names_a_small_board(pitch_mm: int, small: bool) -> None:
    board = BoardSpec.parse(f"acircles:4x11:{pitch_mm}mm")
    rng = np.random.default_rng(5)
    rig = panotherm_rig(rng)
    instants = _instants(rig, rng, per_pair=2, noise_px=0.02, board=board)
    spacing = np.median([np.sort(np.linalg.norm(v.image_points[:, None] - v.image_points[None],
                                                axis=2), 1)[:, 1].min()
                         for inst in instants for v in inst.values()])  # fmt: skip
    assert (spacing < 3.0) == small  # the two boards straddle the detectors' limit
    result = calibrate_rig(instants, board, dict(rig.cameras))
    few = [w for w in result.warnings if "shared board view" in w]
    assert len(few) == 4 and all("only 2 shared" in w for w in few)
    assert all(("px apart" in w) == small for w in few), few
