"""The Kinect-like depth model on synthetic planes: z² noise, quantisation, holes, shadows."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit.sim._room_depth import DepthNoise, kinect_depth

F_PX = 575.0
H, W = 120, 400


def _depth(z: np.ndarray, cos_i: float | np.ndarray = 1.0, drop: float = 0.0, seed: int = 0,
           params: DepthNoise | None = None) -> np.ndarray:  # fmt: skip
    cos = np.broadcast_to(np.float32(cos_i), z.shape).astype(np.float32)
    return kinect_depth(z.astype(np.float32), cos, np.full(z.shape, drop, np.float32), F_PX,
                        np.random.default_rng(seed), params)  # fmt: skip


def test_noise_grows_with_the_square_of_depth() -> None:
    sig = []
    for z0 in (1.0, 3.0):
        d = _depth(np.full((H, W), z0))
        valid = d > 0
        assert valid.mean() > 0.95
        sig.append(float(np.std(d[valid] - z0)))
        assert abs(float(np.mean(d[valid])) - z0) < 0.1 * sig[-1] + 1e-3  # unbiased
    ratio = sig[1] / sig[0]
    assert 6.0 < ratio < 12.0, ratio  # (3 / 1)² = 9
    # Khoshelham & Elberink's σ_z ≈ 1.4 mm · z² within a factor of two
    assert 0.0007 < sig[0] < 0.003


def test_depth_is_quantised_in_disparity() -> None:
    p = DepthNoise()
    d = _depth(np.full((H, W), 2.0))
    disparity = F_PX * p.baseline_m / d[d > 0]
    steps = disparity * p.subpixel
    assert np.allclose(steps, np.rint(steps), atol=1e-3)
    assert len(np.unique(np.rint(steps))) < 20  # few distinct levels on a flat wall


def test_holes_out_of_range_grazing_dropout_and_no_nan() -> None:
    z = np.full((H, W), 2.0, np.float32)
    z[:, :50] = 5.0  # beyond 4.5 m
    z[:, 50:100] = 0.3  # nearer than the minimum range
    z[:, 100:150] = np.nan
    z[:, 150:200] = np.inf
    cos = np.ones((H, W), np.float32)
    cos[:, 200:250] = np.cos(np.deg2rad(86.0))  # beyond the grazing limit
    d = _depth(z, cos)
    assert not np.isnan(d).any()
    assert np.all(d[:, 2:248] == 0)  # (a 2 px margin: lateral jitter reads the neighbour)
    assert (d[:, 252:] > 0).mean() > 0.95
    glass = _depth(np.full((H, W), 2.0), drop=0.35)
    assert 0.3 < (glass == 0).mean() < 0.42


def test_projector_shadow_left_of_a_foreground_object() -> None:
    z = np.full((H, W), 3.0, np.float32)
    z[:, 200:300] = 1.5
    params = DepthNoise(lateral_sigma_px=0.0, flying_fraction=0.0, edge_dropout=0.0)
    d = _depth(z, params=params)
    width = F_PX * params.baseline_m * (1 / 1.5 - 1 / 3.0)  # 14.4 px
    shadow = d[:, int(np.ceil(200 - width + 1)) : 199]
    assert (shadow == 0).mean() > 0.99
    assert (d[:, 302 : 302 + int(width)] > 0).mean() > 0.99  # the right side is lit
    assert (d[:, 150:180] > 0).mean() > 0.99


def test_flying_pixels_lie_between_the_two_sides_of_an_edge() -> None:
    z = np.full((H, W), 3.0, np.float32)
    z[:, 200:] = 1.5
    d = _depth(z, params=DepthNoise(flying_fraction=1.0, edge_dropout=0.0))
    mid = d[:, 195:205]
    between = (mid > 1.6) & (mid < 2.9)
    assert between.sum() > 0.3 * H  # about one flying pixel per row and edge


def test_same_generator_same_image() -> None:
    z = np.full((H, W), 2.0)
    assert np.array_equal(_depth(z, seed=3), _depth(z, seed=3))
    assert not np.array_equal(_depth(z, seed=3), _depth(z, seed=4))


@pytest.mark.parametrize("z0", [0.8, 4.0])
def test_near_and_far_planes_keep_their_mean(z0: float) -> None:
    d = _depth(np.full((H, W), z0), seed=1)
    assert abs(float(np.median(d[d > 0])) - z0) < 0.01 * z0 * z0 + 0.002
