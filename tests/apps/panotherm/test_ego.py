"""Ego-motion: the panorama's own global shift and the vehicle's yaw rate."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from thermokit import InvalidInputError, ThermokitError
from thermokit.apps.panotherm import EgoMotion, PanoramaShift
from thermokit.camera import CylindricalCamera
from thermokit.geometry import transform_from
from thermokit.io import VehicleSignals

CAM = CylindricalCamera((480, 120), cy=60.0)


def _scene(rng: np.random.Generator) -> np.ndarray:
    """A cyclic, smooth background: (H, 2W) so that any window of W columns wraps."""
    base = cv2.GaussianBlur(rng.normal(10, 4, (120, 480)).astype(np.float32), (0, 0), 2.0)
    return np.concatenate([base, base], axis=1)


def _view(scene: np.ndarray, offset: float) -> np.ndarray:
    """The background moved by ``offset`` columns (to +u), sub-pixel by linear interpolation."""
    w = scene.shape[1] // 2
    x = (np.arange(w) - offset) % w
    i = np.floor(x).astype(int)
    a = (x - i).astype(np.float32)
    return scene[:, i] * (1 - a) + scene[:, (i + 1) % (2 * w)] * a


def test_recovers_subpixel_and_wrapping_shifts() -> None:
    scene = _scene(np.random.default_rng(1))
    est = PanoramaShift(CAM)
    offset = 0.0
    assert math.isnan(est.update(_view(scene, offset)))
    for step in (2.3, -4.6, 0.0, 11.0, 7.25):  # 11 + 7.25: the content wraps past column 0
        offset += step
        assert est.update(_view(scene, offset)) == pytest.approx(step, abs=0.1)


def test_people_and_rig_fixed_patterns_are_left_out() -> None:
    rng = np.random.default_rng(2)
    scene = _scene(rng)
    est = PanoramaShift(CAM)
    fpn = rng.normal(0, 0.1, (1, 480)).astype(np.float32)  # fixed to the rig (column FPN)
    offset = 0.0
    for f in range(6):
        img = _view(scene, offset) + fpn
        x = 200 - 8 * f  # a warm person walking against the turn
        img[30:90, x : x + 12] = 32.0
        got = est.update(img, exclude_xyxy=np.array([[x - 0.5, 29.5, x + 11.5, 89.5]]))
        if f:
            assert got == pytest.approx(3.0, abs=0.15)
        offset += 3.0


def test_no_texture_gives_nan_and_bad_input() -> None:
    est = PanoramaShift(CAM)
    flat = np.full((120, 480), 5.0, np.float32)
    est.update(flat)
    assert math.isnan(est.update(flat))
    est.reset()
    assert math.isnan(est.update(_view(_scene(np.random.default_rng(3)), 0.0)))
    with pytest.raises(InvalidInputError, match=r"\(120, 480\) panorama"):
        est.update(np.zeros((10, 10)))
    with pytest.raises(InvalidInputError, match="max_shift_px"):
        PanoramaShift(CAM, max_shift_px=300)
    with pytest.raises(InvalidInputError, match="whitening"):
        PanoramaShift(CAM, whitening=2.0)
    with pytest.raises(InvalidInputError, match="CylindricalCamera"):
        PanoramaShift("pano")  # type: ignore[arg-type]


def test_ego_motion_sources_and_sign() -> None:
    level = np.eye(4)
    signals = VehicleSignals([0.0, 1.0, 2.0], [0.5, 0.5, 0.5])
    ego = EgoMotion("auto", CAM, level, signals)
    assert ego.update(0.0, np.zeros((120, 480), np.float32)) == (0.0, "none")
    yaw, src = ego.update(0.1, np.zeros((120, 480), np.float32))
    assert src == "vehicle" and yaw == pytest.approx(0.05)
    # a left turn moves static content to +u (u = (θ0 − θ) W / 2π); an upside-down rig: −u
    assert ego.columns_from_yaw(2 * np.pi / 480) == pytest.approx(1.0)
    flipped = transform_from(np.diag([1.0, -1.0, -1.0]), np.zeros(3))
    assert EgoMotion("off", CAM, flipped).columns_from_yaw(2 * np.pi / 480) == pytest.approx(-1)
    # beyond the signals' time span auto falls back to the panorama
    scene = _scene(np.random.default_rng(4))
    ego.update(5.0, _view(scene, 0.0))
    yaw, src = ego.update(5.04, _view(scene, 4.0))
    assert src == "panorama" and ego.columns_from_yaw(yaw) == pytest.approx(4.0, abs=0.1)
    assert ego.counts == {"vehicle": 1, "panorama": 1, "none": 2}
    off = EgoMotion("off", CAM, level, signals)
    off.update(0.0, scene[:, :480])
    assert off.update(0.1, scene[:, :480]) == (0.0, "none")
    with pytest.raises(ThermokitError, match=r"put vehicle\.csv"):
        EgoMotion("vehicle", CAM, level)
    with pytest.raises(InvalidInputError, match="unknown ego_motion 'imu'"):
        EgoMotion("imu", CAM, level)
    with pytest.raises(InvalidInputError, match="read_vehicle_signals"):
        EgoMotion("auto", CAM, level, {"t": [0]})  # type: ignore[arg-type]
