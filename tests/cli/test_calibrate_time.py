"""``thermokit calibrate time`` and ``calibrate thermal-depth`` on recordings made here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from tests.calib._boxroom import make_room
from tests.calib._timesim import make_pair
from tests.tolerances import LINES_ROTATION_DEG, LINES_TRANSLATION_M, TEMPORAL_OFFSET_S
from thermokit._errors import CalibrationError, InvalidInputError, ThermokitIOError
from thermokit.camera import load_transform, save
from thermokit.cli import app
from thermokit.geometry import rotation_angle_rad
from thermokit.io import Recording
from thermokit.thermal import LinearRadiometry, ThermalFrame

RAD = LinearRadiometry(0.01, -40.0)
runner = CliRunner()


def _counts(celsius: np.ndarray) -> np.ndarray:
    return np.clip(np.round((celsius + 40.0) / 0.01), 0, 65535).astype(np.uint16)


@pytest.fixture(scope="module")
def time_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    pair = make_pair(21, duration_s=10.0, thermal_latency_s=0.031, jitter_s=0.003,
                     missing_fraction=0.02)  # fmt: skip
    folder = tmp_path_factory.mktemp("timerec") / "rec"
    rec = Recording.create(folder, ["thermal", "rgb"], kinds={"rgb": "color"},
                           radiometry={"thermal": RAD})  # fmt: skip
    th, rgb = pair.thermal, pair.rgb
    for i, t, img in zip(th.frame_indices, th.reported_s, th.images, strict=True):
        rec.append(ThermalFrame(_counts(img), RAD, "thermal", int(i), float(t)))
    for i, t, img in zip(rgb.frame_indices, rgb.reported_s, rgb.images, strict=True):
        rec.append_image("rgb", int(i), float(t), img)
    rec.close()
    return folder, pair.true_offset_s


def test_calibrate_time_writes_yaml_and_plot(time_recording, tmp_path: Path) -> None:
    folder, truth = time_recording
    out = tmp_path / "time.yaml"
    r = runner.invoke(app, ["calibrate", "time", str(folder), "-o", str(out)])
    assert r.exit_code == 0, r.output
    doc = yaml.safe_load(out.read_text())
    assert doc["format"] == "thermokit-time-calibration"
    # de-jittered streams: the offset is the difference of the minimal latencies
    assert abs(doc["offset_s"] - truth) < TEMPORAL_OFFSET_S
    assert doc["streams"]["thermal"]["dejitter"]["period_s"] == pytest.approx(1 / 25.0, rel=1e-4)
    assert doc["streams"]["rgb"]["dejitter"]["period_s"] == pytest.approx(1 / 30.0, rel=1e-4)
    assert out.with_suffix(".png").stat().st_size > 10_000
    assert "offset" in r.output and "period" in r.output


def test_calibrate_time_bad_input(time_recording, tmp_path: Path) -> None:
    folder, _ = time_recording
    out = tmp_path / "t.yaml"
    r = runner.invoke(
        app, ["calibrate", "time", str(folder), "-o", str(out), "--reference", "depth"]
    )
    assert isinstance(r.exception, InvalidInputError) and "--reference" in str(r.exception)
    r = runner.invoke(app, ["calibrate", "time", str(folder), "-o", str(out), "--thermal", "ir"])
    assert isinstance(r.exception, InvalidInputError) and "--thermal" in str(r.exception)
    r = runner.invoke(
        app, ["calibrate", "time", str(folder), "-o", str(out), "--max-offset", "0.01"]
    )
    assert isinstance(r.exception, CalibrationError) and "--max-offset" in str(r.exception)
    # a stream without the target
    blank = tmp_path / "blank"
    rec = Recording.create(
        blank, ["thermal", "rgb"], kinds={"rgb": "color"}, radiometry={"thermal": RAD}
    )
    rng = np.random.default_rng(0)
    for i in range(30):
        rec.append(
            ThermalFrame(_counts(20 + rng.normal(0, 0.05, (30, 40))), RAD, "thermal", i, i / 25)
        )
        rec.append_image("rgb", i, i / 30, np.full((30, 40, 3), 80, np.uint8))
    rec.close()
    r = runner.invoke(app, ["calibrate", "time", str(blank), "-o", str(out)])
    assert isinstance(r.exception, CalibrationError) and "--thermal" in str(r.exception)
    few = tmp_path / "few"
    rec = Recording.create(
        few, ["thermal", "rgb"], kinds={"rgb": "color"}, radiometry={"thermal": RAD}
    )
    for i in range(5):
        rec.append(ThermalFrame(_counts(np.full((30, 40), 20.0)), RAD, "thermal", i, i / 25))
    rec.close()
    r = runner.invoke(app, ["calibrate", "time", str(few), "-o", str(out)])
    assert isinstance(r.exception, InvalidInputError) and "record longer" in str(r.exception)


@pytest.fixture(scope="module")
def lines_recording(tmp_path_factory: pytest.TempPathFactory):
    room = make_room(8, n_views=3)
    base = tmp_path_factory.mktemp("linesrec")
    folder = base / "rec"
    rec = Recording.create(folder, {"thermal": room.thermal_camera, "depth": room.depth_camera},
                           kinds={"depth": "depth"}, radiometry={"thermal": RAD})  # fmt: skip
    for k, v in enumerate(room.views):
        t = 1.0 + k
        rec.append(ThermalFrame(_counts(v.thermal_c), RAD, "thermal", k, t + 0.004))
        rec.append_image("depth", k, t, v.depth_m)
    rec.close()
    save(room.thermal_camera, base / "thermal.yaml")
    save(room.depth_camera, base / "depth.yaml")
    return folder, base, room


def test_calibrate_thermal_depth_lines(lines_recording, tmp_path: Path) -> None:
    folder, base, room = lines_recording
    out = tmp_path / "extrinsics.yaml"
    cams = [
        "--thermal-camera",
        str(base / "thermal.yaml"),
        "--depth-camera",
        str(base / "depth.yaml"),
    ]
    args = ["calibrate", "thermal-depth", str(folder), "--method", "lines", "-o", str(out), *cams]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    est = load_transform(out)
    delta = np.linalg.inv(room.thermal_from_depth) @ est
    assert np.degrees(rotation_angle_rad(delta)) < LINES_ROTATION_DEG
    assert np.linalg.norm(delta[:3, 3]) < LINES_TRANSLATION_M
    assert "pairs fit" in r.output


def test_calibrate_thermal_depth_bad_input(lines_recording, tmp_path: Path) -> None:
    folder, base, _ = lines_recording
    out = tmp_path / "e.yaml"
    r = runner.invoke(app, ["calibrate", "thermal-depth", str(folder), "-o", str(out)])
    assert isinstance(r.exception, ThermokitIOError) and "--thermal-camera" in str(r.exception)
    r = runner.invoke(
        app, ["calibrate", "thermal-depth", str(folder), "-o", str(out), "--depth", "rgb"]
    )
    assert isinstance(r.exception, InvalidInputError) and "--depth" in str(r.exception)
    r = runner.invoke(
        app, ["calibrate", "thermal-depth", str(folder), "-o", str(out), "--method", "nope"]
    )
    assert isinstance(r.exception, InvalidInputError) and "lines" in str(r.exception)
    cams = [
        "--thermal-camera",
        str(base / "thermal.yaml"),
        "--depth-camera",
        str(base / "depth.yaml"),
    ]
    r = runner.invoke(
        app,
        ["calibrate", "thermal-depth", str(folder), "-o", str(out), *cams, "--max-skew", "0.001"],
    )
    assert isinstance(r.exception, CalibrationError) and "--max-skew" in str(r.exception)
    r = runner.invoke(
        app,
        [
            "calibrate",
            "thermal-depth",
            str(folder),
            "-o",
            str(out),
            *cams,
            "--pair-distance",
            "0.01",
        ],
    )
    assert isinstance(r.exception, CalibrationError) and "--pair-distance" in str(r.exception)


def test_calibrate_thermal_depth_falls_back_to_simulated_truth(
    lines_recording, tmp_path: Path
) -> None:
    import shutil

    folder, _base, room = lines_recording
    sim = tmp_path / "sim"
    shutil.copytree(folder, sim)
    (sim / "groundtruth" / "cameras").mkdir(parents=True)
    save(room.thermal_camera, sim / "groundtruth" / "cameras" / "thermal.yaml")
    save(room.depth_camera, sim / "groundtruth" / "cameras" / "depth.yaml")
    out = tmp_path / "e.yaml"
    r = runner.invoke(app, ["calibrate", "thermal-depth", str(sim), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "true intrinsics" in r.output
    delta = np.linalg.inv(room.thermal_from_depth) @ load_transform(out)
    assert np.linalg.norm(delta[:3, 3]) < LINES_TRANSLATION_M


def test_calibrate_thermal_depth_applies_time_yaml(lines_recording, tmp_path: Path) -> None:
    folder, base, _ = lines_recording
    cams = [
        "--thermal-camera",
        str(base / "thermal.yaml"),
        "--depth-camera",
        str(base / "depth.yaml"),
    ]
    out = tmp_path / "e.yaml"

    def time_yaml(offset_s: float, camera: str = "thermal") -> Path:
        p = tmp_path / f"time_{camera}_{offset_s}.yaml"
        doc = {"format": "thermokit-time-calibration", "camera": camera, "reference": "depth",
               "timestamps": "as recorded", "offset_s": offset_s, "streams": {}}  # fmt: skip
        p.write_text(yaml.safe_dump(doc))
        return p

    # thermal stamps are 4 ms late: −4 ms puts them on the depth clock, +0.5 s on no frame
    args = ["calibrate", "thermal-depth", str(folder), "-o", str(out), *cams, "--max-skew", "0.001"]
    r = runner.invoke(app, [*args, "--time", str(time_yaml(-0.004))])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, [*args, "--time", str(time_yaml(0.5))])
    assert isinstance(r.exception, CalibrationError) and "--max-skew" in str(r.exception)
    r = runner.invoke(app, [*args, "--time", str(time_yaml(0.0, "ir"))])
    assert isinstance(r.exception, InvalidInputError) and "--time" in str(r.exception)
