"""``thermokit pano`` and ``thermokit register`` on a short simulated recording."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import typer
import yaml
from typer.testing import CliRunner

from thermokit.camera import Rig, load, load_transform, save
from thermokit.cli._pano import register as register_pano
from thermokit.cli._register import register as register_register
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.sim import simulate


def _app() -> typer.Typer:
    app = typer.Typer()
    register_pano(app)
    register_register(app)
    return app


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("blindspot") / "rec"
    simulate("blindspot", folder, seed=4, duration_s=0.12)
    return folder


def _frame_count(path: Path) -> tuple[int, tuple[int, int]]:
    cap = cv2.VideoCapture(str(path))
    n, size = 0, (0, 0)
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        n, size = n + 1, (frame.shape[1], frame.shape[0])
    cap.release()
    return n, size


@pytest.mark.parametrize("extra", [[], ["--equalize", "--palette", "white-hot"]])
def test_pano_writes_a_panorama_video(recording, tmp_path, extra) -> None:
    out = tmp_path / "pano.mp4"
    rig = str(recording / "groundtruth" / "rig.yaml")
    res = CliRunner().invoke(_app(), ["pano", str(recording), "--rig", rig, "-o", str(out), *extra])
    assert res.exit_code == 0, res.output
    n, (w, h) = _frame_count(out)
    assert n >= 3 and 760 <= w <= 790 and 150 <= h <= 220
    if extra:
        assert "with equalisation" in res.output


def test_pano_refuses_a_rig_that_does_not_cover_360(recording, tmp_path) -> None:
    rig = load(recording / "groundtruth" / "rig.yaml")
    keep = ["cam0", "cam1", "cam2"]
    partial = Rig({n: rig[n] for n in keep}, {n: rig.rig_from_cam[n] for n in keep})
    path = save(partial, tmp_path / "partial.yaml")
    res = CliRunner().invoke(
        _app(), ["pano", str(recording), "--rig", str(path), "-o", str(tmp_path / "p.mp4")]
    )
    assert res.exit_code != 0
    assert "360" in str(res.exception)


def test_register_uses_the_recording_marker_by_default(recording, tmp_path) -> None:
    out = tmp_path / "registration.yaml"
    rig = str(recording / "groundtruth" / "rig.yaml")
    res = CliRunner().invoke(_app(), ["register", str(recording), "--rig", rig, "-o", str(out)])
    assert res.exit_code == 0, res.output
    estimate = load_transform(out, "vehicle_from_rig")
    truth = load_transform(recording / "groundtruth" / "registration.yaml", "vehicle_from_rig")
    err = invert_transform(truth) @ estimate
    # the recording's 2× anti-aliasing limits the rotation (benchmarks/bench_localize.py)
    assert np.linalg.norm(err[:3, 3]) < 0.01 and np.rad2deg(rotation_angle_rad(err)) < 0.3
    assert "vs ground truth" in res.output
    meta = yaml.safe_load((out.read_text()).split("\n", 1)[1].replace("!!opencv-matrix", ""))
    assert meta["metadata"]["method"] == "hood_marker"


def test_register_with_explicit_marker_options(recording, tmp_path) -> None:
    out = tmp_path / "registration.yaml"
    rig = str(recording / "groundtruth" / "rig.yaml")
    # the simulator's marker: 0.4 m, 1.0035 m high, centre 0.5 m behind the 2.25 m front
    args = [
        "register",
        str(recording),
        "--rig",
        rig,
        "-o",
        str(out),
        "--marker",
        "0.4",
        "--marker-height",
        "1.0035",
        "--marker-offset",
        "0.5",
        "--vehicle-length",
        "4.5",
    ]
    res = CliRunner().invoke(_app(), args)
    assert res.exit_code == 0, res.output
    # a wrong marker id: a clear error, no file
    bad = ["register", str(recording), "--rig", rig, "-o", str(tmp_path / "x.yaml"),
           "--marker-id", "3"]  # fmt: skip
    res = CliRunner().invoke(_app(), bad)
    assert res.exit_code != 0 and "not found" in str(res.exception)
    assert not (tmp_path / "x.yaml").exists()


def test_register_needs_a_marker_description(recording, tmp_path) -> None:
    bare = tmp_path / "bare"
    bare.mkdir()
    config = yaml.safe_load((recording / "recording.yaml").read_text())
    config["metadata"] = {}
    (bare / "recording.yaml").write_text(yaml.safe_dump(config))
    (bare / "frames.csv").write_text("camera_id,frame_index,timestamp_s,nuc,file\n")
    rig = str(recording / "groundtruth" / "rig.yaml")
    res = CliRunner().invoke(
        _app(), ["register", str(bare), "--rig", rig, "-o", str(tmp_path / "r.yaml")]
    )
    assert res.exit_code != 0 and "--marker" in str(res.exception)


def test_register_from_measured_ground_points(recording, tmp_path) -> None:
    rig_path = recording / "groundtruth" / "rig.yaml"
    rig = load(rig_path)
    truth = load_transform(recording / "groundtruth" / "registration.yaml", "vehicle_from_rig")
    rig_from_vehicle = invert_transform(truth)
    rows = ["camera_id,u_px,v_px,x_m,y_m,z_m"]
    for x, y in ((5.0, 0.5), (0.5, 4.0), (-6.0, -0.5), (0.0, -4.0), (4.0, 4.0), (-4.0, -4.0)):
        p_v = np.array([x, y, 0.3])  # buckets' water surfaces
        p_rig = rig_from_vehicle[:3, :3] @ p_v + rig_from_vehicle[:3, 3]
        name = max(rig.names, key=lambda n: rig.rig_from_cam[n][:3, 2] @ p_rig)
        cam_from_rig = rig.cam_from_rig(name)
        u, v = rig[name].project((cam_from_rig[:3, :3] @ p_rig + cam_from_rig[:3, 3])[None])[0]
        rows.append(f"{name},{u:.3f},{v:.3f},{x},{y},0.3")
    points = tmp_path / "buckets.csv"
    points.write_text("\n".join(rows) + "\n")
    out = tmp_path / "registration.yaml"
    args = ["register", str(recording), "--rig", str(rig_path), "-o", str(out),
            "--ground-points", str(points)]  # fmt: skip
    res = CliRunner().invoke(_app(), args)
    assert res.exit_code == 0, res.output
    err = invert_transform(truth) @ load_transform(out, "vehicle_from_rig")
    # 1/1000 px rounding of the CSV only
    assert np.linalg.norm(err[:3, 3]) < 1e-3 and np.rad2deg(rotation_angle_rad(err)) < 0.01
