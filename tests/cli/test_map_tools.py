"""``thermokit map render | measure | view`` on a mesh; ``map SOURCE`` is ``map build``."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import typer
from typer.testing import CliRunner

from tests.mapping.test_measure import plate
from thermokit import InvalidInputError, ThermokitIOError
from thermokit.cli._map import register
from thermokit.io import write_ply


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)
    app.command("noop")(lambda: None)
    return app


def _run(*args: object):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(_app(), ["map", *[str(a) for a in args]])


def _mesh(tmp_path: Path) -> Path:
    m = plate(n=10)
    rgb = np.full((len(m), 3), 100, np.uint8)
    return write_ply(tmp_path / "mesh.ply", m.vertices_m, m.triangles, colours_rgb=rgb,
                     properties=m.properties)  # fmt: skip


def test_render_modes_write_pictures(tmp_path: Path) -> None:
    mesh = _mesh(tmp_path)
    pics = {}
    for mode in ("intensity-hue", "highlight", "temperature", "rgb"):
        res = _run("render", mesh, "-o", tmp_path / f"{mode}.png", "--mode", mode,
                   "--size", 160, 120)  # fmt: skip
        assert res.exit_code == 0, (res.output, res.exception)
        pics[mode] = cv2.imread(str(tmp_path / f"{mode}.png"))
        assert pics[mode] is not None
    assert pics["rgb"].shape[:2] == (120, 160)  # no colour bar without temperature
    assert pics["temperature"].shape[1] > 160  # the colour bar is added beside it
    assert not np.array_equal(pics["temperature"], pics["intensity-hue"])
    res = _run("render", mesh, "-o", tmp_path / "x.png", "--mode", "infrared")
    assert isinstance(res.exception, InvalidInputError) and "--mode" in str(res.exception)
    res = _run("render", mesh, "-o", tmp_path / "x.png", "--target", 0, 0, 0)
    assert isinstance(res.exception, InvalidInputError) and "--eye" in str(res.exception)
    res = _run("render", tmp_path / "missing.ply", "-o", tmp_path / "x.png")
    assert isinstance(res.exception, ThermokitIOError)


def test_measure_prints_json_against_analytic_values(tmp_path: Path) -> None:
    mesh = _mesh(tmp_path)
    res = _run("measure", mesh, "--above", 20, "--box", 0, 0, 1, 1, 1, 3,
               "--distance", 0, 0, 2, 1, 0, 2, "--json")  # fmt: skip
    assert res.exit_code == 0, (res.output, res.exception)
    out = json.loads(res.output)
    # the PLY holds float32: 1e-5 tolerances
    assert abs(out["area"]["area_m2"] - 0.5) < 1e-5  # 10 + 20x > 20 on half the plate
    assert abs(out["region"]["mean_c"] - 20.0) < 1e-5
    assert abs(out["distance"]["distance_m"] - 1.0) < 1e-5
    res = _run("measure", mesh, "--below", 15)
    assert res.exit_code == 0 and "below 15.0 °C" in res.output
    res = _run("measure", mesh, "--distance", 0, 0, 0, 1, 0, 0)
    assert isinstance(res.exception, InvalidInputError) and "--no-snap" in str(res.exception)


def test_view_writes_the_page(tmp_path: Path) -> None:
    res = _run("view", _mesh(tmp_path), "-o", tmp_path / "v" / "viewer.html")
    assert res.exit_code == 0, (res.output, res.exception)
    assert "thermokitReady" in (tmp_path / "v" / "viewer.html").read_text()


def test_map_without_a_sub_command_builds(tmp_path: Path) -> None:
    res = _run(tmp_path, "-o", tmp_path / "out")  # no layout: the build command's own error
    assert "no RGB-D layout" in str(res.exception)
