"""The seam profile as the Localizer sees it: varying columns, cached vs exact rays."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.localize import Localizer
from thermokit.pano import ProfileRayModel, SeamRadiusProfile, Stitcher
from thermokit.sim import panotherm_rig, panotherm_vehicle_from_rig


@pytest.fixture(scope="module")
def stitcher() -> Stitcher:
    return Stitcher(panotherm_rig(np.random.default_rng(5)))


def _frames(st: Stitcher) -> dict[str, np.ndarray]:
    return {n: np.full((240, 320), 20.0, np.float32) for n in st.names}


def test_varying_columns(stitcher) -> None:
    model = ProfileRayModel(stitcher)
    assert model.fixed is stitcher and model.varying_columns is None
    u = float(np.mean(stitcher.overlap_columns()[1]))
    radius = SeamRadiusProfile(stitcher).update([u], [2.0], 0.0)
    pano = stitcher.compose(_frames(stitcher), radius_by_column=radius)
    model.use(radius, pano.source_camera)
    varying = model.varying_columns
    assert varying is not None and varying[int(u)]
    np.testing.assert_array_equal(varying, np.abs(1 / radius - 1 / 5.0) > 1e-4)
    # a camera missing changes the source map: those columns vary too, even without profile
    frames = _frames(stitcher)
    frames[stitcher.names[2]] = None  # type: ignore[assignment]
    pano = stitcher.compose(frames)
    model.use(None, pano.source_camera)
    changed = (pano.source_camera != stitcher.source_camera).any(axis=0)
    np.testing.assert_array_equal(model.varying_columns, changed)
    model.use(None)
    assert model.varying_columns is None
    with pytest.raises(InvalidInputError, match="int8 source_camera"):
        model.use(None, np.zeros((3, 3), np.int8))


def test_localizer_cache_follows_the_profile(stitcher) -> None:
    """Half-pixel boxes (the cache's lattice) localise as with uncached, exact rays."""
    vfr = panotherm_vehicle_from_rig()
    model = ProfileRayModel(stitcher)
    cached = Localizer(stitcher.camera, vfr, ray_model=model)
    w = stitcher.camera.width
    strips = stitcher.overlap_columns()
    centres = [float(np.mean(s)) for s in strips]
    radius = SeamRadiusProfile(stitcher).update(centres[:2], [2.0, 3.0], 0.0)
    boxes = []
    for c in centres:
        for off in (-20.0, -3.0, 0.0, 4.5, 30.0):  # in and around the profiled columns
            x = np.floor(c + off) + 0.5
            boxes.append([x - 6.0, 60.5, x + 6.0, 150.5])
    xyxy = np.array(boxes)
    plain = cached.localize(xyxy)["ground_xy_m"]  # fills the cache at the default radius
    pano = stitcher.compose(_frames(stitcher), radius_by_column=radius)
    model.use(radius, pano.source_camera)
    got = cached.localize(xyxy)["ground_xy_m"]
    exact = Stitcher(stitcher.rig, stitcher.camera)  # a fresh stitcher: nothing cached

    class Direct:  # the profiled rays, never cached
        camera = stitcher.camera

        def rays(self, uv):
            return exact.rays(uv, radius, pano.source_camera)

    want = Localizer(stitcher.camera, vfr, ray_model=Direct()).rays_vehicle
    direct = Localizer(stitcher.camera, vfr, ray_model=Direct())
    direct._rays_cached = lambda uv: want(uv)  # type: ignore[method-assign]
    np.testing.assert_allclose(got, direct.localize(xyxy)["ground_xy_m"], atol=1e-9)
    moved = np.hypot(*(got - plain).T)
    assert moved.max() > 0.01  # the profile does change positions near the people ...
    far = np.array([abs(off) == 30.0 for _ in centres for off in (-20.0, -3.0, 0.0, 4.5, 30.0)])
    profiled = np.abs(1 / radius - 0.2) > 1e-4
    untouched = ~profiled[np.mod(np.rint((xyxy[:, 0] + xyxy[:, 2]) / 2).astype(int), w)] & far
    assert untouched.sum() >= 2
    np.testing.assert_allclose(got[untouched], plain[untouched], atol=1e-12)  # ... only there
