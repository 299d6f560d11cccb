"""``run_demo``: a tiny end-to-end run (few calibration views, a 1.5 s drive)."""

from __future__ import annotations

import csv
import re

import cv2
import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.apps.panotherm import load_config, run_config
from thermokit.apps.panotherm.demo import DemoSettings, run_demo
from thermokit.camera import Rig, load, load_transform
from thermokit.io import Recording
from thermokit.viz import PanoThermPictures

TINY = DemoSettings(seed=0, views=8, overlap_views=6, duration_s=1.5)


def _frames_in(path) -> int:
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


def test_tiny_demo_end_to_end(tmp_path) -> None:
    """One run, many checks (a module fixture would run once per xdist worker)."""
    out = tmp_path / "demo_out"
    stages: set[str] = set()
    result = run_demo(
        out,
        TINY,
        progress=lambda stage, done, total: stages.add(stage),
        pictures=PanoThermPictures,  # what `thermokit demo` injects (apps never import viz)
    )
    # every step reported progress and every file is there
    assert {"simulate drive", "simulate calibration", "detect boards", "calibrate",
            "register", "pipeline"} <= stages  # fmt: skip
    for name in ("report.html", "panorama.mp4", "radar.mp4", "tracks.csv", "tracks_mot.txt",
                 "events.csv", "panotherm.yaml"):  # fmt: skip
        assert (out / name).is_file(), name
    sets = result.pipeline.frame_sets
    assert sets == result.sync.frame_sets == int(TINY.duration_s * 27) + 1
    assert _frames_in(out / "panorama.mp4") == _frames_in(out / "radar.mp4") == sets
    rows = list(csv.DictReader((out / "tracks.csv").open()))
    assert len(rows) == result.pipeline.tracked_rows > 0

    # the report is one self-contained page
    text = (out / "report.html").read_text()
    images = re.findall(r"src='data:image/png;base64,[A-Za-z0-9+/=]{200,}'", text)
    assert len(images) >= 2 * 3 + 3  # panorama + radar stills, three plots
    for section in ("Calibration", "Registration (hood marker)",
                    "Tracking and localisation against ground truth", "Timings",
                    "Frame synchronisation"):  # fmt: skip
        assert f"<h2>{section}</h2>" in text
    assert not re.search(r"(src|href)=['\"](?!data:)", text)  # nothing fetched from elsewhere

    # the pipeline ran on the calibrated rig, never on the ground truth
    rig = load(result.files["rig"])
    truth = Recording.open(out / "recordings" / "blindspot").groundtruth.rig
    assert isinstance(rig, Rig) and rig.names == truth.names
    for cam in rig.names:
        assert not np.allclose(rig[cam].K, truth[cam].K)
        assert not np.allclose(rig.rig_from_cam[cam], truth.rig_from_cam[cam])
    assert len(result.calibration["intrinsics"]) == 4
    for row in result.calibration["intrinsics"]:
        assert np.isfinite(row["rms_px"]) and row["views"] >= 6
    reg = load_transform(result.files["registration"], "vehicle_from_rig")
    assert np.isclose(reg[2, 3], 1.85, atol=0.1)  # the rig sits on the roof, 1.85 m up
    assert result.registration["camera"] == "cam0"  # the camera facing the bonnet

    # scored against the truth
    t = result.tracking
    for key in ("HOTA", "MOTA", "IDF1", "Recall", "Precision"):
        assert np.isfinite(t[key])
    assert t["num_gt_ids"] >= 4 and t["Recall"] > 50.0
    assert t["localization"]["n"] > 50
    assert result.rates["pipeline_sets_per_s"] > result.rates["with_video_sets_per_s"] > 0

    # zone alerts are scored against the true entries
    za = t["zone_alerts"]
    assert za["alerts"] == sum(e["kind"] == "enter" for e in result.events)
    assert 0 <= za["found"] <= min(za["alerts"], za["entries"])
    assert za["false"] == za["alerts"] - za["found"]  # one alert per found entry
    _check_zone_entries(out)

    # the configuration it wrote re-runs the pipeline
    summary = run_config(
        load_config(result.files["config"]), max_sets=10, pictures=PanoThermPictures
    )
    assert summary.pipeline.frame_sets == 10
    assert (out / "rerun_out" / "tracks.csv").is_file()


def _check_zone_entries(out) -> None:
    """``GroundTruthBoxes.zone_entries`` against the simulator's own vehicle-frame tracks."""
    from thermokit.apps.panotherm.demo._evaluate import PEOPLE_CLASSES, GroundTruthBoxes
    from thermokit.pano import Stitcher
    from thermokit.rules import Zone

    rec = Recording.open(out / "recordings" / "blindspot")
    rows = [r for r in csv.DictReader((rec.folder / "groundtruth" / "tracks.csv").open())
            if r["class"] in PEOPLE_CLASSES]  # fmt: skip
    first = min(rows, key=lambda r: float(r["time_s"]))
    pid = first["object_id"]
    path = [(float(r["time_s"]), float(r["x_vehicle_m"]), float(r["y_vehicle_m"]))
            for r in rows if r["object_id"] == pid]  # fmt: skip
    _, x_end, y_end = path[-1]
    # a 1 m box around where that person ends: entered during the drive or there from the start
    square = np.array([[x_end - 0.5, y_end - 0.5], [x_end + 0.5, y_end - 0.5],
                       [x_end + 0.5, y_end + 0.5], [x_end - 0.5, y_end + 0.5]])  # fmt: skip
    far = square + 1000.0  # nobody is 1 km away
    zones = [Zone("here", square, "vehicle"), Zone("far", far, "vehicle")]
    inside = [t for t, x, y in path if abs(x - x_end) < 0.5 and abs(y - y_end) < 0.5]
    truth = GroundTruthBoxes(rec, Stitcher(rec.groundtruth.rig))
    times = [t for t, _, _ in path]
    entries = truth.zone_entries(zones, times)
    mine = [e for e in entries if e[2] == int(pid)]
    assert [z for _, z, _ in mine] == ["here"]
    assert abs(mine[0][0] - inside[0]) <= 1e-9  # the first sample inside


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"views": 3}, "views must be"), ({"duration_s": 0.1}, "duration_s"), ({"seed": -1}, "seed")],
)
def test_bad_settings_are_refused(kwargs, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        DemoSettings(**kwargs)
