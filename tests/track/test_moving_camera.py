"""Moving camera and small fast boxes: CameraMotion, ByteTrack(warp=...), C-BIoU, the sim."""

from __future__ import annotations

import inspect
from pathlib import Path

import cv2
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from thermokit import InvalidInputError
from thermokit.cli._track import register, track
from thermokit.detect import Detections, read_mot, write_mot
from thermokit.io import write_image
from thermokit.sim import DroneSequence, drone_sequence
from thermokit.track import ByteTrack, CameraMotion, evaluate_mot, track_sequence
from thermokit.track._bytetrack import DEFAULTS


def _gt(seq: DroneSequence) -> dict[int, Detections]:
    """The sequence's ground-truth people as detections (confidence 1, ids as tracker ids)."""
    return {
        f: Detections(b, np.ones(len(b), np.float32), tracker_id=seq.gt_ids[f])
        for f, b in seq.gt_boxes.items()
    }


def _one(box: list[float], score: float = 1.0) -> Detections:
    return Detections(np.array([box], np.float32), np.array([score], np.float32))


def _corners_err(est: np.ndarray, true: np.ndarray, w: int, h: int) -> float:
    """Largest distance between the image corners mapped by two (3, 3) maps, in pixels."""
    pts = np.array([[0, 0], [w, 0], [0, h], [w, h]], np.float64).reshape(-1, 1, 2)
    a = cv2.perspectiveTransform(pts, est).reshape(-1, 2)
    b = cv2.perspectiveTransform(pts, true).reshape(-1, 2)
    return float(np.linalg.norm(a - b, axis=1).max())


@pytest.fixture(scope="module")
def small_drone() -> DroneSequence:
    """Half size: 320 x 256 px, the camera moves 9 px (about a box width) per frame."""
    return drone_sequence(num_frames=40, size=(320, 256), people=10, speed_px=9.0, seed=3)


def test_camera_motion_recovers_the_simulated_warp(small_drone: DroneSequence) -> None:
    cmc = CameraMotion()
    errs = []
    for f, image in enumerate(small_drone.frames, start=1):
        est = cmc.estimate(image)
        if f == 1:
            np.testing.assert_array_equal(est, np.eye(3))
        else:
            errs.append(_corners_err(est, small_drone.warps[f], 320, 256))
    assert cmc.failed == 0 and cmc.frames == 40
    # the camera moves 9 px and turns 2° per frame; errors at the image corners (extrapolated)
    assert max(errs) < 3.0 and float(np.median(errs)) < 1.0


def test_camera_motion_homography_model() -> None:
    rng = np.random.default_rng(5)
    base = cv2.GaussianBlur(rng.uniform(0, 1, (240, 320)).astype(np.float32), (0, 0), 2.0)
    true = np.array([[1.01, 0.02, 4.0], [-0.015, 0.99, -3.0], [2e-5, -1e-5, 1.0]])
    moved = cv2.warpPerspective(base, true, (320, 240), borderMode=cv2.BORDER_REFLECT)
    cmc = CameraMotion(model="homography", downscale=1)
    cmc.estimate(base)
    assert _corners_err(cmc.estimate(moved), true, 280, 200) < 1.0


def test_camera_motion_counts_failures_and_checks_input() -> None:
    cmc = CameraMotion()
    cmc.estimate(np.zeros((64, 64), np.float32))
    np.testing.assert_array_equal(cmc.estimate(np.zeros((64, 64), np.float32)), np.eye(3))
    np.testing.assert_array_equal(cmc.estimate(np.zeros((32, 32), np.float32)), np.eye(3))
    assert cmc.failed == 2  # textureless, then a size change
    with pytest.raises(InvalidInputError, match="model must be one of"):
        CameraMotion(model="ecc")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="2-D grey"):
        cmc.estimate(np.zeros((4, 4, 2)))
    with pytest.raises(InvalidInputError, match="mask must have shape"):
        cmc.estimate(np.zeros((64, 64)), mask=np.ones((8, 8), bool))


def test_warp_moves_the_tracks_with_the_camera() -> None:
    """The camera pans 60 px per frame: the box jumps by more than its width."""

    def run(with_warp: bool) -> list[int]:
        tracker = ByteTrack()
        ids = []
        for f in range(8):
            x = 100.0 + 60.0 * f
            warp = np.array([[1.0, 0, 60.0], [0, 1.0, 0]]) if with_warp and f else None
            out = tracker.update(_one([x, 50, x + 12, 74]), warp=warp)
            ids.extend(out.tracker_id.tolist())
        return ids

    assert run(True) == [1] * 8
    assert run(False) == [1]  # lost after frame 1; each later box starts a track it loses


def test_rotating_warp_keeps_state_consistent() -> None:
    tracker = ByteTrack(output_boxes="state")
    tracker.update(_one([100, 100, 110, 120]))
    rot = cv2.getRotationMatrix2D((160.0, 120.0), 20.0, 1.5)  # rotate and zoom about a point
    tracker.update(Detections.empty(), warp=rot)
    _, boxes, _ = tracker.lost_xyxy()
    centre = rot @ np.array([105.0, 110.0, 1.0])
    np.testing.assert_allclose(0.5 * (boxes[0, :2] + boxes[0, 2:]), centre, atol=1e-6)
    assert boxes[0, 3] - boxes[0, 1] == pytest.approx(30.0)  # height scaled by the zoom
    assert np.isfinite(tracker._cov).all()


def test_buffered_iou_keeps_a_small_fast_box() -> None:
    """10 x 20 px box moving 8 px per frame: IoU 0.11 (distance 0.89 > 0.8) frame to frame."""

    def ids(tracker: ByteTrack) -> list[int]:
        out: list[int] = []
        for f in range(15):
            x = 50.0 + 8.0 * f
            out.extend(tracker.update(_one([x, 40, x + 10, 60])).tracker_id.tolist())
        return out

    assert ids(ByteTrack(buffer_ratios=(0.3, 0.5))) == [1] * 15
    assert ids(ByteTrack(buffer_ratios=())) == [1]  # lost at once, no new track confirmed


def test_warp_and_buffer_errors() -> None:
    with pytest.raises(InvalidInputError, match=r"\(3, 3\) homography or \(2, 3\) affine"):
        ByteTrack().update(Detections.empty(), warp=np.eye(2))
    with pytest.raises(InvalidInputError, match="drop warp= or wrap_width"):
        ByteTrack(wrap_width=100).update(Detections.empty(), warp=np.diag([1.1, 1.1, 1.0]))
    with pytest.raises(InvalidInputError, match="buffer_ratios must be increasing"):
        ByteTrack(buffer_ratios=(0.5, 0.3))
    with pytest.raises(InvalidInputError, match="min_hits must be >= 1"):
        ByteTrack(min_hits=0)

    class Plain:
        def update(self, detections: Detections, frame: object = None) -> Detections:
            return detections

    with pytest.raises(InvalidInputError, match="warps need a tracker"):
        track_sequence({1: Detections.empty()}, Plain(), warps={1: np.eye(3)})


def _score(seq: DroneSequence, warps: dict | None, **kw: object) -> tuple[float, float]:
    n = len(seq.frames)
    pred = track_sequence(
        _gt(seq), ByteTrack(frame_rate=seq.frame_rate, **kw), num_frames=n, warps=warps
    )
    boxes = sum(len(d) for d in _gt(seq).values())
    m = evaluate_mot(_gt(seq), pred, num_frames=n)
    return 100.0 * sum(len(d) for d in pred.values()) / boxes, 100.0 * m["IDSW"] / boxes


def _estimated_warps(seq: DroneSequence) -> dict[int, np.ndarray]:
    cmc = CameraMotion()
    warps = {f: cmc.estimate(img) for f, img in enumerate(seq.frames, start=1)}
    return {f: w for f, w in warps.items() if f > 1}


def test_ground_truth_boxes_come_back_from_a_moving_camera(small_drone: DroneSequence) -> None:
    warps = _estimated_warps(small_drone)
    tracked, idsw = _score(small_drone, warps, buffer_ratios=(0.3, 0.5))
    assert tracked >= 95.0 and idsw <= 1.0
    tracked_cmc_only, idsw = _score(small_drone, warps)
    assert tracked_cmc_only >= 95.0 and idsw <= 1.0
    tracked_plain, _ = _score(small_drone, None)
    assert tracked_plain < 50.0  # without compensation IoU association fails


@pytest.mark.slow
def test_ground_truth_boxes_moving_camera_full_size() -> None:
    seq = drone_sequence(num_frames=100, size=(640, 512), people=20, seed=11)
    tracked, idsw = _score(seq, _estimated_warps(seq), buffer_ratios=(0.3, 0.5))
    assert tracked >= 95.0 and idsw <= 1.0


# -- the CLI -------------------------------------------------------------------------------


def test_cli_defaults_are_the_library_defaults() -> None:
    cli = inspect.signature(track).parameters
    lib = inspect.signature(ByteTrack.__init__).parameters
    shared = [name for name in cli if name in lib]
    assert {"track_thresh", "match_thresh", "track_buffer", "frame_rate"} <= set(shared)
    for name in shared:
        default = cli[name].default.default  # typer.Option(...)'s default
        assert default == lib[name].default, name
    for name, value in DEFAULTS.items():
        assert lib[name].default == value


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)
    return app


def test_cli_cmc_tracks_a_moving_camera(small_drone: DroneSequence, tmp_path: Path) -> None:
    frames = tmp_path / "frames"
    frames.mkdir()
    for f, image in enumerate(small_drone.frames, start=1):
        write_image(
            frames / f"{f:04d}.png", np.clip((image + 10) * 1000, 0, 65535).astype(np.uint16)
        )
    (frames / "0041.png").write_bytes(b"not a png")  # one unreadable file: skipped, counted
    det = tmp_path / "det.txt"
    write_mot(det, _gt(small_drone))
    runner = CliRunner()
    rate = str(small_drone.frame_rate)
    for extra, at_least in (([], 0.0), (["--cmc", str(frames), "--cbiou"], 95.0)):
        out = tmp_path / "pred.txt"
        res = runner.invoke(
            _app(), ["track", "--det", str(det), "-o", str(out), "--frame-rate", rate, *extra]
        )
        assert res.exit_code == 0, res.output
        boxes = sum(len(d) for d in read_mot(out).values())
        frac = 100.0 * boxes / sum(len(d) for d in _gt(small_drone).values())
        if extra:
            assert frac >= at_least and "1 unreadable image(s) skipped" in res.output
        else:
            assert frac < 50.0
    res = runner.invoke(
        _app(), ["track", "--det", str(det), "-o", str(tmp_path / "p.txt"), "--cmc", "nope/*.png"]
    )
    assert isinstance(res.exception, InvalidInputError) and "no images match" in str(res.exception)
    res = runner.invoke(
        _app(),
        [
            "track",
            "--det",
            str(det),
            "-o",
            str(tmp_path / "p.txt"),
            "--cmc",
            str(frames),
            "--wrap-width",
            "320",
        ],
    )
    assert isinstance(res.exception, InvalidInputError) and "drop one of them" in str(res.exception)
    app = _app()
    help_text = runner.invoke(app, ["track", "--help"], env={"COLUMNS": "200"}).stdout
    assert "--cmc" in help_text and "--wrap-width" in help_text  # the advised options exist


def test_camera_motion_on_a_real_hand_held_thermal_video(shared_data: Path) -> None:
    """Optris 16-bit frames, camera moved by hand: self-consistency (no ground truth).

    The motion 1 -> 3 estimated directly agrees with the composition of 1 -> 2 -> 3.
    """
    from thermokit.io import read_image

    files = sorted((shared_data / "thermal_video" / "optris").glob("frame*.png"))[:41]
    images = [read_image(f) for f in files]
    cmc = CameraMotion()
    steps = [cmc.estimate(image) for image in images]
    assert cmc.failed == 0
    errs = []
    for k in range(0, len(images) - 2, 2):
        pair = CameraMotion()
        pair.estimate(images[k])
        direct = pair.estimate(images[k + 2])
        errs.append(_corners_err(direct, steps[k + 2] @ steps[k + 1], 382, 288))
    shifts = [float(np.hypot(*s[:2, 2])) for s in steps[1:]]
    assert float(np.median(shifts)) > 1.0  # the camera does move
    assert float(np.median(errs)) < 1.5 and max(errs) < 5.0
