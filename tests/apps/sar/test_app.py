"""apps.sar: configuration checks, replay to PNG / MP4 / window, probe readings."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from tests.apps.sar.conftest import write_config
from thermokit import InvalidInputError, ThermokitIOError
from thermokit.apps.sar import ConfigError, FullscreenDisplay, SarRun, load_config
from thermokit.io import Recording


def test_config_errors(tmp_path, workcell_recording) -> None:
    rec = workcell_recording
    with pytest.raises(ConfigError, match="did you mean 'colour'"):
        load_config(write_config(tmp_path / "a.yaml", rec, color={"low_c": 1}))
    with pytest.raises(ConfigError, match="low_c"):
        load_config(write_config(tmp_path / "b.yaml", rec, colour={"low_c": 40, "high_c": 10}))
    with pytest.raises(ConfigError, match=r"needs output\.folder"):
        load_config(write_config(tmp_path / "c.yaml", rec, output={"png": True}))
    with pytest.raises(ConfigError, match=r"sync\.mode"):
        load_config(write_config(tmp_path / "d.yaml", rec, sync={"mode": "spline"}))
    with pytest.raises(ThermokitIOError, match="does not exist"):
        load_config(write_config(tmp_path / "e.yaml", tmp_path / "nope"))
    (tmp_path / "f.yaml").write_text(f"recording: {rec}\n")
    with pytest.raises(ConfigError, match="needs 'calibration:'"):
        load_config(tmp_path / "f.yaml")
    cfg = load_config(write_config(tmp_path / "g.yaml", rec, cameras={"depth": "rgb"}))
    with pytest.raises(ThermokitIOError, match="is a color camera"):
        SarRun(cfg)
    projection = {"projector_resolution_wh": [1280, 800]}
    cfg = load_config(write_config(tmp_path / "h.yaml", rec, projection=projection))
    with pytest.raises(InvalidInputError, match="calibrate the projector at the resolution"):
        SarRun(cfg)


def test_run_writes_frames_video_and_probe(tmp_path, workcell_recording) -> None:
    rec = workcell_recording
    gt = Recording.open(rec).groundtruth
    bulbs = gt.table("bulbs")
    assert bulbs is not None
    bulb = np.array([bulbs["x_m"][7], bulbs["y_m"][7], bulbs["z_m"][7]])
    poses = tmp_path / "poses.csv"
    poses.write_text(
        "time_s,x_m,y_m,z_m\n0.0,{!r},{!r},{!r}\n0.15,0,0,0.4\n".format(
            *tuple(float(v) for v in bulb)
        )
    )
    latency = float(Recording.open(rec).metadata["latency_s"])
    cfg = load_config(write_config(
        tmp_path / "run.yaml", rec, colour={"low_c": 15, "high_c": 45},
        sync={"latency_s": latency, "mode": "interpolate"},
        output={"folder": str(tmp_path / "out"), "png": True, "mp4": "sar.mp4", "fps": 30},
        display={"enabled": True, "display": 0},
        probe={"csv": str(poses), "tolerance_m": 0.01, "radius_m": 0.004, "max_age_s": 0.1},
    ))  # fmt: skip
    shown = []

    class FakeDisplay:
        def __init__(self, resolution_wh, display):
            assert resolution_wh == (1920, 1200) and display == 0

        def show(self, image):
            shown.append(image.shape)
            return True

        def close(self):
            pass

    summary = SarRun(cfg, display_factory=FakeDisplay).run()
    n_depth = len(list(Recording.open(rec).images("depth")))
    assert summary.frames + summary.no_thermal == n_depth and summary.frames >= n_depth - 2
    assert len(shown) == summary.frames
    pngs = sorted((tmp_path / "out").glob("sar_*.png"))
    assert len(pngs) == summary.frames
    img = cv2.imread(str(pngs[0]))
    assert img.shape == (1200, 1920, 3)
    cap = cv2.VideoCapture(str(tmp_path / "out" / "sar.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == summary.frames
    cap.release()
    assert 0.0 < summary.blank_fraction < 0.5 and 0.0 < summary.depth_hole_fraction < 0.02
    assert summary.projection_hz > 0 and summary.latency_s == latency
    # the probe on a bulb reads a hot spot; in the air it reads no data
    on_bulb = [r for t, p, r in summary.probe if p.time_s == 0.0]
    in_air = [r for t, p, r in summary.probe if p.time_s == 0.15]
    assert on_bulb and all(r.found and r.temperature_c > 45 for r in on_bulb)
    assert in_air and not any(r.found for r in in_air)
    with (tmp_path / "out" / "probe.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(summary.probe) and rows[-1]["message"] == "no data here"


def test_probe_readings(tmp_path, workcell_recording) -> None:
    rec = workcell_recording
    from thermokit.sar import ProbePose

    cfg = load_config(write_config(tmp_path / "p.yaml", rec))
    bulbs = Recording.open(rec).groundtruth.table("bulbs")
    assert bulbs is not None
    p = (float(bulbs["x_m"][0]), float(bulbs["y_m"][0]), float(bulbs["z_m"][0]))
    out = SarRun(cfg).probe_readings([ProbePose(0.2, p), ProbePose(0.1, (0.0, 0.0, 0.3))])
    assert [pose.time_s for pose, _, _ in out] == [0.1, 0.2]
    assert not out[0][2].found and out[1][2].found and out[1][2].distance_m < 0.01
    with pytest.raises(InvalidInputError, match="no probe poses"):
        SarRun(cfg).probe_readings([])


def test_fullscreen_display_dummy_driver(monkeypatch) -> None:
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    with pytest.raises(InvalidInputError, match="does not exist"):
        FullscreenDisplay((320, 200), display=5)
    disp = FullscreenDisplay((320, 200), display=0)
    try:
        assert disp.driver == "dummy"
        assert disp.show(np.zeros((200, 320, 3), np.uint8))
        assert disp.frames_shown == 1
        assert tuple(disp.screen.get_size()) == (320, 200)
        with pytest.raises(InvalidInputError, match="uint8 RGB"):
            disp.show(np.zeros((100, 320, 3), np.uint8))
    finally:
        disp.close()
