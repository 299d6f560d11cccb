"""``thermokit calibrate projector`` on a simulated session and on 2D/3D pairs."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.calib._projector_sim import session_root, workcell
from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera, load, load_transform, save
from thermokit.cli import app
from thermokit.geometry import invert_transform

runner = CliRunner()


@pytest.mark.slow  # the same calibration runs small in tests/calib/test_projector.py
def test_calibrate_projector_session(tmp_path) -> None:
    out = tmp_path / "projector.yaml"
    rgb = tmp_path / "rgb.yaml"
    cell = workcell()
    save(cell.cameras["rgb"], rgb)  # the colour camera's intrinsics, given (--camera)
    result = runner.invoke(app, ["calibrate", "projector", str(session_root()), "-o", str(out),
                                 "--camera", str(rgb)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "projector calibration" in result.output and "RMS projector" in result.output
    assert "0 poses skipped" in result.output
    cam = load(out)
    assert isinstance(cam, PinholeCamera) and cam.resolution_wh == (1920, 1200)
    assert "camera_matrix" in out.read_text()
    assert out.with_suffix(".png").stat().st_size > 10_000
    truth = cell.cameras["projector"]
    assert abs(cam.K[0, 0] / truth.K[0, 0] - 1) < 0.04  # 4 small views (see test_projector)
    pfd = load_transform(out, "projector_from_depth")
    p_from_d = invert_transform(cell.rig.rig_from_cam["projector"])
    assert np.linalg.norm(pfd[:3, 3] - p_from_d[:3, 3]) < 0.05


def test_calibrate_projector_pairs_and_errors(tmp_path, rng) -> None:
    cell = workcell()
    proj = cell.cameras["projector"]
    d_from_p = cell.rig.rig_from_cam["projector"]
    uv = rng.uniform([40, 40], [1880, 1160], (30, 2))
    rays = proj.unproject(uv)
    pts = rays / rays[:, 2:] * rng.uniform(0.9, 1.9, (30, 1))
    xyz = pts @ d_from_p[:3, :3].T + d_from_p[:3, 3]
    csv = tmp_path / "pairs.csv"
    csv.write_text("u_px,v_px,x_m,y_m,z_m\n" + "".join(
        f"{float(a)},{float(b)},{float(x)},{float(y)},{float(z)}\n"
        for (a, b), (x, y, z) in zip(uv, xyz, strict=True)))  # fmt: skip
    out = tmp_path / "p.yaml"
    result = runner.invoke(app, ["calibrate", "projector", "--pairs", str(csv),
                                 "--projector-size", "1920x1200", "-o", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "30 pairs" in result.output
    assert load(out).K[0, 0] == pytest.approx(proj.K[0, 0], rel=1e-3)  # exact pairs
    bad = [
        (["--pairs", str(csv)], "needs --projector-size"),
        (["--pairs", str(csv), "--projector-size", "19x"], "WxH"),
        ([str(tmp_path), "--pairs", str(csv), "--projector-size", "1920x1200"], "not both"),
        ([], "give a recording"),
        ([str(session_root()), "--projector-size", "800x600"], "does not match the patterns"),
    ]
    for args, match in bad:
        result = runner.invoke(app, ["calibrate", "projector", "-o", str(out), *args])
        assert isinstance(result.exception, InvalidInputError), (args, result.output)
        assert match in str(result.exception)
