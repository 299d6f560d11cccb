"""``thermokit node run``: the live node from the command line (real processes, small sizes)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

pytest.importorskip("zmq")

from tests.node.synth import Box, mast, render, texture
from thermokit.camera import save
from thermokit.cli._app import app
from thermokit.io import Recording
from thermokit.thermal import LinearRadiometry, ThermalFrame

ROOT = Path(__file__).resolve().parents[2]
N = 12
CHAIN = ["undistort", "stabilize", "foreground", {"blobs": {"min_area_px": 6}}, "refpoint"]


def _recording(folder: Path) -> Path:
    cam, wfc = mast((160, 120))
    rad = LinearRadiometry(gain_c_per_count=0.01, offset_c=-40.0)
    rng = np.random.default_rng(3)
    tex = texture(cam, rng)
    with Recording.create(folder, {"thermal": cam}, radiometry=rad) as rec:
        for k in range(N):
            boxes = [] if k < 3 else [Box(7.5 + 0.2 * k, 0.5, (0.5, 0.5, 1.8))]
            c = render(cam, wfc, boxes, rng, texture=tex)
            counts = np.clip((c + 40.0) / 0.01, 0, 65535).astype(np.uint16)
            rec.append(ThermalFrame(counts, rad, "thermal", k, 0.1 * k))
    (folder / "calibration").mkdir()
    save(cam, folder / "calibration" / "thermal.yaml")
    return folder


def _config(path: Path, **sections: object) -> Path:
    doc = {
        "node": {"id": "cli-node"},
        "cameras": {"thermal": {"chain": CHAIN}},
        "runtime": {"publish": "none", "heartbeat_s": 0.2},
        **sections,
    }
    path.write_text(yaml.safe_dump(doc))
    return path


def test_node_run_replays_the_configured_recording_and_reports_health(tmp_path: Path) -> None:
    rec = _recording(tmp_path / "R")
    cfg = _config(tmp_path / "node.yaml", sources={"kind": "recording", "recording": "R"})
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-c", "from thermokit.cli import main; main()", "node", "run",
         str(cfg), "--out", str(out), "--duration", "120"],
        capture_output=True, text=True, timeout=180, cwd=ROOT,
        env={"PYTHONPATH": f"{ROOT / 'src'}:{ROOT}", "PATH": "/usr/bin:/bin", "COLUMNS": "200"},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "stopped by sources ended" in proc.stdout
    assert "latency p50" in proc.stdout and "chain/thermal" in proc.stdout
    health = json.loads((out / "health.json").read_text())
    thermal = health["processes"]["chain/thermal"]
    assert thermal["frames_read"] == len(Recording.open(rec).index("thermal")[0]) == N
    assert thermal["frames_read"] == (
        thermal["frames_processed"] + thermal["frames_dropped"] + thermal["frames_bad"]
    )
    assert health["processes"]["fusion"]["frame_sets"] >= 1
    assert (out / "oois.jsonl").is_file() and (out / "events.jsonl").is_file()


def test_node_run_errors_say_what_to_do(tmp_path: Path) -> None:
    runner = CliRunner()
    cfg = _config(tmp_path / "node.yaml")
    r = runner.invoke(app, ["node", "run", str(cfg), "--out", str(tmp_path / "o")])
    assert r.exit_code != 0
    assert "no `sources:` section" in str(r.exception) and "--recording" in str(r.exception)
    r = runner.invoke(app, ["node", "run", str(cfg), "--duration", "0"])
    assert "--duration must be > 0" in str(r.exception)
    bad = _config(tmp_path / "bad.yaml", sources={"kind": "webcam"})
    r = runner.invoke(app, ["node", "run", str(bad)])
    assert "sources.kind must be one of recording, simulator, uvc" in str(r.exception)
    other = _config(
        tmp_path / "other.yaml",
        sources={"kind": "recording", "recording": "R", "cameras": ["hdr"]},
    )
    _recording(tmp_path / "R")
    r = runner.invoke(app, ["node", "run", str(other)])
    assert "has no camera ['hdr'] (it has thermal): fix sources.cameras" in str(r.exception)
