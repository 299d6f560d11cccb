"""VideoWriter: RGB in, mp4v on disk, sizes fixed, clear errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.tolerances import VIDEO_CODEC_LEVELS
from thermokit import InvalidInputError, ThermokitIOError
from thermokit.viz import VideoWriter


def read_back(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    cap.release()
    return frames


def test_writes_rgb_frames(tmp_path: Path) -> None:
    path = tmp_path / "out.mp4"
    red = np.zeros((48, 64, 3), np.uint8)
    red[:] = (220, 30, 30)
    with VideoWriter(path, 10.0) as video:
        for _ in range(5):
            video.write(red)
        assert video.size_wh == (64, 48) and video.frames_written == 5
    frames = read_back(path)
    assert len(frames) == 5
    assert frames[0].shape == (48, 64, 3)
    centre = frames[2][16:32, 16:48].reshape(-1, 3).mean(axis=0)
    assert np.allclose(centre, (220, 30, 30), atol=VIDEO_CODEC_LEVELS)  # red stays red


def test_odd_sizes_are_padded_not_cropped(tmp_path: Path) -> None:
    path = tmp_path / "odd.mp4"
    grey = np.full((49, 65), 128, np.uint8)
    with VideoWriter(path, 5.0, size_wh=(65, 49)) as video:
        video.write(grey)
        video.write(grey)
    frames = read_back(path)
    assert len(frames) == 2 and frames[0].shape == (50, 66, 3)


def test_changing_size_is_refused(tmp_path: Path) -> None:
    with VideoWriter(tmp_path / "a.mp4", 10.0) as video:
        video.write(np.zeros((32, 32, 3), np.uint8))
        with pytest.raises(InvalidInputError, match="cannot change size"):
            video.write(np.zeros((32, 48, 3), np.uint8))


def test_bad_frames_and_closed_writer(tmp_path: Path) -> None:
    video = VideoWriter(tmp_path / "b.mp4", 10.0)
    with pytest.raises(InvalidInputError, match="uint8 RGB"):
        video.write(np.zeros((32, 32, 3), np.float32))
    with pytest.raises(InvalidInputError, match="uint8 RGB"):
        video.write(np.zeros((32, 32, 4), np.uint8))
    video.close()
    video.close()  # idempotent
    with pytest.raises(ThermokitIOError, match="closed"):
        video.write(np.zeros((32, 32, 3), np.uint8))


def test_cannot_open(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match="does not exist"):
        VideoWriter(tmp_path / "missing" / "v.mp4", 10.0)
    with pytest.raises(ThermokitIOError, match=r"could not open .*mp4v"):
        VideoWriter(tmp_path / "v.unknownext", 10.0, size_wh=(32, 32))
    with pytest.raises(ThermokitIOError, match="is a directory"):
        VideoWriter(tmp_path, 10.0)
    with pytest.raises(InvalidInputError, match="fps"):
        VideoWriter(tmp_path / "v.mp4", 0.0)
    with pytest.raises(InvalidInputError, match=r"size_wh must be positive, got \(0, 32\)"):
        VideoWriter(tmp_path / "v.mp4", 10.0, size_wh=(0, 32))
    with pytest.raises(InvalidInputError, match="fourcc"):
        VideoWriter(tmp_path / "v.mp4", 10.0, fourcc="mp4")
