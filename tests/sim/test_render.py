"""Renderer against analytic cases, and its two backends against each other."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.tolerances import (
    SIM_BACKEND_DEPTH_REL,
    SIM_DEPTH_REL,
    SIM_PIXEL_RESPONSE_REL,
    SIM_SILHOUETTE_PX,
)
from thermokit import InvalidInputError
from thermokit.camera import PinholeCamera
from thermokit.geometry import transform_from
from thermokit.sim import (
    Box,
    Cylinder,
    Material,
    Part,
    Rect,
    Renderer,
    Scene,
    SceneObject,
    Sky,
    Sphere,
    Stationary,
    build_scenario,
    panotherm_camera,
)


def _translation(x: float, y: float, z: float) -> np.ndarray:
    return transform_from(np.eye(3), (x, y, z))


def _scene_with(*parts: Part, sky_c: float = 0.0) -> Scene:
    scene = Scene(sky=Sky(sky_c, sky_c), reflected_c=sky_c)
    scene.add(SceneObject(1, "thing", parts))
    return scene


def test_plane_at_known_depth_and_temperature() -> None:
    cam = panotherm_camera()
    scene = _scene_with(Part(Rect(-20, -20, 20, 20), Material(31.5, 1.0), _translation(0, 0, 2.5)))
    res = Renderer(cam, supersample=2).render(scene, np.eye(4))  # world = camera frame
    rays = cam.unproject(cam.pixel_grid()).reshape(240, 320, 3)
    np.testing.assert_allclose(res.depth_m, 2.5 / rays[..., 2], rtol=SIM_DEPTH_REL)
    np.testing.assert_allclose(res.temperature_c, 31.5, atol=1e-4)
    assert np.all(res.part_index == 0) and np.all(res.object_index == 0)


def test_emissivity_mixes_with_the_reflected_temperature() -> None:
    cam = PinholeCamera(np.array([[100.0, 0, 31.5], [0, 100, 23.5], [0, 0, 1]]), (64, 48))
    scene = _scene_with(Part(Rect(-5, -5, 5, 5), Material(40.0, 0.25), _translation(0, 0, 1)),
                        sky_c=-20.0)  # fmt: skip
    res = Renderer(cam, supersample=1, psf_sigma_px=0).render(scene, np.eye(4))
    np.testing.assert_allclose(res.temperature_c, 0.25 * 40 + 0.75 * -20, atol=1e-4)


@pytest.mark.parametrize("lens", ["pinhole", "panotherm"])
def test_sphere_silhouette_radius(lens: str) -> None:
    if lens == "pinhole":
        cam = PinholeCamera(np.array([[300.0, 0, 159.5], [0, 300, 119.5], [0, 0, 1]]), (320, 240))
    else:
        cam = panotherm_camera()
    radius, dist = 0.3, 2.0
    scene = _scene_with(Part(Sphere(radius), Material(40.0, 1.0), _translation(0, 0, dist)))
    res = Renderer(cam, supersample=8, psf_sigma_px=0).render(scene, np.eye(4))
    area_px = float(res.temperature_c.sum() / 40.0)  # anti-aliased coverage
    alpha = np.arcsin(radius / dist)
    edge = cam.project(np.array([[np.sin(alpha), 0.0, np.cos(alpha)]]))[0]
    expected_px = edge[0] - cam.cx  # the silhouette is a circle (radial lens, on axis)
    assert np.sqrt(area_px / np.pi) == pytest.approx(expected_px, abs=SIM_SILHOUETTE_PX)


def test_pixels_are_the_continuous_psf_integrated_over_the_pixel() -> None:
    # an oblique rectangle (edges at 23°, corners clipping pixels) on a frontal pinhole view;
    # the reference is independent: the indicator at 32 × 32 samples per pixel, blurred at
    # that resolution, then averaged per pixel. Blurring pixel values with a sampled Gaussian
    # (the renderer before) is 7 % of the contrast off; the renderer must be within 1 %.
    f, cx, cy, sigma, contrast = 100.0, 31.3, 23.6, 0.5, 10.0
    cam = PinholeCamera(np.array([[f, 0, cx], [0, f, cy], [0, 0, 1]]), (64, 48))
    rot = Rotation.from_euler("z", 23.0, degrees=True).as_matrix()
    half, centre = np.array([0.1, 0.07]), np.array([0.013, -0.021])
    pose = transform_from(rot, (*centre, 1.0))
    scene = _scene_with(Part(Rect(*-half, *half), Material(contrast, 1.0), pose))
    res = Renderer(cam, supersample=8, psf_sigma_px=sigma).render(scene, np.eye(4))
    n = 32
    u, v = np.meshgrid((np.arange(64 * n) + 0.5) / n - 0.5, (np.arange(48 * n) + 0.5) / n - 0.5)
    local = (np.stack([(u - cx) / f, (v - cy) / f], -1) - centre) @ rot[:2, :2]
    inside = np.all(np.abs(local) <= half, axis=-1).astype(np.float32) * contrast
    fine = cv2.GaussianBlur(inside, (0, 0), sigma * n, borderType=cv2.BORDER_REFLECT)
    ref = fine.reshape(48, n, 64, n).mean(axis=(1, 3))
    assert np.abs(res.temperature_c - ref).max() < SIM_PIXEL_RESPONSE_REL * contrast


def test_nearest_hit_wins_and_inside_of_box_is_a_room() -> None:
    cam = PinholeCamera(np.array([[50.0, 0, 15.0], [0, 50, 11.0], [0, 0, 1]]), (32, 24))
    scene = Scene(sky=Sky(0, 0))
    scene.add(SceneObject(1, "room", (Part(Box((-3, -3, -3), (3, 3, 4)), Material(20.0, 1.0)),)))
    scene.add(SceneObject(2, "ball", (Part(Sphere(0.2), Material(35.0, 1.0)),),
                          Stationary(0, 0), fixed_pose=_translation(0, 0, 1.0)))  # fmt: skip
    res = Renderer(cam, supersample=1, psf_sigma_px=0).render(scene, np.eye(4))
    centre = (11, 15)
    assert res.object_index[centre] == 1 and res.depth_m[centre] == pytest.approx(0.8, rel=1e-5)
    assert res.temperature_c[centre] == pytest.approx(35.0)
    assert res.object_index[0, 0] == 0 and np.isfinite(res.depth_m).all()  # far wall, no sky


def test_cylinder_caps_and_sides() -> None:
    cam = PinholeCamera(np.array([[80.0, 0, 31.5], [0, 80, 31.5], [0, 0, 1]]), (64, 64))
    # looking down the cylinder axis: the near cap at z = 1.5 m
    scene = _scene_with(Part(Cylinder(0.5, 1.5, 3.0), Material(30.0, 1.0)))
    res = Renderer(cam, supersample=1, psf_sigma_px=0).render(scene, np.eye(4))
    rays = cam.unproject(cam.pixel_grid()).reshape(64, 64, 3)
    hit = res.part_index == 0
    np.testing.assert_allclose(res.depth_m[hit], 1.5 / rays[..., 2][hit], rtol=SIM_DEPTH_REL)
    # side view: camera at x = -2 looking along +x
    look = transform_from(np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]), (-2.0, 0.0, 2.25))
    res = Renderer(cam, supersample=1, psf_sigma_px=0).render(scene, look)
    assert res.depth_m[31, 31] == pytest.approx(1.5 / rays[31, 31, 2], rel=1e-4)


def test_backends_and_culling_agree() -> None:
    scenario = build_scenario("blindspot", seed=4, duration_s=1.0)
    pose = scenario.world_from_cam("cam1", 0.5)
    cam = scenario.rig["cam1"]
    ref = Renderer(cam, supersample=2).render(scenario.scene, pose, 0.5)
    naive = Renderer(cam, supersample=2, cull=False).render(scenario.scene, pose, 0.5)
    np.testing.assert_array_equal(naive.part_index, ref.part_index)  # culling is exact
    np.testing.assert_array_equal(naive.temperature_c, ref.temperature_c)
    slow = Renderer(cam, supersample=2, backend="numpy", cull=False).render(
        scenario.scene, pose, 0.5
    )
    near = np.isfinite(ref.depth_m) & (ref.depth_m < 100)
    assert np.mean(slow.part_index == ref.part_index) > 0.999
    same = near & (slow.part_index == ref.part_index)
    np.testing.assert_allclose(slow.depth_m[same], ref.depth_m[same], rtol=SIM_BACKEND_DEPTH_REL)


def test_cast_matches_render() -> None:
    cam = panotherm_camera()
    scene = _scene_with(Part(Sphere(0.4), Material(35.0, 1.0), _translation(0.2, 0.1, 3.0)))
    r = Renderer(cam, supersample=1, psf_sigma_px=0)
    res = r.render(scene, np.eye(4))
    rays = cam.unproject(cam.pixel_grid())
    depth, obj = r.cast(scene, np.eye(4), rays)
    np.testing.assert_array_equal(obj.reshape(240, 320), res.object_index)
    np.testing.assert_allclose(depth.reshape(240, 320), res.depth_m, rtol=1e-6)
    depth0, obj0 = r.cast(scene, np.eye(4), np.zeros((0, 3)))
    assert depth0.shape == (0,) and obj0.shape == (0,)


def test_renderer_input_errors() -> None:
    cam = panotherm_camera()
    with pytest.raises(InvalidInputError, match="supersample must be an int >= 1"):
        Renderer(cam, supersample=0)
    with pytest.raises(InvalidInputError, match="psf_sigma_px"):
        Renderer(cam, psf_sigma_px=-1.0)
    with pytest.raises(InvalidInputError, match="backend"):
        Renderer(cam, backend="cuda")
    with pytest.raises(InvalidInputError, match="PinholeCamera"):
        Renderer("cam0")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="world_from_cam"):
        Renderer(cam).render(Scene(), np.zeros((4, 4)))


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Sphere(-1.0), "sphere radius must be a finite size > 0"),
        (lambda: Cylinder(0.3, 1.0, 1.0), "z1 > z0"),
        (lambda: Box((0, 0, 0), (1, -1, 1)), "hi > lo"),
        (lambda: Rect(0, 0, -1, 1), "x1 > x0"),
        (lambda: Material(20.0, 1.5), "emissivity"),
    ],
)
def test_shape_errors(make, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        make()
