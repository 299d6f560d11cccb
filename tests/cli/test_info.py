import pytest
from typer.testing import CliRunner

from tests.lenses import all_cameras
from thermokit import ThermokitIOError
from thermokit.camera import CylindricalCamera, save, save_transform
from thermokit.cli import app
from thermokit.sim import panotherm_rig, panotherm_vehicle_from_rig

runner = CliRunner(env={"COLUMNS": "200"})


def test_help_and_version():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0 and "info" in result.output
    result = runner.invoke(app, ["version"])
    assert result.exit_code == 0 and "thermokit" in result.output and "opencv 5." in result.output


def test_info_camera(tmp_path):
    path = save(all_cameras()["panotherm"], tmp_path / "cam.yaml")
    result = runner.invoke(app, ["info", str(path)])
    assert result.exit_code == 0, result.output
    assert "radtan (5 coefficients)" in result.output
    assert "320 × 240" in result.output
    assert "104." in result.output  # horizontal field of view ≈ 105°
    assert "-0.4" in result.output


def test_info_rig_pano_transform(tmp_path, rng):
    result = runner.invoke(app, ["info", str(save(panotherm_rig(rng), tmp_path / "r.yaml"))])
    assert result.exit_code == 0, result.output
    assert all(f"cam{i}" in result.output for i in range(4))
    assert "rig of 4 cameras" in result.output
    pano = save(CylindricalCamera((770, 240)), tmp_path / "p.yaml")
    assert "cylindrical" in runner.invoke(app, ["info", str(pano)]).output
    t = save_transform(tmp_path / "t.yaml", "vehicle_from_rig", panotherm_vehicle_from_rig())
    out = runner.invoke(app, ["info", str(t)]).output
    assert "vehicle_from_rig" in out and "1.85" in out


def test_info_rig_headings_in_either_frame(tmp_path):
    """A calibrated rig (frame = cam0's) shows the ring's 90° steps about cam0's vertical.

    Just as a vehicle-frame rig shows its yaws (to the cameras' 10° downward tilt, a few
    degrees).
    """
    import re

    import numpy as np

    from thermokit.camera import Rig
    from thermokit.geometry import invert_transform

    vehicle = panotherm_rig()  # ideal ring: yaws 0, 90, 180, -90
    ref = invert_transform(vehicle.rig_from_cam["cam0"])
    own = Rig(dict(vehicle.cameras), {c: ref @ p for c, p in vehicle.rig_from_cam.items()})
    for rig in (vehicle, own):
        out = runner.invoke(app, ["info", str(save(rig, tmp_path / "r.yaml"))]).output
        heads = [float(m) for m in re.findall(r"│\s*(-?\d+\.\d+)°\s*│", out)]
        assert len(heads) == 4, out
        np.testing.assert_allclose(sorted(np.abs(heads)), [0, 90, 90, 180], atol=3.0)  # tilt


def test_info_bad_file(tmp_path):
    (tmp_path / "bad.yaml").write_text("image_width: 3\n")
    result = runner.invoke(app, ["info", str(tmp_path / "bad.yaml")])
    assert result.exit_code != 0
    assert isinstance(result.exception, ThermokitIOError)
    assert "lacks" in str(result.exception)


def test_main_turns_errors_into_messages(tmp_path, capsys, monkeypatch):
    from thermokit.cli import main

    monkeypatch.setattr("sys.argv", ["thermokit", "info", str(tmp_path / "missing.yaml")])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 2
    assert "does not exist" in capsys.readouterr().err
