"""Visible-band shading of the room scenario: hit geometry, Lambert's law, the colour sensor."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit.camera import PinholeCamera
from thermokit.geometry import transform_from
from thermokit.sim import Box, Cylinder, Material, Part, Rect, Renderer, Scene, SceneObject, Sphere
from thermokit.sim._visible import (
    ColorSensor,
    ColorSensorParams,
    Lighting,
    Look,
    SurfaceHits,
    Uniform,
    radiance,
    srgb_u8,
    surface_hits,
)

CAM = PinholeCamera(np.array([[100.0, 0, 79.5], [0, 100.0, 59.5], [0, 0, 1]]), (160, 120))
# camera at the origin looking along +x of the scene (z up)
WORLD_FROM_CAM = transform_from(np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]]), (0, 0, 0))


def _hits(
    shape: object, pose: np.ndarray, lighting: Lighting | None = None
) -> tuple[SurfaceHits, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    scene = Scene([SceneObject(1, "thing", (Part(shape, Material(20.0), pose),))])  # type: ignore[arg-type]
    renderer = Renderer(CAM, supersample=1, psf_sigma_px=0.0)
    depth, index, parts = renderer.trace(scene, WORLD_FROM_CAM)
    r = renderer._rays
    rays = (r.x.ravel(), r.y.ravel(), r.z.ravel())
    looks = [Look(Uniform((0.5, 0.5, 0.5)))]
    hits = surface_hits(parts, looks, rays, WORLD_FROM_CAM, depth.ravel(), index.ravel(),
                        lighting=lighting)  # fmt: skip
    pts_cam = np.stack(rays, 1) * depth.ravel()[:, None]
    return hits, pts_cam, rays


def test_box_face_normals_face_the_camera() -> None:
    hits, pts, _ = _hits(Box((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)), transform_from(
        np.eye(3), (3.0, 0.4, 0.3)))  # fmt: skip
    hit = hits.part_index >= 0
    n = hits.normals_cam[:, hit]
    # the camera sees the box's −x face (camera −z), its −y face (camera +x … left side is
    # +y in the scene = −x in the camera) and its −z face (below: camera −y … bottom)
    axes = np.argmax(np.abs(n), axis=0)
    assert set(np.unique(axes)) <= {0, 1, 2}
    assert np.allclose(np.linalg.norm(n, axis=0), 1.0)
    cos = np.sum(n * (-pts[hit].T / np.linalg.norm(pts[hit], axis=1)), axis=0)
    assert np.all(cos > 0)  # every normal faces the viewer
    assert np.allclose(cos, hits.cos_incidence[hit], atol=1e-5)


@pytest.mark.parametrize("shape", [Sphere(0.5), Cylinder(0.4, -0.5, 0.5)])
def test_curved_normals_are_radial(shape: object) -> None:
    centre_cam = np.array([0.2, -0.1, 3.0])  # camera frame
    centre = WORLD_FROM_CAM[:3, :3] @ centre_cam
    hits, pts, _ = _hits(shape, transform_from(np.eye(3), centre))
    hit = hits.part_index >= 0
    assert hit.sum() > 100
    radial = pts[hit] - centre_cam
    if isinstance(shape, Cylinder):  # the local z axis = scene z = camera −y
        side = np.abs(radial[:, 1]) < 0.45
        radial = radial[side]
        radial[:, 1] = 0
        n = hits.normals_cam[:, hit][:, side].T
    else:
        n = hits.normals_cam[:, hit].T
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.median(np.sum(n * radial, axis=1)) > 0.999


def test_lambert_inverse_square_irradiance() -> None:
    light = np.array([3.0, 0.0, 1.0])  # scene frame, 1 m in front of the wall
    lighting = Lighting(ambient=(0.1, 0.1, 0.1), lights=((tuple(light), (2.0, 2.0, 2.0)),))
    wall = transform_from(np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]), (4.0, 0.0, 0.0))
    hits, pts_cam, rays = _hits(Rect(-3, -3, 3, 3), wall, lighting)
    rgb = radiance(hits, rays, WORLD_FROM_CAM, lighting)
    hit = hits.part_index >= 0
    pts = np.where(hit[:, None], pts_cam, 0.0) @ WORLD_FROM_CAM[:3, :3].T  # scene frame
    to_light = light - pts[hit]
    d2 = np.sum(to_light**2, axis=1)
    cos = np.clip(-to_light[:, 0] / np.sqrt(d2), 0, None)  # wall normal −x (towards the light)
    want = 0.5 * (0.1 + 2.0 * cos / d2)
    assert np.allclose(rgb[hit, 0], want, rtol=1e-4)


def test_auto_exposure_converges_and_clamps() -> None:
    params = ColorSensorParams()
    sensor = ColorSensor(np.random.default_rng(0), params)
    scene = np.full((60, 80, 3), 0.05, np.float32)
    for _ in range(40):
        _, used = sensor.capture(scene)
    assert used * 0.05 == pytest.approx(params.target_mean, rel=0.02)
    dark = ColorSensor(np.random.default_rng(0), params)
    for _ in range(60):
        img, used = dark.capture(np.zeros((60, 80, 3), np.float32))
    assert used == pytest.approx(params.exposure_range[1])
    assert img.mean() < 15 and img.std() > 1  # noise at full gain, no signal


def test_srgb_encoding() -> None:
    x = np.array([0.0, 0.0031308, 0.18, 0.5, 1.0, 2.0, -1.0], np.float32)
    want = np.array([0, 10, 118, 188, 255, 255, 0])  # 12.92 · 0.0031308 · 255 = 10.3
    assert np.abs(srgb_u8(x).astype(int) - want).max() <= 1


def test_tight_culling_traces_the_same_hits() -> None:
    from thermokit.sim import build_room_scenario
    from thermokit.sim._room_kernels import trace_tight

    sc = build_room_scenario(seed=1)
    for cid in ("depth", "rgb"):
        renderer = Renderer(sc.rig.cameras[cid], supersample=1, psf_sigma_px=0.0)  # type: ignore[arg-type]
        for timing in sc.schedules[cid][::75]:  # along the whole walk, both rooms
            pose = sc.site_from_cam(cid, timing.capture_s)
            want_d, want_i, parts = renderer.trace(sc.room.scene, pose, timing.capture_s)
            got_d, got_i = trace_tight(renderer, parts, pose)
            assert np.array_equal(got_i, want_i) and np.array_equal(got_d, want_d)
