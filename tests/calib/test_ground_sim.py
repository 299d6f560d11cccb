"""Ground calibration on the simulator's parking survey (slow: renders the lot).

The default suite covers the same behaviour on the drawn survey (test_ground.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.tolerances import GROUND_LOO_MEDIAN_M, GROUND_TRUTH_M
from thermokit.calib import calibrate_ground
from thermokit.cli._app import app
from thermokit.sim._parking_scene import head_from_cam, world_from_head_nominal


@pytest.mark.slow
def test_sim_parking_survey_every_camera(tmp_path: Path):
    rec = tmp_path / "R"
    res = CliRunner().invoke(app, ["sim", "parking", "--out", str(rec), "--seed", "5",
                                   "--duration", "0.3", "--color-scale", "0.25"])  # fmt: skip
    assert res.exit_code == 0, res.output
    gc = calibrate_ground(rec / "survey", ["thermal", "hdr", "color"], skip_bad_planes=True)
    assert set(gc.planes("thermal")) == {"lot", "ramp", "pavement"}
    for cid in gc.cameras:
        cam_from_site = np.linalg.inv(world_from_head_nominal() @ head_from_cam(cid))
        for name in gc.planes(cid):
            p = gc.plane(cid, name)
            if cid == "thermal":
                assert p.points_used >= 6
                assert p.loo_median_m < GROUND_LOO_MEDIAN_M
            pc = p.xyz_m @ cam_from_site[:3, :3].T + cam_from_site[:3, 3]
            uv = ((pc / pc[:, 2:3]) @ gc.camera(cid).K.T)[:, :2]
            xyz, _ = gc.image_to_site(cid, uv)
            assert np.nanmedian(np.linalg.norm(xyz - p.xyz_m, axis=1)) < GROUND_TRUTH_M, (cid, name)
