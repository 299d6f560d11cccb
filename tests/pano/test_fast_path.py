"""The stacked (all cameras present) path: same panorama as the per-run reference, no aliasing."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.pano._synth import scene_frames
from thermokit import InvalidInputError
from thermokit.pano import Stitcher
from thermokit.pano._compose import compose_runs


def _reference(stitcher: Stitcher, frames: dict[str, np.ndarray]) -> np.ndarray:
    """The per-run path (fixed-point tables per core / strip, blendLinear per strip)."""
    images = [frames[n] for n in stitcher.names]
    dtype = images[0].dtype
    out = np.empty((stitcher.camera.height, stitcher.camera.width), dtype)
    return compose_runs(
        stitcher._tables, images, dtype, out, stitcher._interp, stitcher._strip_buffers
    )


def _textured_u8(rig, seed: int) -> dict[str, np.ndarray]:
    """Per camera uint8 frames with structure at every scale (blurred noise + the scene)."""
    rng = np.random.default_rng(seed)
    smooth = scene_frames(rig, 5.0)
    out = {}
    for name, t in smooth.items():
        noise = cv2.GaussianBlur(rng.normal(0, 40, t.shape).astype(np.float32), (0, 0), 1.2)
        out[name] = np.clip((t - 5) * 7 + noise + 40, 0, 255).astype(np.uint8)
    return out


def test_uint8_fast_path_within_one_level_of_reference(rig, stitcher) -> None:
    for seed in (1, 2):
        frames = _textured_u8(rig, seed)
        fast = stitcher.compose(frames).image
        ref = _reference(stitcher, frames)
        diff = np.abs(fast.astype(np.int32) - ref)
        assert diff.max() <= 1
        assert np.mean(diff > 0) < 0.2  # mostly identical; ±1 from sub-pixel rounding
        # it is not the reference path by accident: the tables differ (float vs 1/32 px)
        assert fast.dtype == np.uint8 and fast.shape == ref.shape


def test_float_fast_path_matches_reference_on_degrees(rig, stitcher) -> None:
    frames = scene_frames(rig, stitcher.projection_radius_m)
    fast = stitcher.compose(frames).image
    ref = _reference(stitcher, frames)
    # the reference quantises source positions to 1/32 px: ≤ |∇T| / 64 per axis
    grad = max(
        max(np.abs(np.diff(f, axis=1)).max(), np.abs(np.diff(f, axis=0)).max())
        for f in frames.values()
    )
    tol = 2 * grad / 64 + 1e-4
    assert np.abs(fast - ref).max() <= tol
    # and against textured °C frames (steep gradients)
    rng = np.random.default_rng(3)
    rough = {
        n: (f + cv2.GaussianBlur(rng.normal(0, 3, f.shape).astype(np.float32), (0, 0), 1.0))
        for n, f in frames.items()
    }
    grad = max(
        max(np.abs(np.diff(f, axis=1)).max(), np.abs(np.diff(f, axis=0)).max())
        for f in rough.values()
    )
    assert np.abs(stitcher.compose(rough).image - _reference(stitcher, rough)).max() <= (
        2 * grad / 64 + 1e-4
    )


def test_preallocated_output_is_reused_without_aliasing(rig, stitcher) -> None:
    a, b = _textured_u8(rig, 4), _textured_u8(rig, 5)
    fresh_a, fresh_b = stitcher.compose(a).image, stitcher.compose(b).image
    assert not np.array_equal(fresh_a, fresh_b)
    out = np.empty_like(fresh_a)
    pa = stitcher.compose(a, out=out)
    assert pa.image is out and np.array_equal(out, fresh_a)
    pb = stitcher.compose(b, out=out)
    assert np.array_equal(pb.image, fresh_b)
    assert np.array_equal(stitcher.compose(a, out=out).image, fresh_a)
    # without out every panorama owns its image: an earlier one is never overwritten
    p1 = stitcher.compose(a)
    p2 = stitcher.compose(b)
    assert np.array_equal(p1.image, fresh_a) and np.array_equal(p2.image, fresh_b)
    assert not np.shares_memory(p1.image, p2.image)
    # the stack buffers are per dtype: interleaving °C and uint8 does not mix them
    c = scene_frames(rig, 5.0)
    pc = stitcher.compose(c).image
    assert np.array_equal(stitcher.compose(a).image, fresh_a)
    np.testing.assert_array_equal(stitcher.compose(c).image, pc)
    # frames changed in place after composing do not change the panorama
    a2 = {k: v.copy() for k, v in a.items()}
    pano = stitcher.compose(a2)
    for v in a2.values():
        v[:] = 0
    assert np.array_equal(pano.image, fresh_a)


def test_out_of_the_wrong_shape_or_dtype_raises(stitcher) -> None:
    frames = {n: np.zeros((240, 320), np.uint8) for n in stitcher.names}
    w, h = stitcher.camera.resolution_wh
    for bad in (
        np.empty((h, w), np.float32),
        np.empty((h + 1, w), np.uint8),
        np.empty((w, h), np.uint8).T,
        [[0]],
    ):
        with pytest.raises(InvalidInputError, match="out must be a writeable"):
            stitcher.compose(frames, out=bad)
    ro = np.empty((h, w), np.uint8)
    ro.flags.writeable = False
    with pytest.raises(InvalidInputError, match="out=None"):
        stitcher.compose(frames, out=ro)
