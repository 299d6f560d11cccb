"""``thermokit sim room`` through typer's CliRunner: flags, summary, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from thermokit import InvalidInputError
from thermokit.cli import app
from thermokit.io import Recording

runner = CliRunner(env={"COLUMNS": "200"})


def test_sim_room_dark_timecal(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    result = runner.invoke(app, ["sim", "room", "--out", str(out), "--duration", "0.1",
                                 "--seed", "2", "--variant", "timecal", "--dark",
                                 "--workers", "1"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "camera frames/s" in result.output and "scene.ply" in result.output
    assert "target_track.csv" in result.output
    rec = Recording.open(out)
    meta = rec.metadata
    assert meta["seed"] == 2 and meta["variant"] == "timecal" and meta["dark"] is True
    rgb = [f.image for f in rec.images("rgb")]
    # dark: near black, except the glowing lamp ball
    assert np.median(rgb[-1]) < 15 and rgb[-1].max() > 200


def test_sim_room_errors(tmp_path: Path) -> None:
    result = runner.invoke(app, ["sim", "room", "--out", str(tmp_path / "a"), "--duration", "-2"])
    assert isinstance(result.exception, InvalidInputError)
    assert "duration must be > 0" in str(result.exception)
    result = runner.invoke(app, ["sim", "room", "--out", str(tmp_path / "b"), "--variant", "x"])
    assert isinstance(result.exception, InvalidInputError)
    assert "--variant walk | timecal" in str(result.exception)
    result = runner.invoke(app, ["sim", "parking", "--out", str(tmp_path / "c"), "--dark"])
    assert isinstance(result.exception, InvalidInputError)
    assert "room scenario only" in str(result.exception)
    result = runner.invoke(app, ["sim", "moon", "--out", str(tmp_path / "d")])
    assert "room" in str(result.exception)
