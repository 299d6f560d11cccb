"""``thermokit demo``: options, the printed summary, errors.

The demo itself runs end to end in ``tests/apps/panotherm/demo/test_demo.py`` (small) and in the
slow case here (the ``make demo`` settings through the command line).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from thermokit.apps.panotherm import PipelineStats
from thermokit.apps.panotherm.demo import DemoResult, DemoSettings
from thermokit.cli import _demo as demo_cli
from thermokit.sources import SyncStats
from thermokit.viz import PanoThermPictures

WIDE = {"COLUMNS": "200"}


def _app() -> typer.Typer:
    app = typer.Typer()
    demo_cli.register(app)

    @app.command("noop")
    def noop() -> None:  # a second command keeps typer from flattening the app
        """Unused."""

    return app


def _result(out: Path, settings: DemoSettings) -> DemoResult:
    cams = ("cam0", "cam1")
    zero = dict.fromkeys(cams, 0)
    stats = PipelineStats(10, cams, zero, zero, zero, 30, 3, 1, 1,
                          {"stitch": 0.01, "detect": 0.01})  # fmt: skip
    sync = SyncStats(cams, 10, dict.fromkeys(cams, 10), zero, zero, zero, zero, zero, zero, (),
                     zero, 0.01, 0.02)  # fmt: skip
    return DemoResult(
        out=out,
        files={"report": out / "report.html", "panorama_mp4": out / "panorama.mp4"},
        calibration={"model": "radtan5", "rig_rms_px": 0.123,
                     "intrinsics": [{"camera": "cam1", "rms_px": 0.0876}]},
        registration={"max_translation_error_mm": 4.2, "max_rotation_error_deg": 0.11},
        tracking={"IDF1": 81.5, "HOTA": 55.5, "MOTA": 70.0, "seam_crossings": 2,
                  "seam_id_switches": 0,
                  "localization": {"n": 99, "median_pct": 3.3, "p90_pct": 12.0}},
        pipeline=stats, sync=sync,
        rates={"pipeline_sets_per_s": 250.0, "with_video_sets_per_s": 70.0},
        stage_seconds={}, events=[{"kind": "enter"}, {"kind": "leave"}],
        wall_s=float(settings.duration_s),
    )  # fmt: skip


def test_the_options_reach_the_demo_and_the_summary_is_printed(monkeypatch, tmp_path) -> None:
    seen = {}

    def fake_run_demo(out, settings, *, progress=None, pictures=None):
        seen["out"], seen["settings"], seen["pictures"] = Path(out), settings, pictures
        progress("simulate drive", 1, 2)
        return _result(Path(out), settings)

    monkeypatch.setattr(demo_cli, "run_demo", fake_run_demo)
    args = ["demo", "--out", str(tmp_path / "d"), "--seed", "3", "--duration", "5",
            "--views", "7", "--overlap-views", "4"]  # fmt: skip
    res = CliRunner().invoke(_app(), args, env=WIDE, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert seen["out"] == tmp_path / "d"
    assert seen["settings"] == DemoSettings(seed=3, views=7, overlap_views=4, duration_s=5.0)
    assert seen["pictures"] is PanoThermPictures  # the CLI injects the videos' renderer
    for text in ("0.088 px", "cam1", "0.123 px", "4.2 mm, 0.11°", "3.3 % (p90 12 %)",
                 "81.5 / 55.5 / 70.0", "2 (0 switched)", "250 sets/s", "70 sets/s",
                 "report.html", "Frame synchronisation"):  # fmt: skip
        assert text in res.output, text


def test_bad_options_fail_before_any_work(tmp_path) -> None:
    res = CliRunner().invoke(_app(), ["demo", "--out", str(tmp_path / "d"), "--views", "2"])
    assert res.exit_code != 0 and "views must be an int >= 6" in str(res.exception)
    assert not (tmp_path / "d").exists()


@pytest.mark.slow
def test_make_demo_settings_end_to_end(tmp_path) -> None:
    """What ``make demo`` runs (≈ 2–3 minutes on 2 cores)."""
    res = CliRunner().invoke(_app(), ["demo", "--out", str(tmp_path / "demo_out")], env=WIDE,
                             catch_exceptions=False)  # fmt: skip
    assert res.exit_code == 0, res.output
    assert (tmp_path / "demo_out" / "report.html").is_file()
    assert "IDF1 / HOTA / MOTA" in res.output
