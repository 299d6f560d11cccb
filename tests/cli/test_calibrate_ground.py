"""``thermokit calibrate ground`` on a drawn survey."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.calib._ground_drawn import mast, write_survey
from thermokit.calib import GroundCalibration
from thermokit.cli._app import app


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    f = tmp_path_factory.mktemp("cli_ground") / "survey"
    write_survey(f, [mast("thermal", "thermal", (320, 240), 50.0, 0.0)],
                 np.random.default_rng(8), per_plane=6)  # fmt: skip
    return f


def test_calibrate_ground_writes_yaml_and_picture(folder: Path, tmp_path: Path):
    out = tmp_path / "ground.yaml"
    res = CliRunner().invoke(app, ["calibrate", "ground", str(folder), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "LOO median" in res.output and "lot" in res.output
    gc = GroundCalibration.load(out)
    assert set(gc.planes("thermal")) == {"pavement", "lot", "ramp"}
    assert (tmp_path / "ground_thermal.png").stat().st_size > 10_000


def test_calibrate_ground_bad_input(folder: Path, tmp_path: Path):
    runner = CliRunner()
    res = runner.invoke(app, ["calibrate", "ground", str(folder), "-o", str(tmp_path / "g.yaml"),
                              "--points", str(tmp_path / "none.csv")])  # fmt: skip
    assert res.exit_code != 0 and "--points" in str(res.exception)
    res = runner.invoke(app, ["calibrate", "ground", str(folder), "-o", str(tmp_path / "g.yaml"),
                              "--range", "10", "5"])  # fmt: skip
    assert res.exit_code != 0 and "--range" in str(res.exception)
