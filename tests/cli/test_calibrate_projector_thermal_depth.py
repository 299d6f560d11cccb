"""``thermokit calibrate thermal-depth --method board`` on a simulated workcell recording."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.apps.sar import conftest as _sar_fixtures
from thermokit._errors import InvalidInputError
from thermokit.camera import load_transform
from thermokit.cli import app
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.io import Recording

runner = CliRunner()
workcell_recording = _sar_fixtures.workcell_recording  # the shared recording fixture


@pytest.mark.slow
def test_thermal_depth_board(tmp_path, workcell_recording) -> None:
    rec = Recording.open(workcell_recording)
    bulbs = rec.groundtruth.table("bulbs")
    assert bulbs is not None
    pts = np.c_[bulbs["x_m"], bulbs["y_m"], bulbs["z_m"]]
    lo, hi = pts.min(0) - 0.12, pts.max(0) + 0.12
    box = ",".join(f"{v:.3f}" for v in (*lo, *hi))
    out = tmp_path / "t.yaml"
    result = runner.invoke(app, ["calibrate", "thermal-depth", str(workcell_recording),
                                 "--method", "board", "--frames", "2", "--bbox", box,
                                 "-o", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "thermal_from_depth (board)" in result.output and "bulb RMS" in result.output
    assert "0 frames skipped" in result.output
    got = load_transform(out, "thermal_from_depth")
    rig = rec.groundtruth.rig
    assert rig is not None
    delta = got @ rig.rig_from_cam["thermal"]  # ≈ identity
    assert np.degrees(rotation_angle_rad(delta)) < 1.0
    assert np.linalg.norm(got[:3, 3] - invert_transform(rig.rig_from_cam["thermal"])[:3, 3]) < 0.02
    for args, match in ((["--bbox", "1,2,3"], "x0,y0,z0,x1,y1,z1"),
                        (["--method", "nope"], "'lines' and 'board'")):  # fmt: skip
        result = runner.invoke(app, ["calibrate", "thermal-depth", str(workcell_recording),
                                     "--method", "board", "-o", str(out), *args])  # fmt: skip
        assert isinstance(result.exception, InvalidInputError), result.output
        assert match in str(result.exception)
