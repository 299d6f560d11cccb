"""``thermokit detect`` (and ``thermokit track INPUT...``) end to end.

Ground truth: a simulated blindspot recording (``thermokit.sim``, seed 1) — people, cyclists and
cars around a PanoTherm car; camera ``cam0``. The same frames are exported as 16-bit PNGs, ironbow
PNGs, an ironbow video and FLIR R-JPEGs, so every input kind is scored against the same truth
boxes (IoU >= 0.5, Hungarian matching per frame).

Thresholds come from ``benchmarks/bench_detect_inputs.py`` (seeds 2 and 3, cameras cam0 and
cam2, 2 s: recall / precision °C and R-JPEG 0.67 / 0.65, 16-bit 0.45 / 0.85, ironbow PNG
0.74 / 0.65, ironbow MJPEG video 0.62 / 0.47), set at about 0.65 of those figures, and are
checked here on the held-out seed 1 (°C: 0.47 / 0.73, smaller and farther people). They catch
wiring errors (frame numbering, box convention, dtype handling: recall near 0), not detector
quality, which the benchmark reports.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import typer
from scipy.optimize import linear_sum_assignment
from typer.testing import CliRunner

from tests.io._rjpeg import write_rjpeg
from thermokit import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.cli._detect import register as register_detect
from thermokit.cli._track import register as register_track
from thermokit.detect import read_mot, read_mot_report
from thermokit.io import Recording
from thermokit.sim import simulate
from thermokit.thermal import colorize
from thermokit.track import box_iou

CAMERA = "cam0"
PEOPLE = (1, 7)  # MOT classes person and static person: what a warm-blob detector should find
#: (min recall, min precision) per input kind, see the module docstring.
MINIMA = {
    "celsius": (0.4, 0.45),
    "grey16": (0.3, 0.55),
    "ironbow": (0.45, 0.45),
    "video": (0.4, 0.3),
    "rjpeg": (0.4, 0.45),
}
IRONBOW_RANGE_C = (-30.0, 45.0)


def _app() -> typer.Typer:
    app = typer.Typer()
    register_detect(app)
    register_track(app)
    return app


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("sim") / "blindspot"
    simulate("blindspot", folder, seed=1, duration_s=1.0)
    return folder


@pytest.fixture(scope="module")
def truth(recording: Path) -> dict[int, np.ndarray]:
    gt, _ = read_mot_report(
        recording / "groundtruth" / "boxes" / f"{CAMERA}.txt", class_column=True
    )
    return {n: d.xyxy[np.isin(d.class_id, PEOPLE)] for n, d in gt.items()}


@pytest.fixture(scope="module")
def celsius_frames(recording: Path) -> list[tuple[int, np.ndarray]]:
    """(frame_index, °C image) of cam0, NUC frames left out."""
    rec = Recording.open(recording)
    return [(f.frame_index, f.celsius()) for f in rec.frames(CAMERA) if not f.nuc]


def _score(det_txt: Path, truth: dict[int, np.ndarray], frames: set[int]) -> tuple[float, float]:
    """(recall, precision) of the det.txt boxes vs the truth boxes, over ``frames``."""
    pred = read_mot(det_txt) if det_txt.stat().st_size else {}
    tp = fp = fn = 0
    for n in frames:
        g = truth.get(n, np.zeros((0, 4)))
        p = pred[n].xyxy if n in pred else np.zeros((0, 4))
        matched = 0
        if len(g) and len(p):
            iou = box_iou(g.astype(np.float64), p.astype(np.float64))
            r, c = linear_sum_assignment(-iou)
            matched = int((iou[r, c] >= 0.5).sum())
        tp, fp, fn = tp + matched, fp + len(p) - matched, fn + len(g) - matched
    return tp / max(tp + fn, 1), tp / max(tp + fp, 1)


def _run(*args: str) -> object:
    return CliRunner().invoke(_app(), [str(a) for a in args])


def test_detect_on_a_recording_scores_against_truth(
    recording: Path, truth: dict[int, np.ndarray], celsius_frames: list, tmp_path: Path
) -> None:
    out = tmp_path / "det.txt"
    overlay = tmp_path / "video" / "boxes.mp4"
    res = _run("detect", recording, "--camera", CAMERA, "-o", out, "--overlay", overlay)
    assert res.exit_code == 0, res.output
    assert "fps from recording" in res.output
    frames = {i + 1 for i, _ in celsius_frames}
    recall, precision = _score(out, truth, frames)
    min_recall, min_precision = MINIMA["celsius"]
    assert recall >= min_recall and precision >= min_precision, (recall, precision)
    cap = cv2.VideoCapture(str(overlay))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(celsius_frames)
    cap.release()


def test_16bit_false_colour_video_and_rjpeg_inputs_score_against_truth(
    truth: dict[int, np.ndarray], celsius_frames: list, recording: Path, tmp_path: Path
) -> None:
    rec = Recording.open(recording)
    raw = {f.frame_index: f.image for f in rec.frames(CAMERA) if not f.nuc}
    folders = {k: tmp_path / k for k in ("grey16", "ironbow", "rjpeg")}
    for folder in folders.values():
        folder.mkdir()
    video = cv2.VideoWriter(
        str(tmp_path / "ironbow.avi"), cv2.VideoWriter.fourcc(*"MJPG"), 27.0, (320, 240)
    )
    for position, (index, celsius) in enumerate(celsius_frames):
        name = f"{position:05d}"
        assert cv2.imwrite(str(folders["grey16"] / f"{name}.png"), raw[index])
        rgb = colorize(celsius, "ironbow", range_=IRONBOW_RANGE_C)
        assert cv2.imwrite(str(folders["ironbow"] / f"{name}.png"), rgb[:, :, ::-1])
        write_rjpeg(folders["rjpeg"] / f"{name}.jpg", celsius.astype(np.float64))
        video.write(np.ascontiguousarray(rgb[:, :, ::-1]))
    video.release()
    # files are numbered by position: map truth to positions
    by_position = {
        p + 1: truth.get(i + 1, np.zeros((0, 4))) for p, (i, _) in enumerate(celsius_frames)
    }
    frames = set(by_position)
    cases = {
        "grey16": ([str(folders["grey16"] / "*.png")], None),
        "ironbow": ([str(folders["ironbow"])], "inverted the ironbow palette"),
        "video": ([str(tmp_path / "ironbow.avi")], "fps from video"),
        "rjpeg": ([str(folders["rjpeg"] / "*.jpg")], "FLIR radiometric JPEG"),
    }
    for kind, (inputs, note) in cases.items():
        min_recall, min_precision = MINIMA[kind]
        out = tmp_path / f"{kind}.txt"
        res = _run("detect", *inputs, "-o", out)
        assert res.exit_code == 0, (kind, res.output)
        if note is not None:
            assert note in res.output, (kind, res.output)
        recall, precision = _score(out, by_position, frames)
        assert recall >= min_recall and precision >= min_precision, (kind, recall, precision)


def test_radiometry_option_makes_16bit_files_read_as_the_recording(
    recording: Path, celsius_frames: list, tmp_path: Path
) -> None:
    """16-bit PNGs + --radiometry linear:GAIN,OFFSET = the recording's own °C: same det.txt."""
    rec = Recording.open(recording)
    model = rec.radiometry(CAMERA)
    assert model is not None and model.kind == "linear"
    folder = tmp_path / "grey16"
    folder.mkdir()
    kept = [f for f in rec.frames(CAMERA) if not f.nuc]
    for position, frame in enumerate(kept):
        assert cv2.imwrite(str(folder / f"{position:05d}.png"), frame.image)
    spec = f"linear:{model.gain_c_per_count!r},{model.offset_c!r}"
    res = _run("detect", folder, "-o", tmp_path / "files.txt", "--radiometry", spec)
    assert res.exit_code == 0, res.output
    res = _run("detect", recording, "--camera", CAMERA, "-o", tmp_path / "rec.txt")
    assert res.exit_code == 0, res.output
    files = read_mot(tmp_path / "files.txt")
    from_recording = read_mot(tmp_path / "rec.txt")
    renumber = {f.frame_index + 1: p + 1 for p, f in enumerate(kept)}
    assert {renumber[n] for n in from_recording} == set(files)
    for n, dets in from_recording.items():
        assert np.allclose(files[renumber[n]].xyxy, dets.xyxy)
    res = _run("detect", folder, "-o", tmp_path / "x.txt", "--radiometry", "linear:1")
    assert res.exit_code != 0 and "linear:GAIN,OFFSET" in res.output


def test_mog2_detector_on_the_recording(
    recording: Path, truth: dict[int, np.ndarray], celsius_frames: list, tmp_path: Path
) -> None:
    """MOG2 needs a static camera; the car drives here, so only: it runs, boxes are in the image."""
    out = tmp_path / "det.txt"
    res = _run("detect", recording, "--camera", CAMERA, "--detector", "mog2", "-o", out)
    assert res.exit_code == 0, res.output
    frames = read_mot(out)
    boxes = np.concatenate([d.xyxy for d in frames.values()])
    assert len(boxes) > 0
    assert boxes[:, 0].min() >= -0.5 and boxes[:, 2].max() <= 320 - 0.5


def test_track_from_frames_scores_with_eval_mot(recording: Path, tmp_path: Path) -> None:
    pred = tmp_path / "pred.txt"
    res = _run("track", recording, "--camera", CAMERA, "-o", pred)
    assert res.exit_code == 0, res.output
    gt = recording / "groundtruth" / "boxes" / f"{CAMERA}.txt"
    res = _run("eval", "mot", gt, pred, "--classes", "1,7", "--json")
    assert res.exit_code == 0, res.output
    metrics = json.loads(res.stdout)
    # seed 2 (3 s): MOTA 59.5, IDSW 0, recall 74.6, precision 83.1; seed 1 (1 s): MOTA 27.8
    # (detection recall 0.47, see the module docstring): the bound catches broken wiring
    assert metrics["MOTA"] >= 20.0 and metrics["IDSW"] <= 2, metrics
    # the det.txt path still works and agrees with detecting on the fly
    det = tmp_path / "det.txt"
    assert _run("detect", recording, "--camera", CAMERA, "-o", det).exit_code == 0
    pred2 = tmp_path / "pred2.txt"
    res = _run("track", "--det", det, "-o", pred2, "--frame-rate", "27")
    assert res.exit_code == 0, res.output
    assert len(read_mot(pred2)) > 0


def _write_frames(folder: Path, n: int, shape: tuple[int, int] = (60, 80)) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        image = np.full(shape, 2000, np.uint16)
        image[20:45, 30 + i : 40 + i] = 3000
        path = folder / f"f{i:03d}.png"
        assert cv2.imwrite(str(path), image)
        paths.append(path)
    return paths


def test_bad_frames_are_skipped_and_counted_by_reason(tmp_path: Path) -> None:
    folder = tmp_path / "frames"
    paths = _write_frames(folder, 6)
    data = paths[1].read_bytes()
    paths[1].write_bytes(data[: len(data) // 2])  # truncated PNG
    assert cv2.imwrite(str(paths[2]), np.full((30, 40), 2000, np.uint16))  # size change
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)  # colour in no palette
    assert cv2.imwrite(str(paths[3]), noise)
    rgba = np.zeros((60, 80, 4), np.uint8)
    rgba[..., 3] = 128  # translucent 4-channel PNG
    assert cv2.imwrite(str(paths[4]), rgba)
    write_rjpeg(folder / "f010.jpg", None)  # R-JPEG without thermal data
    out = tmp_path / "det.txt"
    res = _run("detect", folder, "-o", out)
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    for expected in (
        "skipped 1 frame: truncated / corrupt / unreadable file",
        "skipped 1 frame: frame size differs from the first frame",
        "skipped 1 frame: false colour in no known palette",
        "skipped 1 frame: 4-channel image with transparency",
        "skipped 1 frame: R-JPEG without thermal data",
    ):
        assert expected in text, (expected, text)
    frames = read_mot(out)
    assert set(frames) == {1, 6}  # frame numbers keep the input positions
    # the advised option exists and changes the outcome
    assert "--unknown-palette luma" in text
    res = _run("detect", folder, "-o", out, "--unknown-palette", "luma")
    assert res.exit_code == 0 and "false colour in no known palette" not in res.output


def test_nothing_readable_is_a_thermokit_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n broken")
    write_rjpeg(tmp_path / "flir.jpg", None)
    res = _run("detect", bad, tmp_path / "flir.jpg", "-o", tmp_path / "det.txt")
    assert isinstance(res.exception, ThermokitIOError)
    message = str(res.exception)
    assert "no readable frame remains" in message and "R-JPEG without thermal data" in message
    assert not (tmp_path / "det.txt").exists()


def test_video_whose_frames_change_size(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Frames of another size than the first are skipped and counted.

    A capture that changes resolution mid-stream: OpenCV's FFmpeg backend rescales such
    streams itself, so the decoder is replaced by one that returns the frames as stored.
    """
    import thermokit.io._frames as frames_module

    sizes = [(60, 80), (60, 80), (48, 64), (60, 80), (48, 64), (60, 80)]

    class FakeCapture:
        def __init__(self, path: str) -> None:
            self.frames = []
            for i, (h, w) in enumerate(sizes):
                image = np.full((h, w, 3), 40, np.uint8)
                image[20:40, 10 + 5 * i : 20 + 5 * i] = 220
                self.frames.append(image)

        def isOpened(self) -> bool:
            return True

        def get(self, prop: int) -> float:
            return {cv2.CAP_PROP_FPS: 12.5, cv2.CAP_PROP_FRAME_COUNT: len(sizes)}.get(prop, 0.0)

        def read(self) -> tuple[bool, np.ndarray | None]:
            return (True, self.frames.pop(0)) if self.frames else (False, None)

        def release(self) -> None:
            pass

    video = tmp_path / "capture.avi"
    video.write_bytes(b"not decoded by the fake")
    monkeypatch.setattr(frames_module.cv2, "VideoCapture", FakeCapture)
    out = tmp_path / "det.txt"
    res = _run("detect", video, "-o", out)
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "skipped 2 frames: frame size differs from the first frame" in text
    assert "capture.avi#3: 64x48, first frame 80x60" in text
    assert "4 frames (video, 12.5 fps from video)" in text
    assert set(read_mot(out)) <= {1, 2, 4, 6}


def test_raw_mjpeg_stream_with_a_size_change_is_read(tmp_path: Path) -> None:
    """The real decoder on such a stream (concatenated JPEGs): every frame is used or counted."""
    frames = []
    for i in range(6):
        image = np.full((60, 80) if i != 3 else (48, 64), 40, np.uint8)
        image[20:40, 10 + 5 * i : 20 + 5 * i] = 220
        frames.append(cv2.imencode(".jpg", image)[1].tobytes())
    video = tmp_path / "stream.mjpeg"
    video.write_bytes(b"".join(frames))
    res = _run("detect", video, "-o", tmp_path / "det.txt", "--frame-rate", "10")
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    used = int(text.split(" frames (video")[0].split()[-1])
    skipped = sum(
        int(part.split()[0]) for part in text.split("skipped ")[1:] if part.split()[0].isdigit()
    )
    assert used + skipped == 6 and used >= 5, text


def test_onnx_detector_through_the_cli(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from tests.detect.test_onnx import _model, _yolo_output

    # one box at network (320, 320), 64 x 128 px -> image (160, 120), 32 x 64 px (scale 2)
    model = _model(tmp_path / "m.onnx", _yolo_output([(320, 320, 64, 128, [0.9])], 8400))
    paths = _write_frames(tmp_path / "frames", 3, shape=(240, 320))
    out = tmp_path / "det.txt"
    res = _run("detect", *paths, "-o", out, "--detector", "onnx", "--model", model)
    assert res.exit_code == 0, res.output
    frames = read_mot(out)
    assert sorted(frames) == [1, 2, 3]
    assert np.allclose(frames[2].xyxy, [[144, 88, 176, 152]], atol=1e-3)


def test_option_errors_name_options_that_exist(tmp_path: Path) -> None:
    paths = _write_frames(tmp_path / "frames", 2)
    res = _run("detect", *paths, "-o", tmp_path / "d.txt", "--detector", "onnx")
    assert isinstance(res.exception, InvalidInputError) and "--model PATH" in str(res.exception)
    res = _run("detect", *paths, "-o", tmp_path / "d.txt", "--detector", "yolo")
    assert isinstance(res.exception, InvalidInputError) and "hotspot" in str(res.exception)
    res = _run("detect", str(tmp_path / "none" / "*.png"), "-o", tmp_path / "d.txt")
    assert isinstance(res.exception, InvalidInputError) and "no images match" in str(res.exception)
    res = _run("track", "-o", tmp_path / "p.txt")
    assert isinstance(res.exception, ThermokitError) and "--det" in str(res.exception)
    helps = {cmd: _run(cmd, "--help").output for cmd in ("detect", "track")}
    for option in (
        "--model", "--unknown-palette", "--camera", "--frame-rate", "--detector", "--radiometry",
    ):  # fmt: skip
        assert option in helps["detect"] and option in helps["track"], option
    assert "--det " in helps["track"]


def test_registered_in_the_application() -> None:
    from thermokit.cli import app

    res = CliRunner().invoke(app, ["detect", "--help"])
    assert res.exit_code == 0 and "--overlay" in res.output


def test_real_optris_frames_smoke(shared_data: Path, tmp_path: Path) -> None:
    """Real 16-bit Optris frames (hand-held over a desk: a warm monitor, a mug, a bottle)."""
    folder = shared_data / "thermal_video" / "optris"
    if not folder.is_dir():
        pytest.skip(f"{folder} is absent")
    out = tmp_path / "det.txt"
    res = _run("detect", folder / "frame*.png", "-o", out)
    assert res.exit_code == 0, res.output
    assert "100 frames (files" in " ".join(res.output.split())
    frames = read_mot(out)
    boxes = np.concatenate([d.xyxy for d in frames.values()])
    assert len(frames) >= 90  # a warm object in (nearly) every frame
    assert boxes[:, 0].min() >= -0.5 and boxes[:, 2].max() <= 382 - 0.5
    assert boxes[:, 1].min() >= -0.5 and boxes[:, 3].max() <= 288 - 0.5
