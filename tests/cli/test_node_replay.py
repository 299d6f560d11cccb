"""``thermokit node replay`` end to end on a small synthetic recording with a saved ground file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from tests.node.synth import ground_calibration, write_recording
from thermokit.cli import app

runner = CliRunner()
CHAIN = ["undistort", "stabilize", "foreground", {"blobs": {"min_area_px": 6}}, "refpoint",
         "ground", "temperature", "wgs84"]  # fmt: skip


@pytest.fixture(scope="module")
def rec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("cli") / "R"
    cam, wfc = write_recording(folder, 30)
    ground_calibration(cam, wfc).save(folder / "ground.yaml")
    return folder


def _config(tmp: Path, **over: object) -> Path:
    doc = {
        "ground": {"file": "ground.yaml"},
        "cameras": {"thermal": {"chain": CHAIN}},
        "rules": {"zones": [{"name": "lot", "polygon": [[10, -5], [20, -5], [20, 5], [10, 5]]}]},
        **over,
    }
    p = tmp / "node.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_node_replay_writes_its_files(rec: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = runner.invoke(
        app, ["node", "replay", str(rec), "--config", str(_config(tmp_path)), "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "frame sets" in res.output and "thermal" in res.output
    oois = [json.loads(s) for s in (out / "oois.jsonl").read_text().splitlines()]
    assert oois and all(o["class"] in ("person", "car", "debris", "unknown") for o in oois)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cameras"]["thermal"]["skipped"] == 1  # the frame of the wrong size
    events = [json.loads(s) for s in (out / "events.jsonl").read_text().splitlines()]
    assert [(e["type"], e["zone"]) for e in events] == [("arrive", "lot")]


def test_node_replay_errors(rec: Path, tmp_path: Path) -> None:
    res = runner.invoke(
        app,
        ["node", "replay", str(rec), "--config", str(tmp_path / "no.yaml"), "--out", str(tmp_path)],
    )
    assert res.exit_code != 0 and "not found" in str(res.exception)
    bad = _config(tmp_path, fusoin={})
    res = runner.invoke(
        app, ["node", "replay", str(rec), "--config", str(bad), "--out", str(tmp_path)]
    )
    assert "unknown key(s) 'fusoin'" in str(res.exception)
    survey = _config(tmp_path, ground={"survey": "survey"})
    res = runner.invoke(
        app, ["node", "replay", str(rec), "--config", str(survey), "--out", str(tmp_path)]
    )
    assert "no survey at" in str(res.exception) and "ground: {file: ground.yaml}" in str(
        res.exception
    )
    nofile = _config(tmp_path, ground={"file": "missing.yaml"})
    res = runner.invoke(
        app, ["node", "replay", str(rec), "--config", str(nofile), "--out", str(tmp_path)]
    )
    assert "run `thermokit calibrate ground`" in str(res.exception)
