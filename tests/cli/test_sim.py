"""``thermokit sim`` and ``thermokit demo`` through typer's CliRunner."""

from __future__ import annotations

from typer.testing import CliRunner

from thermokit import InvalidInputError, ThermokitIOError
from thermokit.cli import app
from thermokit.io import Recording

runner = CliRunner(env={"COLUMNS": "200"})


def test_sim_writes_a_recording(tmp_path) -> None:
    out = tmp_path / "rec"
    result = runner.invoke(app, ["sim", "parking", "--out", str(out), "--duration", "0.1",
                                 "--workers", "1", "--seed", "5",
                                 "--color-scale", "0.125"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "frames" in result.output and "tracks.csv" in result.output
    rec = Recording.open(out)
    assert rec.metadata["seed"] == 5 and len(rec) > 0


def test_sim_calibration_with_board(tmp_path) -> None:
    out = tmp_path / "cal"
    result = runner.invoke(app, ["sim", "calibration", "--out", str(out), "--board",
                                 "circles:5x6:50mm", "--views", "1"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert Recording.open(out).metadata["board"] == "circles:5x6:50mm"


def test_sim_errors(tmp_path) -> None:
    result = runner.invoke(app, ["sim", "moon", "--out", str(tmp_path / "m")])
    assert isinstance(result.exception, InvalidInputError)
    assert "unknown scenario 'moon'" in str(result.exception)
    result = runner.invoke(app, ["sim", "calibration", "--out", str(tmp_path / "c"),
                                 "--board", "chess:9x6"])  # fmt: skip
    assert isinstance(result.exception, InvalidInputError) and "e.g." in str(result.exception)
    result = runner.invoke(app, ["sim", "blindspot", "--out", str(tmp_path / "b"),
                                 "--duration", "0"])  # fmt: skip
    assert isinstance(result.exception, InvalidInputError)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "f").write_text("x")
    result = runner.invoke(app, ["sim", "blindspot", "--out", str(tmp_path / "full"),
                                 "--duration", "0.1"])  # fmt: skip
    assert isinstance(result.exception, ThermokitIOError)
    assert "--overwrite" in str(result.exception)
    result = runner.invoke(app, ["sim", "blindspot", "--out", str(tmp_path / "full"),
                                 "--duration", "0.1", "--overwrite"])  # fmt: skip
    assert result.exit_code == 0, result.output
