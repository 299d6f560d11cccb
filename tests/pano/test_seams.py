"""Per-column projection radius: ground truth from thermokit.sim, consistency, bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.pano._synth import scene_frames
from thermokit import InvalidInputError
from thermokit.pano import SeamRadiusProfile, Stitcher
from thermokit.sim import (
    Cylinder,
    Material,
    Part,
    Renderer,
    Scene,
    SceneObject,
    Sky,
    Stationary,
    panotherm_vehicle_from_rig,
    person,
)


# ----------------------------------------------------------------------------- simulator
def _object_frames(rig, names, xy_rig: np.ndarray, kind: str) -> dict[str, np.ndarray]:
    """Cameras ``names`` seeing a 0.24 m pole at 30 °C or a person at ``xy_rig`` (0 °C around)."""
    scene = Scene(sky=Sky(0.0, 0.0), reflected_c=0.0)
    where = Stationary(float(xy_rig[0]), float(xy_rig[1]))
    if kind == "pole":
        parts = (Part(Cylinder(0.12, 0.0, 2.0), Material(30.0, 1.0)),)
        scene.add(SceneObject(1, "pole", parts, where))
    else:
        scene.add(person(1, where, height_m=1.8))
    vehicle_from_rig = panotherm_vehicle_from_rig()  # level, rig axis at x = y = 0
    return {
        n: Renderer(rig[n], supersample=4)
        .render(scene, vehicle_from_rig @ rig.rig_from_cam[n])
        .temperature_c
        for n in names
    }


def _row_centroids(pano, u0: float, half: int) -> tuple[np.ndarray, np.ndarray]:
    w = pano.image.shape[1]
    cols = np.arange(int(u0) - half, int(u0) + half + 1)
    img = np.where(pano.valid_mask[:, cols % w], pano.image[:, cols % w], 0.0).clip(0, None)
    mass = img.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (img * cols).sum(axis=1) / mass, mass


def _seam_offset(stitcher, frames, u0, radius_by_column) -> float:
    """Mean |column of the pole in camera A's contribution − in camera B's| over whole rows."""
    cents, masses = [], []
    for name, img in frames.items():
        pano = stitcher.compose({name: img}, radius_by_column=radius_by_column)
        c, m = _row_centroids(pano, u0, 30)
        cents.append(c)
        masses.append(m)
    ma, mb = masses
    balance = np.minimum(ma, mb) / np.maximum(np.maximum(ma, mb), 1e-9)
    rows = (ma >= 0.75 * ma.max()) & (mb >= 0.75 * mb.max()) & (balance >= 0.9)
    assert rows.sum() >= 8  # a 2 m pole spans ≈ 16 rows at 15 m
    return float(np.mean(np.abs(cents[0][rows] - cents[1][rows])))


@pytest.mark.parametrize(("kind", "distance_m"), [("pole", 2.0), ("pole", 15.0), ("person", 2.0)])
def test_profile_aligns_a_sim_object_at_its_distance(rig, stitcher, kind, distance_m) -> None:
    c0, c1 = stitcher.overlap_columns()[1]
    strip = stitcher._strips[1]
    names = [stitcher.names[k] for k in strip.cams]
    u0 = 0.5 * (c0 + c1)
    az = float(stitcher.camera.azimuth_from_u(np.array([u0]))[0])
    frames = _object_frames(rig, names, distance_m * np.array([np.cos(az), np.sin(az)]), kind)
    fixed = _seam_offset(stitcher, frames, u0, None)
    radius = SeamRadiusProfile(stitcher).update([u0], [distance_m], timestamp_s=0.0)
    aware = _seam_offset(stitcher, frames, u0, radius)
    # parallax with the 5 m cylinder: b·|1/d − 1/5|·f ≈ 0.08·0.3·123 ≈ 3 px at 2 m, 1.3 at 15
    assert fixed > 1.0
    assert aware < 0.3
    assert aware < fixed / 4


# ----------------------------------------------------------------------------- consistency
def test_constant_profile_equals_a_stitcher_built_at_that_radius(rig, stitcher) -> None:
    w = stitcher.camera.width
    for radius in (3.0, 12.0):  # between grid radii
        exact = Stitcher(rig, stitcher.camera, projection_radius_m=radius)
        frames = scene_frames(rig, radius)
        got = stitcher.compose(frames, radius_by_column=np.full(w, radius)).image
        want = exact.compose(frames).image
        both = stitcher.valid_mask & exact.valid_mask
        inner = cv2.erode(both.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        assert np.abs(got - want)[inner].max() < 0.02  # °C; scene range ≈ 30 °C
        assert np.mean(np.abs(got - want)[both] < 0.02) > 0.999
        # and the ground truth: the scene is stitched where a perfect stitch puts it
        # (the default-radius panorama of these frames is visibly wrong)
        wrong = stitcher.compose(frames).image
        assert np.abs(wrong - want)[inner].max() > 10 * np.abs(got - want)[inner].max()


def test_profile_at_the_stitchers_radius_is_the_fast_path(rig, stitcher) -> None:
    frames = scene_frames(rig, 5.0)
    plain = stitcher.compose(frames).image
    same = stitcher.compose(frames, radius_by_column=np.full(stitcher.camera.width, 5.0)).image
    np.testing.assert_array_equal(plain, same)


def test_profile_with_a_missing_camera_and_uint8(rig, stitcher) -> None:
    u = float(np.mean(stitcher.overlap_columns()[0]))
    radius = SeamRadiusProfile(stitcher).update([u], [2.0], 0.0)
    frames = {n: np.full((240, 320), 100, np.uint8) for n in stitcher.names}
    full = stitcher.compose(frames, radius_by_column=radius)
    assert full.image.dtype == np.uint8
    assert np.all(full.image[full.valid_mask] == 100)
    missing = stitcher.names[stitcher._strips[0].cams[0]]
    frames[missing] = None
    pano = stitcher.compose(frames, radius_by_column=radius)
    assert np.all(pano.image[~pano.valid_mask] == 0)
    assert np.all(pano.image[pano.valid_mask] == 100)
    counts = {n: np.full((240, 320), 7000, np.uint16) for n in stitcher.names}
    pano16 = stitcher.compose(counts, radius_by_column=radius)
    assert pano16.image.dtype == np.uint16
    assert np.all(pano16.image[pano16.valid_mask] == 7000)


def test_rays_follow_the_profile(rig, stitcher) -> None:
    w, h = stitcher.camera.resolution_wh
    exact = Stitcher(rig, stitcher.camera, projection_radius_m=2.0)
    uv = np.stack([np.linspace(0, w - 1, 97), np.linspace(0, h - 1, 97)], axis=1)
    frames = {n: np.full((240, 320), 20.0, np.float32) for n in stitcher.names}
    radius = np.full(w, 2.0)
    pano = stitcher.compose(frames, radius_by_column=radius)
    o1, d1, s1 = stitcher.rays(uv, radius_by_column=radius, source_camera=pano.source_camera)
    o2, d2, s2 = exact.rays(uv)
    assert np.mean(s1 == s2) > 0.98
    np.testing.assert_allclose(o1[s1 & s2], o2[s1 & s2], atol=1e-12)
    np.testing.assert_allclose(d1[s1 & s2], d2[s1 & s2], atol=1e-9)
    # infinite radius: rays from the rig origin
    o3, d3, _ = stitcher.rays(uv, radius_by_column=np.full(w, np.inf))
    assert np.all(o3 == 0)
    far = Stitcher(rig, stitcher.camera, projection_radius_m=None)
    np.testing.assert_allclose(d3, far.rays(uv)[1], atol=1e-12)


# ----------------------------------------------------------------------------- the helper
def test_profile_helper_plateau_ramp_and_overlaps_only(stitcher) -> None:
    cam = stitcher.camera
    prof = SeamRadiusProfile(stitcher, person_width_m=0.8, ramp_px=10, time_constant_s=0)
    c0, c1 = stitcher.overlap_columns()[0]
    u = 0.5 * (c0 + c1)
    r = prof.update([u], [2.0], 0.0)
    half = 0.4 / 2.0 * cam.focal_px  # plateau half width, px
    assert r[int(u)] == pytest.approx(2.0)
    assert r[int(u + half) - 1] == pytest.approx(2.0)
    assert r[int(u + half + 11)] == pytest.approx(5.0)
    mid = 1.0 / r[int(u + half) + 5]  # inside the ramp: between 1/2 and 1/5
    assert 0.2 < mid < 0.5
    # a person in the middle of a core run does not change the profile
    core = stitcher._cores[1]
    r2 = prof.update([0.5 * (core.c0 + core.c1)], [2.0], 1.0)
    assert np.all(r2 == pytest.approx(5.0))
    everywhere = SeamRadiusProfile(stitcher, overlaps_only=False, time_constant_s=0)
    r3 = everywhere.update([0.5 * (core.c0 + core.c1)], [2.0], 0.0)
    assert r3.min() == pytest.approx(2.0)
    # two people on the same columns: the nearer wins; NaN distance = unknown, skipped
    r4 = prof.update([u, u, u], [3.0, 2.5, np.nan], 2.0)
    assert r4[int(u)] == pytest.approx(2.5)
    # nobody: back to the stitcher's radius
    assert np.all(prof.update([], [], 3.0) == pytest.approx(5.0))


def test_profile_helper_smooths_in_time(stitcher) -> None:
    tau = 0.2
    prof = SeamRadiusProfile(stitcher, time_constant_s=tau)
    u = float(np.mean(stitcher.overlap_columns()[2]))
    col = int(u)
    assert prof.update([], [], 0.0)[col] == pytest.approx(5.0)
    r = prof.update([u], [2.0], tau)  # one time constant later: 63 % of the way in 1/R
    expected = 0.2 + (1 - np.exp(-1)) * (0.5 - 0.2)
    assert 1.0 / r[col] == pytest.approx(expected)
    for t in np.arange(2, 40) * tau:
        r = prof.update([u], [2.0], t)
    assert r[col] == pytest.approx(2.0, rel=1e-6)
    prof.reset()
    assert np.all(prof.radius_by_column == 5.0)
    # a timestamp going backwards (new recording) takes the target as is
    prof.update([u], [3.0], 10.0)
    assert prof.update([u], [2.0], 1.0)[col] == pytest.approx(2.0)


# ----------------------------------------------------------------------------- bad input
def test_bad_radius_profiles_raise(stitcher) -> None:
    w = stitcher.camera.width
    frames = {n: np.zeros((240, 320), np.uint8) for n in stitcher.names}
    cases = {
        "shape": np.full(w - 1, 5.0),
        "NaN": np.where(np.arange(w) == 7, np.nan, 5.0),
        "> 0 m": np.where(np.arange(w) == 3, 0.0, 5.0),
        "smaller min_radius_m": np.full(w, 0.3),
    }
    for match, radius in cases.items():
        with pytest.raises(InvalidInputError, match=match):
            stitcher.compose(frames, radius_by_column=radius)
        with pytest.raises(InvalidInputError, match=match):
            stitcher.rays(np.zeros((1, 2)), radius_by_column=radius)
    with pytest.raises(InvalidInputError, match="> 0 m"):
        stitcher.compose(frames, radius_by_column=np.full(w, -2.0))
    with pytest.raises(InvalidInputError, match="radii in metres"):
        stitcher.compose(frames, radius_by_column="five")
    # the advised option exists and works
    small = Stitcher(stitcher.rig, stitcher.camera, min_radius_m=0.25)
    small.compose(frames, radius_by_column=np.full(w, 0.3))
    with pytest.raises(InvalidInputError, match="twice the cameras' distance"):
        Stitcher(stitcher.rig, stitcher.camera, min_radius_m=0.1)


def test_bad_profile_helper_input_raises(stitcher) -> None:
    prof = SeamRadiusProfile(stitcher)
    with pytest.raises(InvalidInputError, match="same length"):
        prof.update([1.0, 2.0], [3.0], 0.0)
    with pytest.raises(InvalidInputError, match="distances_m must be > 0"):
        prof.update([1.0], [-3.0], 0.0)
    with pytest.raises(InvalidInputError, match="finite panorama columns"):
        prof.update([np.nan], [3.0], 0.0)
    with pytest.raises(InvalidInputError, match="timestamp_s"):
        prof.update([1.0], [3.0], np.nan)
    with pytest.raises(InvalidInputError, match="int8 source_camera"):
        stitcher.rays(np.zeros((1, 2)), source_camera=np.zeros((3, 3), np.int8))
    with pytest.raises(InvalidInputError, match=r"needs a thermokit\.pano\.Stitcher"):
        SeamRadiusProfile(stitcher.camera)
    with pytest.raises(InvalidInputError, match="ramp_px"):
        SeamRadiusProfile(stitcher, ramp_px=-1)
    with pytest.raises(InvalidInputError, match="time_constant_s"):
        SeamRadiusProfile(stitcher, time_constant_s=np.inf)


def test_profile_ray_model_follows_the_latest_panorama(rig, stitcher) -> None:
    from thermokit.localize import Localizer
    from thermokit.pano import ProfileRayModel

    w = stitcher.camera.width
    model = ProfileRayModel(stitcher)
    uv = np.array([[float(np.mean(stitcher.overlap_columns()[0])), 120.0]])
    np.testing.assert_allclose(model.rays(uv)[1], stitcher.rays(uv)[1])
    radius = np.full(w, 2.0)
    pano = stitcher.compose(
        {n: np.full((240, 320), 20.0, np.float32) for n in stitcher.names},
        radius_by_column=radius,
    )
    model.use(radius, pano.source_camera)
    exact = Stitcher(rig, stitcher.camera, projection_radius_m=2.0)
    np.testing.assert_allclose(model.rays(uv)[1], exact.rays(uv)[1], atol=1e-9)
    Localizer(stitcher.camera, np.eye(4), ray_model=model)  # accepted as a ray model
    with pytest.raises(InvalidInputError, match="NaN"):
        model.use(np.full(w, np.nan))
    model.use(None)
    np.testing.assert_allclose(model.rays(uv)[1], stitcher.rays(uv)[1])


def test_docstring_examples_of_the_profile_run() -> None:
    import doctest

    import thermokit.pano._seams as module

    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_compiled_and_numpy_re_stitching_agree(rig, stitcher) -> None:
    u = float(np.mean(stitcher.overlap_columns()[3]))
    radius = SeamRadiusProfile(stitcher).update([u, u + 300], [2.0, 9.0], 0.0)
    inverse = 1.0 / radius
    columns = np.nonzero(np.abs(inverse - 0.2) > 1e-4)[0]
    assert len(columns) > 50
    rng = np.random.default_rng(9)
    for dtype in (np.uint8, np.float32, np.uint16):
        frames = [
            cv2.GaussianBlur(rng.uniform(0, 250, (240, 320)), (0, 0), 1.5).astype(dtype)
            for _ in stitcher.names
        ]
        frames[1] = None  # a missing camera too
        h, w = stitcher.camera.height, stitcher.camera.width
        a, b = np.zeros((h, w), dtype), np.zeros((h, w), dtype)
        va, sa = stitcher._radii.recompose(frames, a, inverse, columns)
        vb, sb = stitcher._radii._recompose_numpy(frames, b, inverse, columns)
        assert np.mean(va == vb) > 0.999
        both = va & vb
        tol = 1 if dtype != np.float32 else 1e-3
        assert np.abs(a[:, columns].astype(float) - b[:, columns])[both].max() <= tol
        assert np.mean(sa[both] == sb[both]) > 0.99
        assert np.all(a[:, columns][~va] == 0)
