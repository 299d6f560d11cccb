"""``thermokit sar run`` / ``thermokit sar probe`` and ``thermokit sim workcell``."""

from __future__ import annotations

import numpy as np
from typer.testing import CliRunner

from tests.apps.sar import conftest as _sar_fixtures
from tests.apps.sar.conftest import write_config
from thermokit.apps.sar import ConfigError
from thermokit.cli import app
from thermokit.io import Recording

runner = CliRunner(env={"COLUMNS": "200"})
workcell_recording = _sar_fixtures.workcell_recording  # the shared recording fixture


def test_sar_run_and_probe(tmp_path, workcell_recording) -> None:
    cfg = write_config(tmp_path / "c.yaml", workcell_recording,
                       output={"folder": str(tmp_path / "o"), "png": True})  # fmt: skip
    result = runner.invoke(app, ["sar", "run", str(cfg), "--max-frames", "3"])
    assert result.exit_code == 0, result.output
    assert "SAR summary" in result.output and "3 projected" in result.output
    assert "Hz" in result.output and "latency" in result.output
    assert len(list((tmp_path / "o").glob("sar_*.png"))) == 3
    bulbs = Recording.open(workcell_recording).groundtruth.table("bulbs")
    assert bulbs is not None
    x, y, z = (float(bulbs[k][3]) for k in ("x_m", "y_m", "z_m"))
    poses = tmp_path / "poses.csv"
    poses.write_text(f"time_s,x_m,y_m,z_m\n0.1,{x},{y},{z}\n0.2,0,0,0.3\n")
    result = runner.invoke(app, ["sar", "probe", str(cfg), "--probe", str(poses)])
    assert result.exit_code == 0, result.output
    assert "°C" in result.output and "no data here" in result.output


def test_sar_errors(tmp_path, workcell_recording) -> None:
    cfg = write_config(tmp_path / "bad.yaml", workcell_recording, outputs={})
    result = runner.invoke(app, ["sar", "run", str(cfg)])
    assert isinstance(result.exception, ConfigError) and "did you mean 'output'" in str(
        result.exception
    )


def test_sim_workcell_cli(tmp_path) -> None:
    out = tmp_path / "wc"
    result = runner.invoke(
        app, ["sim", "workcell", "--out", str(out), "--duration", "0.1", "--projector-poses", "0"]
    )
    assert result.exit_code == 0, result.output
    assert "bulbs.csv" in result.output and "1 render process" in result.output
    rec = Recording.open(out)
    assert rec.kind("depth") == "depth"
    assert np.isfinite(next(rec.images("depth")).image).mean() > 0.9
