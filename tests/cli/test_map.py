from __future__ import annotations

import json
from pathlib import Path

import typer
from typer.testing import CliRunner

from tests.mapping import _synth
from thermokit import InvalidInputError, ThermokitError
from thermokit.cli._map import register
from thermokit.mapping import read_ply


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)
    app.command("noop")(lambda: None)  # keep "map" a sub-command, as in the real app
    return app


def _run(*args: object) -> object:
    return CliRunner().invoke(_app(), ["map", *[str(a) for a in args]])


def test_map_a_recording(tmp_path: Path) -> None:
    _synth.write_recording(
        tmp_path / "rec", n_depth=5, size_wh=(160, 120), thermal_wh=(64, 48), nuc_every=2
    )
    res = _run(
        tmp_path / "rec",
        "-o",
        tmp_path / "out",
        "--tracking",
        "frame-to-frame",
        "--method",
        "point-to-plane",
        "--voxel-size",
        "0.03",
        "--max-triangles",
        "5000",
    )
    assert res.exit_code == 0, res.output
    assert "ATE RMSE vs reference" in res.output and "thermal frames used" in res.output
    assert "nuc" in res.output
    _, _, props = read_ply(tmp_path / "out" / "mesh.ply")
    assert "temperature" in props
    for name in ("viewer.html", "render_highlight.png", "render.png", "report.html"):
        assert (tmp_path / "out" / name).is_file(), name
    assert "viewer.html" in (tmp_path / "out" / "report.html").read_text()
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["thermal"]["skipped"]["nuc"] >= 1


def test_bad_options_and_input(tmp_path: Path) -> None:
    res = _run(tmp_path, "-o", tmp_path / "out")
    assert isinstance(res.exception, ThermokitError) and "no RGB-D layout" in str(res.exception)
    _synth.write_redwood(tmp_path / "rw", n=2, size_wh=(32, 24))
    res = _run(tmp_path / "rw", "-o", tmp_path / "out", "--tracking", "slam")
    assert isinstance(res.exception, InvalidInputError) and "frame-to-model" in str(res.exception)
    res = _run(tmp_path / "rw", "-o", tmp_path / "out", "--pose-method", "cubic")
    assert isinstance(res.exception, InvalidInputError) and "spline" in str(res.exception)
