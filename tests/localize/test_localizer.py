"""Localizer: boxes in the panorama → metres on the ground (vehicle frame)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests import tolerances as tol
from tests.pano.conftest import rig, stitcher  # noqa: F401  (shared session fixtures)
from thermokit import InvalidInputError
from thermokit.camera import CylindricalCamera
from thermokit.detect import Detections
from thermokit.geometry import invert_transform, transform_from
from thermokit.localize import (
    STATUS_NO_GROUND,
    STATUS_OK,
    STATUS_OUTSIDE,
    STATUS_TOO_FAR,
    STATUS_UNCERTAIN,
    Localizer,
)

VEHICLE_FROM_RIG = transform_from(
    Rotation.from_euler("xyz", [0.8, -0.6, 1.5], degrees=True), (0.12, -0.04, 1.85)
)
RADIUS_M = 0.15


def _person_box(
    stitcher,  # noqa: F811  (a Stitcher, not the fixture)
    centre_xy: np.ndarray, height_m: float, radius_m: float = RADIUS_M,
    centre_on: str = "foot",
):  # fmt: skip
    """Exact box (x1, y1, x2, y2) of a person standing at ``centre_xy`` (vehicle frame).

    Bottom = the nearest foot point, top = the head top, both through the stitch geometry; the
    box is centred on the foot's (or the head's) column.
    """
    rig_from_vehicle = invert_transform(VEHICLE_FROM_RIG)
    centre_v = np.array([centre_xy[0], centre_xy[1], 0.0])
    uv_c, ok = stitcher.project(
        (rig_from_vehicle[:3, :3] @ centre_v + rig_from_vehicle[:3, 3])[None]
    )
    assert ok.all()
    origin_v = VEHICLE_FROM_RIG @ np.r_[stitcher.rays(uv_c)[0][0], 1.0]
    towards = centre_v[:2] - origin_v[:2]
    foot_v = centre_v - radius_m * np.r_[towards / np.linalg.norm(towards), 0.0]
    head_v = centre_v + np.array([0.0, 0.0, height_m])
    pts = np.stack([foot_v, head_v]) @ rig_from_vehicle[:3, :3].T + rig_from_vehicle[:3, 3]
    uv, ok = stitcher.project(pts)
    assert ok.all()
    (u_f, v_f), (u_t, v_t) = uv
    x1 = (u_f if centre_on == "foot" else u_t) - 6.0
    if x1 < -0.5:  # Detections: x1 in [−0.5, W − 0.5), x2 may pass the right edge
        x1 += stitcher.camera.width
    return np.array([x1, v_t, x1 + 12.0, v_f])


def _ring(distances, azimuths_deg) -> np.ndarray:
    return np.array(
        [
            [d * np.cos(np.deg2rad(a)), d * np.sin(np.deg2rad(a))]
            for d in distances
            for a in azimuths_deg
        ]
    )


@pytest.fixture(scope="module")
def localizer(stitcher):  # noqa: F811
    return Localizer(
        stitcher.camera, VEHICLE_FROM_RIG, ray_model=stitcher, valid_mask=stitcher.valid_mask,
        body_radius_m=RADIUS_M,
    )  # fmt: skip


def test_positions_and_heights_from_exact_boxes(stitcher, localizer) -> None:  # noqa: F811
    truth = _ring([2.8, 4.0, 7.0, 10.0, 15.0], range(-180, 180, 20))
    heights = np.linspace(1.5, 1.8, len(truth))
    boxes = np.stack([_person_box(stitcher, c, h) for c, h in zip(truth, heights, strict=True)])
    det = localizer.update(Detections(boxes))
    d = det.data
    assert d["valid"].all() and not d["fallback_height"].any()
    assert np.all(d["localization_status"] == STATUS_OK)
    dist = np.hypot(*truth.T)
    err = np.linalg.norm(d["ground_xy_m"] - truth, axis=1)
    assert np.max(err / dist) < tol.LOCALIZE_GEOMETRY_REL
    np.testing.assert_allclose(d["distance_m"], dist, rtol=tol.LOCALIZE_GEOMETRY_REL)
    np.testing.assert_allclose(np.cos(d["heading_rad"]), truth[:, 0] / dist, atol=1e-3)
    np.testing.assert_allclose(np.sin(d["heading_rad"]), truth[:, 1] / dist, atol=1e-3)
    np.testing.assert_allclose(d["height_m"], heights, rtol=0.01)
    # the uncertainty grows with distance (≈ d² for a ground-plane ray)
    sigma = d["position_sigma_m"]
    near, far = dist < 3, dist > 14
    assert sigma[far].min() > 5 * sigma[near].max()


def test_box_across_the_wrap_seam(stitcher, localizer) -> None:  # noqa: F811
    truth = np.array([[-6.0, 0.0]])  # right behind the car: the seam (column 0)
    box = _person_box(stitcher, truth[0], 1.7)
    w = stitcher.camera.width
    centre = (box[0] + box[2]) / 2
    wrapped = box.copy()
    wrapped[0] = np.mod(centre - 10.0, w) if np.mod(centre - 10, w) > w / 2 else w - 3.0
    wrapped[2] = wrapped[0] + 2 * (np.mod(centre - wrapped[0], w))
    assert wrapped[2] > w - 0.5  # the box continues at column 0
    out = localizer.localize(wrapped[None])
    assert out["valid"][0]
    assert np.linalg.norm(out["ground_xy_m"][0] - truth[0]) < 6 * tol.LOCALIZE_GEOMETRY_REL


def test_central_model_without_a_stitcher() -> None:
    cam = CylindricalCamera((720, 240), cy=60.0)
    loc = Localizer(cam, VEHICLE_FROM_RIG, body_radius_m=0.0)
    rig_from_vehicle = invert_transform(VEHICLE_FROM_RIG)
    truth = _ring([3.0, 9.0], range(-170, 180, 45))
    feet = np.c_[truth, np.zeros(len(truth))] @ rig_from_vehicle[:3, :3].T + rig_from_vehicle[:3, 3]
    uv = cam.project(feet)
    boxes = np.c_[uv[:, 0] - 4, uv[:, 1] - 40, uv[:, 0] + 4, uv[:, 1]]
    out = loc.localize(boxes)
    assert out["valid"].all()
    np.testing.assert_allclose(out["ground_xy_m"], truth, atol=1e-9 * 1e3)


def test_hidden_feet_fall_back_to_the_assumed_height(stitcher) -> None:  # noqa: F811
    # a "roof" hides everything below row 110
    mask = stitcher.valid_mask.copy()
    mask[110:] = False
    loc = Localizer(stitcher.camera, VEHICLE_FROM_RIG, ray_model=stitcher, valid_mask=mask,
                    person_height_sigma_m=0.0, body_radius_m=RADIUS_M)  # fmt: skip
    truth = _ring([3.0, 4.0], [30.0, 100.0, -120.0])
    boxes = np.stack([_person_box(stitcher, c, 1.7, centre_on="head") for c in truth])
    assert np.all(boxes[:, 3] > 110)
    boxes[:, 3] = 109.5  # what a detector sees: the body down to the roof edge
    out = loc.localize(boxes)
    assert out["fallback_height"].all() and out["valid"].all()
    np.testing.assert_array_equal(out["height_m"], 1.7)
    err = np.linalg.norm(out["ground_xy_m"] - truth, axis=1) / np.hypot(*truth.T)
    assert err.max() < 5 * tol.LOCALIZE_GEOMETRY_REL
    # taller people: the head plane is 1.85 − 1.78 m below the rig instead of 0.15 m, so the
    # head-plane distance is 0.15 / 0.07 ≈ 2.1× too far — limited by the bottom ray's ground
    # hit (the hidden feet are below it), with a large sigma either way
    loc2 = Localizer(stitcher.camera, VEHICLE_FROM_RIG, ray_model=stitcher, valid_mask=mask,
                     person_height_sigma_m=0.07, max_relative_sigma=10.0)  # fmt: skip
    tall = np.stack([_person_box(stitcher, c, 1.78, centre_on="head") for c in truth])
    tall[:, 3] = 109.5
    out2 = loc2.localize(tall)
    ratio = out2["distance_m"] / np.hypot(*truth.T)
    assert np.all((ratio > 1.05) & (ratio < 0.15 / 0.07))
    _, d_bottom = loc2.rays_vehicle(np.c_[(tall[:, 0] + tall[:, 2]) / 2, tall[:, 3]])
    o_bottom, _ = loc2.rays_vehicle(np.c_[(tall[:, 0] + tall[:, 2]) / 2, tall[:, 3]])
    reach = o_bottom[:, 2] / -d_bottom[:, 2] * np.hypot(d_bottom[:, 0], d_bottom[:, 1])
    rel = out2["ground_xy_m"] - o_bottom[:, :2]
    assert np.all(np.hypot(*rel.T) <= reach + loc2.body_radius_m + 1e-9)
    assert np.all(out2["position_sigma_m"] > 0.3 * out2["distance_m"])
    # taller than the rig: the top ray rises and never meets the head plane
    giant = np.stack([_person_box(stitcher, c, 1.95, centre_on="head") for c in truth])
    giant[:, 3] = 109.5
    out3 = loc2.localize(giant)
    assert not out3["valid"].any()
    assert np.all(out3["localization_status"] == STATUS_NO_GROUND)


def test_sigma_matches_monte_carlo(stitcher, localizer) -> None:  # noqa: F811
    rng = np.random.default_rng(7)
    box = _person_box(stitcher, np.array([7.0, 3.0]), 1.7)
    nominal = localizer.localize(box[None])
    draws = np.tile(box, (2000, 1))
    du = rng.normal(0, localizer.pixel_sigma_px, 2000)
    dv = rng.normal(0, localizer.pixel_sigma_px, 2000)
    draws[:, 0] += du
    draws[:, 2] += du
    draws[:, 3] += dv
    out = localizer.localize(draws)
    assert out["valid"].all()
    empirical = np.sqrt(np.trace(np.cov(out["ground_xy_m"].T)))
    assert nominal["position_sigma_m"][0] == pytest.approx(empirical, rel=tol.SIGMA_MONTE_CARLO_REL)
    cov = nominal["position_cov_m2"][0]
    assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > 0)


def test_flags_instead_of_wrong_numbers(stitcher, localizer) -> None:  # noqa: F811
    cam = stitcher.camera
    w, h = cam.resolution_wh
    # the row where column 105 looks 300 m far (the vehicle's horizon is tilted by the
    # registration): search it on the localizer's own rays
    rows = np.linspace(cam.cy - 5, cam.cy + 5, 2001)
    _, d = localizer.rays_vehicle(np.c_[np.full_like(rows, 105.0), rows])
    far_row = rows[np.argmin(np.abs(d[:, 2] / np.hypot(d[:, 0], d[:, 1]) + 1.85 / 300))]
    boxes = np.array([
        [100, 10, 110, cam.cy - 8],  # bottom above the horizon: never meets the ground
        [100, 10, 110, far_row],  # just below the horizon: hundreds of metres away
        [100, 10, 110, h + 3.0],  # below the panorama
        [w - 0.2, 10, w + 9, 80],  # starts outside the panorama
        [10, 10, 10 + w + 1, 80],  # wider than the panorama
    ], dtype=float)  # fmt: skip
    out = localizer.localize(boxes)
    assert not out["valid"].any()
    assert list(out["localization_status"]) == [
        STATUS_NO_GROUND,
        STATUS_TOO_FAR,
        STATUS_OUTSIDE,
        STATUS_OUTSIDE,
        STATUS_OUTSIDE,
    ]
    for key in ("ground_xy_m", "distance_m", "heading_rad", "height_m", "position_sigma_m"):
        assert np.all(np.isnan(out[key]))
    # a strict uncertainty limit flags far, ill-conditioned positions
    strict = Localizer(cam, VEHICLE_FROM_RIG, ray_model=stitcher, max_relative_sigma=0.01)
    far = _person_box(stitcher, np.array([15.0, 0.5]), 1.7)
    assert strict.localize(far[None])["localization_status"][0] == STATUS_UNCERTAIN


def test_update_keeps_other_columns_and_handles_empty(localizer) -> None:
    det = Detections(
        np.array([[300, 40, 310, 120]], np.float32),
        data={"temperature_max_c": np.array([33.0], np.float32), "distance_m": np.array([9.9])},
    )
    out = localizer.update(det)
    assert out.data["temperature_max_c"][0] == np.float32(33.0)
    assert out.data["distance_m"][0] != 9.9
    empty = localizer.update(Detections.empty())
    assert len(empty) == 0
    assert empty.data["ground_xy_m"].shape == (0, 2)
    assert empty.data["position_cov_m2"].shape == (0, 2, 2)
    assert empty.data["valid"].dtype == bool


def test_bad_construction_and_input(stitcher) -> None:  # noqa: F811
    cam = stitcher.camera
    with pytest.raises(InvalidInputError, match="CylindricalCamera"):
        Localizer("pano", VEHICLE_FROM_RIG)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="valid_mask"):
        Localizer(cam, VEHICLE_FROM_RIG, valid_mask=np.ones((3, 3), bool))
    with pytest.raises(InvalidInputError, match="vehicle_from_rig"):
        Localizer(cam, np.eye(3))
    other = CylindricalCamera((cam.width + 4, cam.height))
    with pytest.raises(InvalidInputError, match="ray_model"):
        Localizer(other, VEHICLE_FROM_RIG, ray_model=stitcher)
    loc = Localizer(cam, VEHICLE_FROM_RIG)
    with pytest.raises(InvalidInputError, match="Detections"):
        loc.update(np.zeros((1, 4)))  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="xyxy"):
        loc.localize(np.zeros((2, 3)))
