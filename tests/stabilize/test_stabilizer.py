"""thermokit.stabilize.Stabilizer: maps a shaking camera's frames onto a reference frame."""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.camera import PinholeCamera
from thermokit.sim import Renderer, parking_scenario
from thermokit.stabilize import Stabilizer


def _residual(est: np.ndarray, true: np.ndarray, points: np.ndarray) -> float:
    a = cv2.perspectiveTransform(points[None], est)[0]
    b = cv2.perspectiveTransform(points[None], true)[0]
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


@pytest.fixture(scope="module")
def windy_mast() -> tuple[list[np.ndarray], list[np.ndarray], PinholeCamera, np.ndarray]:
    """Frames of the simulated parking mast in the wind and the true frame → reference maps."""
    sc = parking_scenario(3, 10.0)
    mast = sc.rig["thermal"]
    cam = PinholeCamera(mast.K, mast.resolution_wh)  # the node undistorts before stabilising
    renderer = Renderer(cam, supersample=1)
    rng = np.random.default_rng(3)
    k = np.asarray(cam.K, np.float64)
    s0 = sc.cam_shake(0.0)
    images, truth = [], []
    for t in np.arange(12) / 4.0:
        out = renderer.render(sc.scene, sc.world_from_cam("thermal", float(t)), float(t))
        images.append(out.temperature_c + rng.normal(0, 0.05, out.temperature_c.shape))
        truth.append(k @ s0.T @ sc.cam_shake(float(t)) @ np.linalg.inv(k))
    gx, gy = np.meshgrid(np.linspace(20, 300, 8), np.linspace(110, 232, 5))
    return images, truth, cam, np.c_[gx.ravel(), gy.ravel()].astype(np.float64)


@pytest.mark.parametrize("mode", ["homography", "rotation"])
def test_wind_shake_is_taken_out(windy_mast, mode) -> None:
    images, truth, cam, ground = windy_mast
    stab = Stabilizer(mode=mode, camera=cam, warp=False)
    shake, left = [], []
    for image, true in zip(images, truth, strict=True):
        out = stab.update(image.astype(np.float32))
        assert out.ok
        shake.append(_residual(np.eye(3), true, ground))
        left.append(_residual(out.ref_from_frame, true, ground))
    assert max(shake) > 1.0  # the mast really shakes by pixels
    assert np.sqrt(np.mean(np.square(left[1:]))) <= 0.3 and max(left) <= 0.5
    assert stab.failed == 0 and stab.frames == len(images)


def test_warped_frame_lands_on_the_reference(windy_mast) -> None:
    images, truth, _, _ = windy_mast
    stab = Stabilizer()
    ref = stab.update(images[0].astype(np.float32)).image
    worst = max(
        range(1, len(images)), key=lambda i: _residual(np.eye(3), truth[i], np.zeros((1, 2)))
    )
    raw = images[worst].astype(np.float32)
    out = stab.update(raw)
    assert out.image is not None and out.image.dtype == np.float32
    inner = (slice(20, -20), slice(20, -20))
    before = np.abs(raw - ref)[inner].mean()
    after = np.abs(out.image - ref)[inner].mean()
    assert after < 0.6 * before


def _texture(rng: np.random.Generator, shape=(240, 320)) -> np.ndarray:
    return cv2.GaussianBlur(rng.uniform(0, 255, shape).astype(np.float32), (0, 0), 2.0)


def _shifted(image: np.ndarray, dx: float, dy: float) -> np.ndarray:
    h, w = image.shape
    return cv2.warpAffine(image, np.float32([[1, 0, dx], [0, 1, dy]]), (w, h),
                          borderMode=cv2.BORDER_REFLECT)  # fmt: skip


def test_reference_is_refreshed_and_chained(rng) -> None:
    big = _texture(rng, (400, 520))
    stab = Stabilizer(refresh_shift_px=12.0, warp=False)
    shifts = np.arange(0, 61, 4.0)  # the camera drifts 60 px to the right, 4 px a frame
    for dx in shifts:
        out = stab.update(np.ascontiguousarray(_shifted(big, -dx, 0.5 * dx)[80:320, 100:420]))
        assert out.ok
    # pixel u of the last frame is u + (60, -30) in the first (reference) frame
    np.testing.assert_allclose(out.ref_from_frame[:2, 2], [60.0, -30.0], atol=0.3)
    np.testing.assert_allclose(out.ref_from_frame[:2, :2], np.eye(2), atol=2e-3)
    assert stab.refreshes >= 3


def test_lost_frame_keeps_the_last_map_and_counts(rng) -> None:
    base = _texture(rng)
    stab = Stabilizer(warp=False)
    stab.update(base)
    good = stab.update(_shifted(base, 1.5, -1.0))
    flat = stab.update(np.full_like(base, 128.0))  # a gust blurred the frame to nothing
    assert good.ok and not flat.ok and flat.inliers == 0 and stab.failed == 1
    np.testing.assert_allclose(flat.ref_from_frame, good.ref_from_frame)
    back = stab.update(_shifted(base, 2.0, 0.0))
    assert back.ok
    np.testing.assert_allclose(back.ref_from_frame[:2, 2], [-2.0, 0.0], atol=0.1)


def test_mask_picks_the_plane(rng) -> None:
    """Only the masked (lower) half follows the plane; the upper half moves on its own."""
    a, b = _texture(rng), _texture(rng)
    mask = np.zeros((240, 320), bool)
    mask[120:] = True

    def frame(k: int) -> np.ndarray:
        img = _shifted(a, 0.7 * k, 0.0)  # the plane: +0.7 px a frame
        img[:120] = _shifted(b, -2.0 * k, 1.0 * k)[:120]  # something else, elsewhere
        return img

    stab = Stabilizer(mask=mask, warp=False)
    for k in range(5):
        out = stab.update(frame(k))
    np.testing.assert_allclose(out.ref_from_frame[:2, 2], [-2.8, 0.0], atol=0.15)


def test_bad_input_is_refused(rng) -> None:
    with pytest.raises(InvalidInputError, match="camera=PinholeCamera"):
        Stabilizer(mode="rotation")
    with pytest.raises(InvalidInputError, match="mode must be one of"):
        Stabilizer(mode="affine")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="min_inliers"):
        Stabilizer(max_corners=10, min_inliers=20)
    with pytest.raises(InvalidInputError, match="refresh_fraction"):
        Stabilizer(refresh_fraction=1.5)
    stab = Stabilizer()
    stab.update(_texture(rng))
    with pytest.raises(InvalidInputError, match="one stabiliser per camera"):
        stab.update(_texture(rng, (120, 160)))
    with pytest.raises(InvalidInputError, match="shape"):
        stab.update(np.zeros((240, 320, 2), np.float32))
    with pytest.raises(InvalidInputError, match="mask has shape"):
        Stabilizer(mask=np.ones((10, 10), bool)).update(_texture(rng))
    cam = PinholeCamera.from_hfov((640, 480), 50.0)
    with pytest.raises(InvalidInputError, match="camera is 640x480"):
        Stabilizer(mode="rotation", camera=cam).update(_texture(rng))


def test_real_hand_held_thermal_video(shared_data: Path) -> None:
    """Consecutive frames of a real 382×288 hand-held thermal video: ≥ 200 inliers.

    The issue's figure, for nearly every pair.
    """
    from thermokit.io import read_image

    files = sorted((shared_data / "thermal_video" / "optris").glob("frame*.png"))[:30]
    inliers = []
    for a, b in itertools.pairwise(files):
        stab = Stabilizer(warp=False)
        stab.update(read_image(a))
        out = stab.update(read_image(b))
        inliers.append(out.inliers if out.ok else 0)
    assert np.median(inliers) >= 200 and np.mean(np.asarray(inliers) >= 200) >= 0.9
