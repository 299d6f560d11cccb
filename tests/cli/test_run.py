"""``thermokit run CONFIG.yaml``: outputs, summary, and every bad input refused up front."""

from __future__ import annotations

import csv
import importlib.util
import logging
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import typer
import yaml
from typer.testing import CliRunner

from thermokit import ThermokitError, ThermokitIOError
from thermokit.apps.panotherm import ConfigError, PanoThermRun, load_config
from thermokit.camera import PinholeCamera, Rig, load, save
from thermokit.cli._run import register
from thermokit.sim import simulate
from thermokit.viz import PanoThermPictures

WIDE = {"COLUMNS": "200"}  # rich wraps table cells in an 80-column terminal


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)

    @app.command("noop")
    def noop() -> None:  # a second command keeps typer from flattening the app
        """Unused."""

    return app


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("run") / "rec"
    simulate("blindspot", folder, seed=1, duration_s=0.6)
    return folder


def _config(tmp_path: Path, recording: Path, **overrides) -> Path:
    doc = {
        "sources": {"recording": {"folder": str(recording)}},
        "rig": str(recording / "groundtruth" / "rig.yaml"),
        "registration": str(recording / "groundtruth" / "registration.yaml"),
        "panorama": {"width": 776, "rows": 189},
        "outputs": {
            "folder": "out",
            "tracks_csv": True,
            "tracks_jsonl": True,
            "mot": True,
            "panorama_mp4": True,
            "radar_mp4": True,
        },
    }
    doc.update(overrides)
    path = tmp_path / "panotherm.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _prepared(cfg: Path, **kwargs) -> PanoThermRun:
    """A run as ``thermokit run`` builds it: the CLI injects the picture outputs."""
    return PanoThermRun(load_config(cfg), pictures=PanoThermPictures, **kwargs)


def test_run_writes_the_outputs_and_prints_the_tables(recording, tmp_path) -> None:
    cfg = _config(tmp_path, recording)
    logger = logging.getLogger("thermokit")
    level, handlers = logger.level, list(logger.handlers)
    res = CliRunner().invoke(_app(), ["run", str(cfg)], catch_exceptions=False, env=WIDE)
    assert res.exit_code == 0, res.output
    assert (logger.level, logger.handlers) == (level, handlers)  # the caller's logging as it was
    out = tmp_path / "out"
    for name in ("tracks.csv", "tracks.jsonl", "tracks_mot.txt", "panorama.mp4", "radar.mp4",
                 "events.csv"):  # fmt: skip
        assert (out / name).is_file(), name
    for title in ("Frame synchronisation", "PanoTherm pipeline", "Run summary", "zone alerts"):
        assert title in res.output
    rows = list(csv.DictReader((out / "tracks.csv").open()))
    assert rows and {"x_m", "y_m", "distance_m", "heading_rad", "fallback_height"} <= set(rows[0])
    sets = {int(r["frame_set"]) for r in rows}
    assert len(sets) >= 10  # 0.6 s at 27 Hz, people tracked from the second set on


def test_max_sets_stops_early(recording, tmp_path) -> None:
    summary = _prepared(_config(tmp_path, recording)).run(max_sets=4)
    assert summary.pipeline.frame_sets == 4
    assert summary.sync.frame_sets >= 4


def test_an_unreadable_frame_is_skipped_and_counted(recording, tmp_path) -> None:
    copy = tmp_path / "rec"
    shutil.copytree(recording, copy)
    victim = sorted((copy / "frames" / "cam1").glob("*.png"))[5]
    victim.write_bytes(victim.read_bytes()[:100])  # a truncated PNG
    cfg = _config(tmp_path, copy)
    summary = _prepared(cfg).run()
    assert [Path(f).name for f, _ in summary.unreadable_frames] == [victim.name]
    intact = tmp_path / "intact"
    intact.mkdir()
    full = _prepared(_config(intact, recording)).run()
    assert summary.pipeline.frame_sets == full.pipeline.frame_sets  # the run went on
    res = CliRunner().invoke(_app(), ["run", str(cfg)], catch_exceptions=False, env=WIDE)
    assert res.exit_code == 0 and "unreadable frames" in res.output and "1 skipped" in res.output


def _refused(cfg: Path, error: type[Exception], match: str, out: Path) -> None:
    with pytest.raises(error, match=match):
        _prepared(cfg)
    assert not out.exists()  # refused before any work (no output folder)


def test_unknown_key_and_missing_files_are_refused(recording, tmp_path) -> None:
    out = tmp_path / "out"
    _refused(_config(tmp_path, recording, tracker={"kind": "bytetrack", "params": {"buffer": 3}}),
             ConfigError, r"unknown key 'buffer'.*did you mean 'track_buffer'", out)  # fmt: skip
    _refused(_config(tmp_path, recording, rig=str(tmp_path / "nowhere.yaml")),
             ThermokitIOError, "does not exist", out)  # fmt: skip
    _refused(_config(tmp_path, recording, sources={"recording": {"folder": "missing_rec"}}),
             ThermokitIOError, "does not exist", out)  # fmt: skip


def test_cameras_that_do_not_match_the_rig_are_refused(recording, tmp_path) -> None:
    rig = load(recording / "groundtruth" / "rig.yaml")
    three = Rig({c: rig[c] for c in rig.names[:3]}, {c: rig.rig_from_cam[c] for c in rig.names[:3]})
    save(three, tmp_path / "three.yaml")
    _refused(_config(tmp_path, recording, rig=str(tmp_path / "three.yaml")), ThermokitError,
             r"camera\(s\) \[.cam3.\] that are not in the rig \(cam0, cam1, cam2\): is the rig",
             tmp_path / "out")  # fmt: skip
    half = np.diag([0.5, 0.5, 1.0])
    small = Rig(
        {c: PinholeCamera(half @ rig[c].K, (160, 120), rig[c].distortion) for c in rig.names},
        dict(rig.rig_from_cam),
    )
    save(small, tmp_path / "small.yaml")
    _refused(_config(tmp_path, recording, rig=str(tmp_path / "small.yaml")), ThermokitError,
             "delivers 320×240 frames but the rig camera is 160×120", tmp_path / "out")  # fmt: skip


def test_a_uvc_device_that_is_not_there_is_refused(recording, tmp_path) -> None:
    cfg = _config(tmp_path, recording, sources={"uvc": {"devices": {"cam0": "/dev/video_nope"}}})
    _refused(cfg, ThermokitIOError, "does not exist", tmp_path / "out")


def test_video_outputs_without_a_picture_renderer_are_refused_up_front(recording, tmp_path) -> None:
    # the app never imports viz: a caller that enables videos must inject the renderer
    with pytest.raises(ThermokitError, match=r"panorama_mp4, radar_mp4 need a picture renderer.*"
                       r"pictures=thermokit\.viz\.PanoThermPictures"):  # fmt: skip
        PanoThermRun(load_config(_config(tmp_path, recording)))
    assert not (tmp_path / "out").exists()
    tables_only = {"folder": "out", "tracks_csv": True}
    summary = PanoThermRun(load_config(_config(tmp_path, recording, outputs=tables_only))).run(
        max_sets=2
    )
    assert set(summary.written) == {"tracks_csv", "events"}


def test_rerun_output_or_a_clear_error_up_front(recording, tmp_path) -> None:
    cfg = _config(tmp_path, recording)
    rrd = tmp_path / "run.rrd"
    if importlib.util.find_spec("rerun") is None:  # the optional extra 'viz'
        _refused_rerun = pytest.raises(ThermokitError, match=r"rerun-sdk.*thermokit\[viz\]")
        with _refused_rerun:
            _prepared(cfg, rerun=rrd)
        assert not (tmp_path / "out").exists() and not rrd.exists()
    else:
        summary = _prepared(cfg, rerun=rrd).run(max_sets=3)
        assert summary.written["rerun"] == rrd and rrd.stat().st_size > 0


def test_errors_exit_with_code_2_and_a_message(recording, tmp_path, monkeypatch, capsys) -> None:
    from thermokit.cli import _app as app_module

    cfg = _config(tmp_path, recording, sync={"rate": 27})
    monkeypatch.setattr(sys, "argv", ["thermokit", "run", str(cfg)])
    with pytest.raises(SystemExit) as exc:
        app_module.main()
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "unknown key 'rate'" in err and "rate_hz" in err
