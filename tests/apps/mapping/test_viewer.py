"""The offline 3D viewer page: its data, and the page itself in headless Chromium."""

from __future__ import annotations

import base64
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.mapping.test_measure import plate
from thermokit import InvalidInputError
from thermokit.apps.mapping import viewer_html, write_viewer
from thermokit.mapping import Mesh


def _data(page: str) -> dict:
    return json.loads(re.search(r"const D = (\{.*?\});\n", page, re.S).group(1))  # type: ignore[union-attr]


def test_page_is_self_contained_and_carries_the_mesh() -> None:
    m = plate(n=8)
    page = viewer_html(m, title="plate <test>")
    assert "plate &lt;test&gt;" in page
    assert not re.search(r"(src|href)=['\"](?!data:)", page)  # nothing fetched
    d = _data(page)
    assert d["n_vertices"] == len(m) and d["n_triangles"] == len(m.triangles)
    pos = np.frombuffer(base64.b64decode(d["positions"]), np.float32).reshape(-1, 3)
    np.testing.assert_allclose(pos + np.array(d["centre"]), m.vertices_m, atol=1e-6)
    temp = np.frombuffer(base64.b64decode(d["temperature"]), np.float32)
    np.testing.assert_allclose(temp, m.properties["temperature"], atol=1e-5)
    assert set(d["colourings"]) == {"temperature", "intensity-hue", "highlight", "rgb"}


def test_large_meshes_are_decimated_for_the_page_only() -> None:
    m = plate(n=40)  # 3 200 triangles
    d = _data(viewer_html(m, max_triangles=500))
    assert d["n_triangles"] <= 500 and d["decimated_from"] == len(m.triangles)
    temp = np.frombuffer(base64.b64decode(d["temperature"]), np.float32)
    pos = np.frombuffer(base64.b64decode(d["positions"]), np.float32).reshape(-1, 3)
    x = pos[:, 0] + d["centre"][0]
    np.testing.assert_allclose(temp, 10 + 20 * x, atol=0.6)  # nearest kept vertex, 1/40 m grid
    with pytest.raises(InvalidInputError, match="no triangle"):
        viewer_html(Mesh(np.zeros((3, 3)), np.zeros((0, 3))))
    with pytest.raises(InvalidInputError, match="max_triangles"):
        viewer_html(m, max_triangles=0)


def _chromium() -> str:
    path = shutil.which("chromium")
    if path is None:
        pytest.skip("Debian's chromium is not installed (make test installs it)")
    pytest.importorskip("playwright.sync_api", reason="playwright (extra 'central') is missing")
    return path


def test_viewer_shows_the_model_and_reads_temperature_in_a_real_browser(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    exe = _chromium()
    page_path = write_viewer(plate(n=20), tmp_path / "viewer.html")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=exe,
            args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"],
        )
        try:
            page = browser.new_page(viewport={"width": 640, "height": 480})
            page.goto(page_path.resolve().as_uri())
            page.wait_for_function("window.thermokitReady !== undefined", timeout=15000)
            assert page.evaluate("window.thermokitReady") == "ok"
            shot = tmp_path / "shot.png"
            page.screenshot(path=str(shot))
            import cv2

            img = cv2.imread(str(shot))[:, :, ::-1].astype(int)
            background = np.array([27, 29, 34])  # the page's clear colour
            centre = img[160:320, 220:420]
            drawn = np.abs(centre - background).sum(axis=2) > 30
            assert drawn.mean() > 0.9  # the plate fills the middle of the view
            # a click reads the temperature of the point hit: 10 + 20·x of that point
            hit = page.evaluate("window.thermokitPick(320, 240)")
            assert hit is not None
            assert hit["t"] == pytest.approx(10 + 20 * hit["world"][0], abs=0.01)
            assert hit["world"][2] == pytest.approx(2.0, abs=1e-4)  # on the plate
            second = page.evaluate("window.thermokitPick(400, 240)")
            text = page.evaluate("window.thermokitReadout")
            dist = float(re.search(r"distance ([0-9.]+) m", text).group(1))  # type: ignore[union-attr]
            a, b = np.array(hit["world"]), np.array(second["world"])
            assert dist == pytest.approx(float(np.linalg.norm(a - b)), abs=1e-3)
            # the RGB colouring is a different picture
            page.evaluate("window.thermokitSetMode('rgb')")
            page.screenshot(path=str(tmp_path / "rgb.png"))
            rgb = cv2.imread(str(tmp_path / "rgb.png"))[:, :, ::-1].astype(int)
            assert np.abs(rgb[160:320, 220:420] - centre).mean() > 10
        finally:
            browser.close()
