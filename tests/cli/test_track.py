"""``thermokit track`` and ``thermokit eval mot``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from thermokit import ThermokitError, ThermokitIOError
from thermokit.cli._track import register
from thermokit.detect import read_mot


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)
    return app


def _synthetic_gt(path: Path, frames: int = 20) -> None:
    """Two people walking in opposite directions, MOTChallenge ground-truth layout."""
    lines = []
    for f in range(1, frames + 1):
        lines.append(f"{f},1,{10 + 5 * f},50,30,80,1,-1,-1,-1")
        lines.append(f"{f},2,{400 - 5 * f},60,30,80,1,-1,-1,-1")
    path.write_text("\n".join(lines) + "\n")


def test_track_then_eval_on_a_synthetic_sequence(tmp_path: Path) -> None:
    gt = tmp_path / "gt.txt"
    _synthetic_gt(gt)
    det = tmp_path / "det.txt"
    # the detections are the ground truth boxes without ids, score 0.9
    det.write_text(
        "".join(
            ",".join([p[0], "-1", *p[2:6], "0.9", "-1", "-1", "-1"]) + "\n"
            for p in (line.split(",") for line in gt.read_text().splitlines())
        )
    )
    pred = tmp_path / "out" / "pred.txt"
    runner = CliRunner()
    res = runner.invoke(_app(), ["track", "--det", str(det), "-o", str(pred), "--frame-rate", "25"])
    assert res.exit_code == 0, res.output
    assert "2 tracks, 40 boxes written" in res.output
    frames = read_mot(pred)
    assert sorted({int(i) for d in frames.values() for i in d.tracker_id}) == [1, 2]

    res = runner.invoke(_app(), ["eval", "mot", str(gt), str(pred), "--json"])
    assert res.exit_code == 0, res.output
    metrics = json.loads(res.stdout)
    assert metrics["MOTA"] == pytest.approx(100.0)
    assert metrics["IDSW"] == 0 and metrics["num_frames"] == 20

    res = runner.invoke(_app(), ["eval", "mot", str(gt), str(pred)])
    assert res.exit_code == 0
    assert "MOTA" in res.stdout and "100.00" in res.stdout


def test_malformed_lines_are_reported(tmp_path: Path) -> None:
    det = tmp_path / "det.txt"
    det.write_text("1,-1,0,0,10,20,0.9,-1,-1,-1\nbroken line\n2,-1,0,0,0,20,0.9,-1,-1,-1\n")
    res = CliRunner().invoke(_app(), ["track", "--det", str(det), "-o", str(tmp_path / "p.txt")])
    assert res.exit_code == 0
    assert "1 malformed skipped" in res.output and "1 nonpositive size skipped" in res.output


def test_unusable_file_is_a_thermokit_error(tmp_path: Path) -> None:
    det = tmp_path / "det.txt"
    det.write_text("nothing here\n")
    res = CliRunner().invoke(_app(), ["track", "--det", str(det), "-o", str(tmp_path / "p.txt")])
    assert res.exit_code != 0
    assert isinstance(res.exception, ThermokitIOError)
    assert "no usable MOTChallenge line" in str(res.exception)


def test_commands_are_registered_in_the_application() -> None:
    from thermokit.cli import app

    res = CliRunner().invoke(app, ["eval", "mot", "--help"])
    assert res.exit_code == 0 and "GT" in res.stdout
    res = CliRunner().invoke(app, ["track", "--help"])
    assert res.exit_code == 0 and "--frame-rate" in res.stdout


def test_real_sequence_through_the_cli(shared_data: Path, tmp_path: Path) -> None:
    seq = shared_data / "mot15" / "TUD-Stadtmitte"
    pred = tmp_path / "pred.txt"
    runner = CliRunner()
    args = ["track", "--det", str(seq / "det.txt"), "-o", str(pred), "--frame-rate", "25"]
    assert runner.invoke(_app(), args).exit_code == 0
    res = runner.invoke(_app(), ["eval", "mot", str(seq / "gt.txt"), str(pred), "--json"])
    metrics = json.loads(res.stdout)
    assert metrics["num_frames"] == 179
    assert metrics["MOTA"] >= 70.6  # SORT-level on these detections, library defaults
    assert np.isfinite(metrics["HOTA"])


def test_eval_ignore_regions_classes_and_zero_marked(tmp_path: Path) -> None:
    gt = tmp_path / "gt.txt"  # MOT16+ layout: class in column 8; id 2 is conf 0, id 3 class 7
    gt.write_text(
        "".join(
            f"{f},1,0,0,10,20,1,1,1\n{f},2,50,0,10,20,0,1,1\n{f},3,200,0,10,20,1,7,1\n"
            for f in (1, 2)
        )
    )
    pred = tmp_path / "pred.txt"  # a box on each gt row, and one inside a DontCare region
    pred.write_text(
        "".join(
            f"{f},7,0,0,10,20,1,-1,-1,-1\n{f},8,50,0,10,20,1,-1,-1,-1\n"
            f"{f},9,200,0,10,20,1,-1,-1,-1\n{f},10,100,100,10,20,1,-1,-1,-1\n"
            for f in (1, 2)
        )
    )
    dontcare = tmp_path / "dontcare.txt"
    dontcare.write_text("1,-1,95,95,35,35,1,-1,-1,-1\n2,-1,95,95,35,35,1,-1,-1,-1\n")
    runner = CliRunner()

    def run(*extra: str) -> dict:
        res = runner.invoke(_app(), ["eval", "mot", str(gt), str(pred), "--json", *extra])
        assert res.exit_code == 0, res.output
        return json.loads(res.stdout)

    plain = run()  # the conf-0 box is ignored, class 7 counts, the DontCare box is an FP
    assert (plain["FP"], plain["TP"], plain["pred_removed"], plain["gt_ignored"]) == (2, 4, 2, 2)
    every = run("--classes", "1", "--ignore", str(dontcare))
    assert (every["FP"], every["TP"], every["FN"], every["MOTA"]) == (0, 2, 0, 100.0)
    assert (every["pred_removed_zero_marked"], every["pred_removed_class"]) == (2, 2)
    assert (every["pred_removed_dontcare"], every["gt_ignored_class"]) == (2, 2)
    assert {"HOTA", "MOTA", "MOTP", "IDF1", "IDSW", "FP", "FN", "num_frames"} <= set(every)
    old = run("--zero-marked", "drop")
    assert (old["FP"], old["pred_removed"]) == (4, 0)
    res = runner.invoke(_app(), ["eval", "mot", str(gt), str(pred), "--ignore", str(dontcare)])
    assert res.exit_code == 0 and "pred_removed" in res.stdout and "gt_ignored" in res.stdout


def test_eval_bad_options_are_thermokit_errors(tmp_path: Path) -> None:
    gt = tmp_path / "gt.txt"
    _synthetic_gt(gt, frames=3)
    bad = tmp_path / "dontcare.txt"
    bad.write_text("1,-1,0,0,10,10,1\nnot a box\n")
    runner = CliRunner()
    base = ["eval", "mot", str(gt), str(gt), "--json"]
    for extra, match in (
        (["--ignore", str(bad)], "ignore-region file"),
        (["--classes", "1,x"], "--classes takes integers"),
        (["--classes", "1"], "needs ground-truth class ids"),  # MOT15 layout: column 8 is -1
        (["--zero-marked", "count"], "--zero-marked is"),
    ):
        res = runner.invoke(_app(), base + extra)
        assert res.exit_code != 0
        assert isinstance(res.exception, ThermokitError), res.output
        assert match in str(res.exception)
