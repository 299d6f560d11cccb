"""The compiled anti-aliasing path against the reference path, and rendering in processes."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.geometry import transform_from
from thermokit.sim import (
    Box,
    Cylinder,
    GroundTexture,
    HeightProfile,
    HotZones,
    Material,
    Part,
    Plane,
    Rect,
    Renderer,
    Scene,
    SceneObject,
    SensorParams,
    Sky,
    Sphere,
    ThermalSensor,
    build_scenario,
    frames,
    panotherm_camera,
    simulate,
)
from thermokit.sim._kernels import edge_mask

#: fast vs reference renderer (the same rays, tests and shading arithmetic: float rounding
#: only): mean |difference| over the image, and max |difference| away from edges, °C
FAST_MEAN_ABS_C = 1e-5
FAST_NON_EDGE_MAX_C = 1e-4
#: max |difference| anywhere (edge pixels included), °C — far below the sensor's NETD
FAST_MAX_C = 1e-3


def _textured_scene() -> Scene:
    """Every shape kind and every texture kind, with edges in all directions."""
    scene = Scene(sky=Sky(-30.0, -5.0), reflected_c=-10.0)
    tex = GroundTexture(12.0, patches=(((1.0, -2.0, 6.0, -0.5), 5.0, 0.98),
                                       ((2.0, 0.3, 9.0, 0.6), 25.0, 0.9)), seed=3)  # fmt: skip
    scene.add(SceneObject(0, "ground", (Part(Plane(), Material(texture=tex)),)))
    zones = HotZones(18.0, (((-0.5, -0.5, 0.0), (0.5, 0.5, 0.4), 45.0),), emissivity=0.9)
    body = HeightProfile(((0.0, 27.0), (1.0, 29.0), (1.6, 34.0)))
    parts = (
        Part(Box((-1.0, -0.8, 0.0), (1.0, 0.8, 1.2)), Material(texture=zones),
             transform_from(np.eye(3), (6.0, 1.5, 0.0))),
        Part(Cylinder(0.25, 0.0, 1.6), Material(texture=body),
             transform_from(np.eye(3), (4.0, -1.0, 0.0))),
        Part(Sphere(0.12), Material(34.0, 0.98), transform_from(np.eye(3), (4.0, -1.0, 1.72))),
        Part(Rect(-0.4, -0.3, 0.4, 0.3), Material(40.0, 0.6),
             transform_from(np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]), (5.0, 0.2, 0.9))),
    )  # fmt: skip
    scene.add(SceneObject(1, "things", parts))
    return scene


def _camera_pose() -> np.ndarray:
    """Camera 1.2 m above the ground looking along +x (OpenCV frame: z forward)."""
    world_from_cam = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    return transform_from(world_from_cam, (0.0, 0.0, 1.2))


def _compare(fast, ref) -> None:
    np.testing.assert_array_equal(fast.part_index, ref.part_index)
    np.testing.assert_array_equal(fast.depth_m, ref.depth_m)
    diff = np.abs(fast.temperature_c.astype(np.float64) - ref.temperature_c)
    edge = np.zeros(ref.part_index.shape, np.bool_)
    edge_mask(ref.part_index, ref.temperature_c, 0.5, edge)
    near_edge = cv2.dilate(edge.view(np.uint8), np.ones((9, 9), np.uint8)).view(np.bool_)
    assert edge.any()  # the scenes have edges: the anti-aliasing ran
    assert diff.mean() <= FAST_MEAN_ABS_C
    assert diff[~near_edge].max(initial=0.0) <= FAST_NON_EDGE_MAX_C
    assert diff.max() <= FAST_MAX_C


@pytest.mark.parametrize(("supersample", "psf"), [(1, 0.5), (2, 0.0), (2, 0.5), (4, 0.7)])
def test_fast_path_matches_the_reference_on_a_textured_scene(supersample: int, psf: float) -> None:
    cam = panotherm_camera()
    scene, pose = _textured_scene(), _camera_pose()
    fast = Renderer(cam, supersample=supersample, psf_sigma_px=psf).render(scene, pose)
    ref = Renderer(cam, supersample=supersample, psf_sigma_px=psf, reference=True).render(
        scene, pose
    )
    _compare(fast, ref)
    assert np.unique(fast.part_index).size >= 5  # ground, box, cylinder, sphere, rect, sky


@pytest.mark.parametrize(("name", "camera", "time_s"),
                         [("blindspot", "cam2", 0.4), ("calibration", "cam1", 0.5)])  # fmt: skip
def test_fast_path_matches_the_reference_in_the_scenarios(
    name: str, camera: str, time_s: float
) -> None:
    scenario = (
        build_scenario(name, seed=2, views=6)
        if name == "calibration"
        else build_scenario(name, seed=2, duration_s=1.0)
    )
    if name == "calibration":  # a view meant for this camera: the board is in the image
        views = scenario.tables["board_poses"]
        view = next(i for i, c in enumerate(views["cameras"]) if camera in c.split("+"))
        time_s += float(views["time_s"][view])
    cam, pose = scenario.rig[camera], scenario.world_from_cam(camera, time_s)
    ss = scenario.supersample
    fast = Renderer(cam, supersample=ss).render(scenario.scene, pose, time_s)
    ref = Renderer(cam, supersample=ss, reference=True).render(scenario.scene, pose, time_s)
    _compare(fast, ref)


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}  # fmt: skip


def test_process_pool_writes_the_same_recording_as_one_process(tmp_path: Path) -> None:
    one = _files(simulate("blindspot", tmp_path / "one", seed=5, duration_s=0.25).folder)
    two = _files(simulate("blindspot", tmp_path / "two", seed=5, duration_s=0.25,
                          workers=2).folder)  # fmt: skip
    again = _files(simulate("blindspot", tmp_path / "again", seed=5, duration_s=0.25,
                            workers=3).folder)  # fmt: skip
    assert any(k.endswith(".png") for k in one) and any(k.startswith("groundtruth") for k in one)
    assert one.keys() == two.keys() == again.keys()
    assert [k for k in one if one[k] != two[k]] == []
    assert [k for k in one if one[k] != again[k]] == []


def test_process_pool_frames_match_including_nuc_frames() -> None:
    # frequent NUCs: frozen frames are not rendered, the first one of a camera is
    def capture(workers: int) -> list[tuple[str, int, bool, np.ndarray]]:
        scenario = build_scenario("blindspot", seed=1, duration_s=1.2)
        cid = "cam0"  # one camera of the rig (the others are not scheduled)
        params = SensorParams(nuc_interval_s=(0.2, 0.4), nuc_duration_s=0.15)
        sensor = ThermalSensor(cid, scenario.rig[cid].resolution_wh,
                               np.random.default_rng(7), params)  # fmt: skip
        scenario.sensors, scenario.schedules = {cid: sensor}, {cid: sensor.schedule(0.0, 1.2)}
        return [(f.camera_id, f.timing.frame_index, f.timing.nuc, f.output.frame.image)
                for f in frames(scenario, workers=workers)]  # fmt: skip

    one, two = capture(1), capture(2)
    assert len(one) == len(two) > 20
    assert sum(f[2] for f in one) >= 3  # NUC frames were produced
    for a, b in zip(one, two, strict=True):
        assert a[:3] == b[:3]
        np.testing.assert_array_equal(a[3], b[3])


@pytest.mark.parametrize("workers", [0, -1, 1.5, True, "2"])
def test_bad_worker_count(tmp_path: Path, workers: object) -> None:
    with pytest.raises(InvalidInputError, match="workers must be an int >= 1"):
        simulate("parking", tmp_path / "r", duration_s=0.1, workers=workers)  # type: ignore[arg-type]
    assert not (tmp_path / "r").exists()  # refused before anything is written


def test_fast_cast_matches_the_reference_cast() -> None:
    scenario = build_scenario("blindspot", seed=2, duration_s=1.0)
    cam, pose = scenario.rig["cam0"], scenario.world_from_cam("cam0", 0.3)
    rays = cam.unproject(cam.pixel_grid()[::7])  # every 7th pixel: ground, people, cars, sky
    fast = Renderer(cam, supersample=2).cast(scenario.scene, pose, rays, 0.3)
    ref = Renderer(cam, supersample=2, reference=True).cast(scenario.scene, pose, rays, 0.3)
    np.testing.assert_array_equal(fast[0], ref[0])
    np.testing.assert_array_equal(fast[1], ref[1])
    assert len(np.unique(ref[1])) >= 4
