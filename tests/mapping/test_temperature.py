from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests import tolerances as tol
from tests.mapping import _synth
from thermokit import ThermokitError
from thermokit.mapping import Mesh, TemperatureProjector, ThermalView, project_temperatures


@pytest.fixture(scope="module")
def truth_mesh() -> Mesh:
    v, f = _synth.scene_mesh(subdivide=5)
    return Mesh(v, f)


@pytest.fixture(scope="module")
def views() -> list[ThermalView]:
    cam = _synth.thermal_camera(128, 96)
    scene = _synth.raycasting_scene()
    _, poses = _synth.trajectory(40, 0.05)
    out = []
    for k, pose in enumerate(poses[::3]):
        _, _, temp, _ = _synth.render(scene, cam, pose)
        out.append(ThermalView(temp, pose, cam, False, k, 0.0))
    return out


def _errors(mesh: Mesh, result: np.ndarray) -> np.ndarray:
    truth = _synth.temperature_at(mesh.vertices_m)
    ok = np.isfinite(result)
    return np.abs(result[ok] - truth[ok])


def test_recovers_known_field(truth_mesh: Mesh, views: list[ThermalView]) -> None:
    res = project_temperatures(truth_mesh, views)
    err = _errors(truth_mesh, res.temperature_c)
    assert res.coverage > 0.05
    assert np.median(err) <= tol.MAP_TEMPERATURE_MEDIAN_K
    assert np.percentile(err, 95) <= tol.MAP_TEMPERATURE_P95_K
    seen = res.count > 0
    assert np.all(np.isfinite(res.spread_c[seen])) and np.all(np.isnan(res.spread_c[~seen]))
    assert res.frames_used == len(views)


def test_hot_patch_is_hot(truth_mesh: Mesh, views: list[ThermalView]) -> None:
    res = project_temperatures(truth_mesh, views)
    v = truth_mesh.vertices_m
    inside = (
        (np.abs(v[:, 2] - _synth.ROOM_MAX[2]) < 1e-6)
        & (np.abs(v[:, 0] - 0.8) < 0.4)
        & (np.abs(v[:, 1] - 0.2) < 0.2)
    )
    got = res.temperature_c[inside & (res.count > 0)]
    assert len(got) > 10 and np.median(got) > 40.0


def test_nuc_frames_skipped(truth_mesh: Mesh, views: list[ThermalView]) -> None:
    # Every second frame a frozen NUC frame reading 8 K too warm.
    nuc = [
        ThermalView(v.temperature_c + 8.0, v.world_from_cam, v.camera, True, v.frame_index)
        for v in views[::2]
    ]
    mixed = views + nuc
    skipped = project_temperatures(truth_mesh, mixed)
    used = project_temperatures(truth_mesh, mixed, skip_nuc=False, outlier_k=None)
    assert skipped.frames_skipped_nuc == len(nuc) and used.frames_skipped_nuc == 0
    assert np.median(_errors(truth_mesh, skipped.temperature_c)) <= tol.MAP_TEMPERATURE_MEDIAN_K
    assert np.median(_errors(truth_mesh, used.temperature_c)) > 1.0


def test_outliers_rejected(truth_mesh: Mesh, views: list[ThermalView]) -> None:
    # One frame with a wildly wrong reading (not flagged NUC): the robust fusion drops it.
    bad = ThermalView(views[0].temperature_c + 30.0, views[0].world_from_cam, views[0].camera)
    robust = project_temperatures(truth_mesh, [*views, bad])
    plain = project_temperatures(truth_mesh, [*views, bad], outlier_k=None)
    assert robust.rejected > 0
    assert np.percentile(_errors(truth_mesh, robust.temperature_c), 95) < np.percentile(
        _errors(truth_mesh, plain.temperature_c), 95
    )


def test_incidence_limit_honoured(truth_mesh: Mesh) -> None:
    # A camera looking along the left wall: it sees the wall at grazing angles only.
    cam = _synth.thermal_camera(64, 48)
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("y", -65, degrees=True).as_matrix()
    pose[:3, 3] = (-0.8, 0.0, 0.0)
    _, _, temp, _ = _synth.render(_synth.raycasting_scene(), cam, pose)
    view = ThermalView(temp, pose, cam)
    limited = project_temperatures(truth_mesh, [view], max_incidence_deg=30.0, stride=1)
    free = project_temperatures(truth_mesh, [view], max_incidence_deg=None, stride=1)
    assert free.coverage > limited.coverage

    # The limited run colours (almost) only left-wall vertices facing the camera within 30°
    # (a hit feeds the corners of its triangle, so a few lie just beyond); the
    # free run colours mostly grazing ones.
    def grazing_fraction(count: np.ndarray) -> float:
        v = truth_mesh.vertices_m[count > 0]
        v = v[np.abs(v[:, 0] - _synth.ROOM_MIN[0]) < 1e-6]
        d = (v - pose[:3, 3]) / np.linalg.norm(v - pose[:3, 3], axis=1, keepdims=True)
        return float(np.mean(np.abs(d[:, 0]) < np.cos(np.radians(30.0)))) if len(v) else 0.0

    assert grazing_fraction(limited.count) < 0.2
    assert grazing_fraction(free.count) > 0.5


def test_occlusion_respected(truth_mesh: Mesh, views: list[ThermalView]) -> None:
    # Paint the obstacle's true temperature 60 °C in the images: wall vertices hidden behind
    # it must not pick that up.
    res = project_temperatures(truth_mesh, views)
    v = truth_mesh.vertices_m
    behind = (
        (np.abs(v[:, 2] - _synth.ROOM_MAX[2]) < 1e-6)
        & (v[:, 0] > -0.3)
        & (v[:, 0] < 0.2)
        & (v[:, 1] > 0.5)
    )
    err = _errors(truth_mesh, np.where(behind, res.temperature_c, np.nan))
    assert len(err) == 0 or np.median(err) <= tol.MAP_TEMPERATURE_MEDIAN_K


def test_bad_arguments(truth_mesh: Mesh) -> None:
    with pytest.raises(ThermokitError, match="max_incidence_deg"):
        TemperatureProjector(truth_mesh, max_incidence_deg=0.0)
    with pytest.raises(ThermokitError, match="stride"):
        TemperatureProjector(truth_mesh, stride=0)
    with pytest.raises(ThermokitError, match="no triangles"):
        TemperatureProjector(Mesh(np.zeros((3, 3)), np.zeros((0, 3))))
    cam = _synth.thermal_camera(64, 48)
    with pytest.raises(ThermokitError, match="does not match"):
        ThermalView(np.zeros((10, 10), np.float32), np.eye(4), cam)


def test_no_views(truth_mesh: Mesh) -> None:
    res = project_temperatures(truth_mesh, [])
    assert res.coverage == 0.0 and np.all(np.isnan(res.temperature_c))
