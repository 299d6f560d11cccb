from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.mapping import _synth
from thermokit import ThermokitError
from thermokit.apps.mapping import MappingOptions, run_mapping, thermal_poses, write_outputs
from thermokit.io import Recording
from thermokit.mapping import ReconstructionConfig, Trajectory, read_ply

OFFSET_S = 0.012
OPTIONS = MappingOptions(
    reconstruction=ReconstructionConfig(
        tracking="frame-to-frame", method="point-to-plane", voxel_size_m=0.02
    ),
    max_triangles=40_000,
)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, object]]:
    folder = tmp_path_factory.mktemp("map") / "rec"
    info = _synth.write_recording(
        folder,
        n_depth=10,
        size_wh=(320, 240),
        thermal_wh=(96, 72),
        nuc_every=3,
        thermal_offset_s=OFFSET_S,
    )
    return folder, info


def _true_thermal_pose(t_capture: float) -> np.ndarray:
    _, fine = _synth.trajectory(round(t_capture / 1e-3) + 2, 1e-3)
    return fine[round(t_capture / 1e-3)] @ _synth.thermal_from_depth_offset()


def test_thermal_poses_use_offset_and_extrinsics(recording: tuple[Path, dict[str, object]]) -> None:
    folder, info = recording
    rec = Recording.open(folder)
    truth = Trajectory(np.asarray(info["times"]), np.asarray(info["poses"]))
    poses, summary, camera = thermal_poses(rec, truth, OPTIONS)
    assert summary.time_offset_s == pytest.approx(OFFSET_S)
    assert camera.resolution_wh == (96, 72)
    t_capture = np.asarray(info["t_capture"])
    errs, errs_wrong = [], []
    for k, (t, pose) in poses.items():
        if pose is None:
            continue
        assert t == pytest.approx(t_capture[k], abs=1e-9)
        true = _true_thermal_pose(t_capture[k])
        errs.append(np.linalg.norm(pose[:3, 3] - true[:3, 3]))
    assert len(errs) >= 6 and max(errs) < 2e-4
    wrong, _, _ = thermal_poses(rec, truth, MappingOptions(time_offset_s=0.0))
    for k, (_, pose) in wrong.items():
        if pose is not None and k > 0:
            errs_wrong.append(np.linalg.norm(pose[:3, 3] - _true_thermal_pose(t_capture[k])[:3, 3]))
    assert np.median(errs_wrong) > 10 * np.median(errs)


def test_maps_the_room_with_temperature(
    recording: tuple[Path, dict[str, object]], tmp_path: Path
) -> None:
    folder, info = recording
    result = run_mapping(folder, OPTIONS)
    assert result.thermal is not None and result.temperatures is not None
    n_nuc = int(np.count_nonzero(np.asarray(info["nuc"])))
    assert result.thermal.skipped.get("nuc") == n_nuc > 0
    assert result.ate is not None and result.ate["rmse_m"] < 0.03
    temp = result.mesh.properties["temperature"]
    ok = np.isfinite(temp)
    assert ok.mean() > 0.05
    err = np.abs(temp[ok] - _synth.temperature_at(result.mesh.vertices_m[ok]))
    assert np.median(err) < 0.5
    paths = write_outputs(result, tmp_path / "out")
    for name in (
        "mesh.ply",
        "mesh.glb",
        "render.png",
        "trajectory.txt",
        "summary.json",
        "report.html",
    ):
        assert paths[name].is_file() and paths[name].stat().st_size > 0
    _, tris, props = read_ply(paths["mesh.ply"])
    assert {"temperature", "temperature_count", "temperature_spread"} <= set(props)
    assert len(tris) == len(result.mesh.triangles)
    assert np.allclose(props["temperature"][ok], temp[ok], atol=1e-4)
    summary = json.loads(paths["summary.json"].read_text())
    assert summary["thermal"]["skipped"]["nuc"] == n_nuc
    assert paths["mesh.glb"].read_bytes()[:4] == b"glTF"
    assert "data:image/png;base64," in paths["report.html"].read_text()


def test_missing_extrinsics_is_an_error(
    recording: tuple[Path, dict[str, object]], tmp_path: Path
) -> None:
    folder, info = recording
    rec = Recording.open(folder)
    truth = Trajectory(np.asarray(info["times"]), np.asarray(info["poses"]))
    bare = MappingOptions(depth_from_thermal=tmp_path / "none.yaml")
    with pytest.raises(ThermokitError, match=r"none\.yaml"):
        thermal_poses(rec, truth, bare)
    with pytest.raises(ThermokitError, match="--thermal-camera"):
        thermal_poses(rec, truth, MappingOptions(thermal_camera="lwir"))


def test_options_checked() -> None:
    with pytest.raises(ThermokitError, match="pose_method"):
        MappingOptions(pose_method="cubic")
