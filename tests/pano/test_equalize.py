"""Radiometric equalisation across the seams (8-bit AGC and °C frames)."""

from __future__ import annotations

import numpy as np
import pytest

from tests import tolerances as tol
from tests.pano._synth import scene_frames
from thermokit import InvalidInputError
from thermokit.pano import RadiometricEqualizer

# per camera: the AGC each camera applied (level = gain · °C + offset)
# (no saturation over the scene's 9 … 33 °C, so every overlap pixel carries information)
_AGC = {"cam0": (6.0, -40.0), "cam1": (7.5, -60.0), "cam2": (5.0, -10.0), "cam3": (6.6, -50.0)}


@pytest.fixture(scope="module")
def scene(rig, stitcher):
    return scene_frames(rig, stitcher.projection_radius_m)


def _agc_frames(scene: dict) -> dict:
    return {
        n: np.clip(np.rint(g * f + o), 0, 255).astype(np.uint8)
        for n, f in scene.items()
        for g, o in [_AGC[n]]
    }


def test_agc_frames_agree_at_the_seams_after_equalisation(stitcher, scene) -> None:
    frames = _agc_frames(scene)
    eq = RadiometricEqualizer(stitcher)
    result = eq.fit(frames)
    assert result.seam_mad_before > 10.0
    fixed = eq.apply(frames, result)
    after = eq.seam_difference(fixed)
    assert after < tol.EQUALIZE_RESIDUAL_LEVELS
    assert after < result.seam_mad_before / 10
    # gain ratios: camera k's corrected levels are gain_k · (g_k · T + o_k); agreement needs
    # gain_k · g_k equal for all cameras
    product = np.array([result.gains[i] * _AGC[n][0] for i, n in enumerate(stitcher.names)])
    assert np.ptp(product) / product.mean() < tol.EQUALIZE_GAIN_REL
    # default gauge: mean gain 1
    assert np.mean(result.gains) == pytest.approx(1.0, abs=1e-9)
    # the stitched panorama of the equalised frames has no seams left: its overlap pixels
    # agree with either camera alone
    pano = stitcher.compose(fixed).image.astype(float)
    for strip in stitcher._strips:
        a, b = (stitcher.names[k] for k in strip.cams)
        pa = stitcher.compose({a: fixed[a]}).image.astype(float)[:, strip.c0 : strip.c1]
        pb = stitcher.compose({b: fixed[b]}).image.astype(float)[:, strip.c0 : strip.c1]
        both = (stitcher._dist[list(strip.cams)][:, :, strip.c0 : strip.c1] >= 1).all(axis=0)
        assert np.mean(np.abs(pa - pb)[both]) < tol.EQUALIZE_RESIDUAL_LEVELS
        assert (
            np.mean(np.abs(pano[:, strip.c0 : strip.c1] - pa)[both]) < tol.EQUALIZE_RESIDUAL_LEVELS
        )


def test_reference_camera_keeps_its_levels(stitcher, scene) -> None:
    frames = _agc_frames(scene)
    result = RadiometricEqualizer(stitcher, reference="cam2").fit(frames)
    k = stitcher.names.index("cam2")
    assert result.gains[k] == 1.0 and result.offsets[k] == 0.0
    for i, n in enumerate(stitcher.names):  # gain_k · g_k = g_ref
        assert result.gains[i] * _AGC[n][0] == pytest.approx(
            _AGC["cam2"][0], rel=tol.EQUALIZE_GAIN_REL
        )


def test_robust_to_an_object_seen_by_one_camera_only(stitcher, scene) -> None:
    frames = _agc_frames(scene)
    clean = RadiometricEqualizer(stitcher).fit(frames)
    hot = frames["cam1"].copy()
    hot[90:170, 2:30] = 250  # a warm person in cam1's overlap with cam2 only (parallax)
    frames["cam1"] = hot
    result = RadiometricEqualizer(stitcher).fit(frames)
    np.testing.assert_allclose(result.gains, clean.gains, rtol=0.03)


def test_missing_camera_and_celsius_frames(stitcher, scene) -> None:
    frames = {n: f + (0.0 if n != "cam3" else 1.5) for n, f in scene.items()}  # cam3 biased
    frames = {n: f.astype(np.float32) for n, f in frames.items()}
    eq = RadiometricEqualizer(stitcher, reference="cam0")
    result = eq.fit(frames)
    k = stitcher.names.index("cam3")
    assert result.offsets[k] == pytest.approx(-1.5, abs=0.05)
    assert result.gains[k] == pytest.approx(1.0, abs=0.01)
    frames["cam1"] = None
    result = eq.fit(frames)
    j = stitcher.names.index("cam1")
    assert (result.gains[j], result.offsets[j]) == (1.0, 0.0)
    out = eq(frames)
    assert out["cam1"] is None and out["cam0"].dtype == np.float32
    assert eq.last is not None


def test_no_usable_pairs_is_not_an_error(stitcher, scene) -> None:
    only = {"cam0": _agc_frames(scene)["cam0"]}
    result = RadiometricEqualizer(stitcher).fit(only)
    assert np.all(result.gains == 1.0) and result.n_pairs == 0
    assert np.isnan(result.seam_mad_before)


def test_bad_parameters(stitcher) -> None:
    with pytest.raises(InvalidInputError, match="reference"):
        RadiometricEqualizer(stitcher, reference="cam7")
    with pytest.raises(InvalidInputError, match="smoothing"):
        RadiometricEqualizer(stitcher, smoothing=1.0)
    with pytest.raises(InvalidInputError, match="Stitcher"):
        RadiometricEqualizer("stitcher")  # type: ignore[arg-type]
