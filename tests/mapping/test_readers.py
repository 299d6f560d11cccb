from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests import tolerances as tol
from tests.mapping import _synth
from thermokit import ThermokitError
from thermokit.mapping import RGBDFrame, detect_layout, open_rgbd, read_intrinsics


def _write_png_pair(
    folder: Path, name: str, depth_m: np.ndarray, rgb: np.ndarray, scale: float
) -> None:
    cv2.imwrite(str(folder / f"depth/{name}.png"), np.rint(depth_m * scale).astype(np.uint16))
    cv2.imwrite(str(folder / f"rgb/{name}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def _frames(
    n: int = 4, wh: tuple[int, int] = (64, 48)
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    cam = _synth.depth_camera(*wh)
    scene = _synth.raycasting_scene()
    _, poses = _synth.trajectory(n, 1 / 30)
    depth, rgb = [], []
    for p in poses:
        d, c, _, _ = _synth.render(scene, cam, p)
        depth.append(d)
        rgb.append(c)
    return depth, rgb, poses


def _tum(folder: Path, times: list[float], *, bad: dict[int, str] | None = None) -> None:
    """A TUM folder (freiburg1 in the name → TUM's intrinsics) with the given depth times."""
    (folder / "depth").mkdir(parents=True)
    (folder / "rgb").mkdir()
    depth, rgb, poses = _frames(len(times))
    lines_d, lines_c, gt = [], [], []
    for i, t in enumerate(times):
        d = depth[i]
        if bad and bad.get(i) == "zero":
            d = np.zeros_like(d)
        c = rgb[i]
        if bad and bad.get(i) == "size":
            c = cv2.resize(c, (32, 24))
        _write_png_pair(folder, f"{t:.6f}", d, c, 5000.0)
        lines_d.append(f"{t:.6f} depth/{t:.6f}.png")
        lines_c.append(f"{t + 0.004:.6f} rgb/{t:.6f}.png")
        gt.append(f"{t:.6f} {poses[i][0, 3]} {poses[i][1, 3]} {poses[i][2, 3]} 0 0 0 1")
    (folder / "depth.txt").write_text("# depth\n" + "\n".join(lines_d) + "\n")
    (folder / "rgb.txt").write_text("# rgb\n" + "\n".join(lines_c) + "\n")
    (folder / "groundtruth.txt").write_text("\n".join(gt) + "\n")


def test_redwood(tmp_path: Path) -> None:
    poses = _synth.write_redwood(tmp_path / "rw", n=3, size_wh=(64, 48))
    assert detect_layout(tmp_path / "rw") == "redwood"
    seq = open_rgbd(tmp_path / "rw")
    frames = list(seq)
    assert len(frames) == 3 and seq.skipped == []
    f = frames[0]
    assert isinstance(f, RGBDFrame) and f.depth_m.dtype == np.float32 and f.rgb is not None
    assert f.camera.resolution_wh == (64, 48)
    assert np.allclose(f.camera.K, _synth.depth_camera(64, 48).K, atol=1e-9)
    assert seq.reference is not None
    assert np.allclose(seq.reference.world_from_cam, poses, atol=1e-8)
    assert frames[1].timestamp_s == pytest.approx(1 / 30)


def test_tum_with_groundtruth(tmp_path: Path) -> None:
    folder = tmp_path / "rgbd_dataset_freiburg1_test"
    _tum(folder, [10.0, 10.033, 10.066])
    seq = open_rgbd(folder)
    assert seq.layout == "tum"
    assert seq.camera.K[0, 0] == pytest.approx(517.3)  # TUM's published freiburg1 value
    frames = list(seq)
    assert [f.timestamp_s for f in frames] == [10.0, 10.033, 10.066]
    # 5000 units per metre: the depth comes back in metres.
    assert 0.5 < float(np.median(frames[0].depth_m[frames[0].depth_m > 0])) < 5.0
    assert seq.reference is not None and len(seq.reference) == 3


def test_tum_needs_intrinsics_when_unknown(tmp_path: Path) -> None:
    folder = tmp_path / "mystery"
    _tum(folder, [1.0, 1.1])
    with pytest.raises(ThermokitError, match="--intrinsics"):
        open_rgbd(folder)
    cam_file = tmp_path / "k.txt"
    cam_file.write_text("500 0 32\n0 500 24\n0 0 1\n")
    seq = open_rgbd(folder, intrinsics=cam_file)
    assert seq.camera.resolution_wh == (64, 48) and seq.camera.K[0, 0] == 500


def test_bad_frames_are_skipped_and_counted(tmp_path: Path) -> None:
    folder = tmp_path / "freiburg2_bad"
    _tum(folder, [1.0, 1.1, 1.2, 1.3, 1.4], bad={1: "zero", 3: "size"})
    # Duplicate and out-of-order timestamps appended to depth.txt.
    with (folder / "depth.txt").open("a") as f:
        f.write("1.400000 depth/1.400000.png\n1.250000 depth/1.200000.png\n")
    (folder / "depth" / "1.200000.png").write_bytes(b"\x89PNG garbage")
    seq = open_rgbd(folder)
    frames = list(seq)
    assert [f.timestamp_s for f in frames] == [1.0, 1.4]
    assert seq.skipped_counts == {
        "no_depth": 1,
        "unreadable": 1,
        "size_mismatch": 1,
        "duplicate_timestamp": 1,
        "out_of_order": 1,
    }


def test_nothing_readable_raises(tmp_path: Path) -> None:
    folder = tmp_path / "freiburg3_empty"
    _tum(folder, [1.0, 1.1], bad={0: "zero", 1: "zero"})
    with pytest.raises(ThermokitError, match=r"no usable RGB-D frame.*2 no_depth"):
        list(open_rgbd(folder))


def test_frame_layout(tmp_path: Path) -> None:
    depth, rgb, poses = _frames(3)
    for i in range(3):
        raw = np.rint(depth[i] * 1000).astype(np.uint16)
        raw[0, 0] = 65535  # 7-Scenes' "no data"
        cv2.imwrite(str(tmp_path / f"frame-{i:06d}.depth.png"), raw)
        cv2.imwrite(
            str(tmp_path / f"frame-{i:06d}.color.png"), cv2.cvtColor(rgb[i], cv2.COLOR_RGB2BGR)
        )
        np.savetxt(tmp_path / f"frame-{i:06d}.pose.txt", poses[i])
    k = _synth.depth_camera(64, 48).K
    np.savetxt(tmp_path / "camera-intrinsics.txt", k)
    seq = open_rgbd(tmp_path)
    frames = list(seq)
    assert seq.layout == "frames" and len(frames) == 3
    assert frames[0].depth_m[0, 0] == 0.0
    assert np.allclose(
        frames[2].depth_m[5:, 5:], np.rint(depth[2][5:, 5:] * 1000) / 1000, atol=1e-6
    )
    assert seq.reference is not None and np.allclose(seq.reference.world_from_cam, poses)


def test_recording(tmp_path: Path) -> None:
    info = _synth.write_recording(
        tmp_path / "rec", n_depth=3, size_wh=(64, 48), thermal_wh=(32, 24)
    )
    seq = open_rgbd(tmp_path / "rec")
    frames = list(seq)
    assert seq.layout == "recording" and len(frames) == 3 and len(seq) == 3
    assert frames[0].rgb is not None and frames[0].rgb.shape == (48, 64, 3)
    assert seq.reference is not None
    assert np.allclose(seq.reference.world_from_cam, info["poses"], atol=tol.MAP_TRAJECTORY_IO_M)
    depth_only = list(open_rgbd(tmp_path / "rec", colour_camera=None))
    assert depth_only[0].rgb is None
    with pytest.raises(ThermokitError, match="--depth-camera"):
        open_rgbd(tmp_path / "rec", depth_camera="kinect")


def test_unknown_layout_and_bad_options(tmp_path: Path) -> None:
    with pytest.raises(ThermokitError, match="no RGB-D layout"):
        detect_layout(tmp_path)
    with pytest.raises(ThermokitError, match="not a folder"):
        detect_layout(tmp_path / "missing")
    with pytest.raises(ThermokitError, match="frame_rate"):
        open_rgbd(tmp_path, frame_rate=0)
    with pytest.raises(ThermokitError, match="depth_scale"):
        open_rgbd(tmp_path, depth_scale=-1)


def test_frame_validation() -> None:
    cam = _synth.depth_camera(8, 6)
    with pytest.raises(ThermokitError, match="float metres"):
        RGBDFrame(np.zeros((6, 8), np.uint16), None, 0.0, 0, cam)
    with pytest.raises(ThermokitError, match="register the colour"):
        RGBDFrame(np.zeros((6, 8), np.float32), np.zeros((3, 4, 3), np.uint8), 0.0, 0, cam)
    f = RGBDFrame(np.full((6, 8), np.nan, np.float32), None, 0.0, 0, cam)
    assert f.valid_fraction == 0.0 and np.all(f.depth_m == 0)


def test_intrinsics_files(tmp_path: Path) -> None:
    p = tmp_path / "c.json"
    p.write_text(
        '{"width": 640, "height": 480, "intrinsic_matrix": [525, 0, 0, 0, 525, 0, 319.5, 239.5, 1]}'
    )
    cam = read_intrinsics(p)
    assert cam.resolution_wh == (640, 480) and cam.K[0, 2] == 319.5
    with pytest.raises(ThermokitError, match="does not exist"):
        read_intrinsics(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ThermokitError, match="PinholeCameraIntrinsic"):
        read_intrinsics(bad)


def test_livingroom(shared_data: Path) -> None:
    seq = open_rgbd(shared_data / "rgbd" / "livingroom1_micro")
    assert seq.layout == "redwood" and len(seq) == 211
    assert seq.camera.K[0, 0] == 525.0 and seq.camera.resolution_wh == (640, 480)
    assert seq.reference is not None and len(seq.reference) == 211
    first = next(iter(seq))
    valid = first.depth_m[first.depth_m > 0]
    assert valid.min() > 0.6 and valid.max() < 3.5


def test_time_offsets_of_both_writers(tmp_path: Path) -> None:
    from thermokit.mapping import read_time_offset

    sim = tmp_path / "sim.yaml"
    sim.write_text(
        "reference_clock: depth\n"
        "definition: timestamp_s = capture_time_s + offset_s + delay_s (thermal only)\n"
        "thermal: {offset_s: 0.03}\nrgb: {offset_s: -0.004}\n"
    )
    assert read_time_offset(sim, "thermal") == pytest.approx(-0.03)
    assert read_time_offset(sim, "rgb") == pytest.approx(0.004)
    minus = tmp_path / "minus.yaml"
    minus.write_text("thermal_minus_depth_offset_s: 0.02\n")
    assert read_time_offset(minus, "thermal") == pytest.approx(-0.02)
    cal = tmp_path / "cal.yaml"
    cal.write_text(
        "# t_reference = t_camera + offset_s\ncamera: thermal\nreference: depth\noffset_s: 0.0125\n"
    )
    assert read_time_offset(cal, "thermal") == pytest.approx(0.0125)
    with pytest.raises(ThermokitError, match="calibrates camera 'thermal'"):
        read_time_offset(cal, "lwir")
    (tmp_path / "none.yaml").write_text("foo: 1\n")
    with pytest.raises(ThermokitError, match="--time-offset"):
        read_time_offset(tmp_path / "none.yaml", "thermal")
