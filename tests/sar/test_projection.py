"""SarProjection against ray-cast truth: plane, occlusion, z-buffer, backends, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from tests import tolerances as tol
from tests.sar import _scene
from thermokit import InvalidInputError
from thermokit.camera import PinholeCamera, RadTanDistortion
from thermokit.sar import ColourScale, SarProjection, SarSetup


@pytest.fixture(scope="module")
def setup() -> SarSetup:
    return _scene.small_setup()


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_plane_matches_ray_cast_truth(setup: SarSetup, backend: str) -> None:
    depth, thermal = _scene.plane_frames(setup)
    out = SarProjection(setup, ColourScale(0, 60), backend=backend)(depth, thermal)
    truth_c, truth_z = _scene.plane_projector_truth(setup)
    covered = np.isfinite(out.projector_z_m)
    # away from the cloud's outline (interpolation at the border is one-sided)
    inner = ndimage.binary_erosion(covered, iterations=3) & np.isfinite(out.temperature_c)
    assert inner.sum() > 0.3 * inner.size
    rel_z = np.abs(out.projector_z_m[inner] - truth_z[inner]) / truth_z[inner]
    assert rel_z.max() < tol.SAR_PLANE_Z_REL
    err = np.abs(out.temperature_c[inner] - truth_c[inner])
    assert err.max() < tol.SAR_PLANE_TEMPERATURE_C
    # every pixel without a surface is black and counted
    assert out.stats.blank_pixels == int((~covered).sum())
    assert not out.image_rgb[~covered].any()
    # the per-point temperatures: the field at each depth point
    pts = out.points_depth.reshape(-1, 3).astype(np.float64)
    t = out.point_temperature_c.ravel()
    ok = np.isfinite(t)
    assert ok.mean() > 0.5
    # (the outer half pixel of the thermal image is clamped, not interpolated: leave it out)
    p_t = pts @ setup.thermal_from_depth[:3, :3].T + setup.thermal_from_depth[:3, 3]
    uv, valid = setup.thermal.project(np.nan_to_num(p_t, nan=-1.0), return_valid=True)
    ok &= valid & setup.thermal.in_image(np.nan_to_num(uv, nan=-9.0), margin_px=1.5)
    assert np.abs(t[ok] - _scene.field_c(pts[ok])).max() < tol.SAR_PLANE_TEMPERATURE_C


@pytest.mark.parametrize("splat", ["mesh", "square"])
def test_backends_agree(setup: SarSetup, splat: str) -> None:
    depth, thermal = _scene.layered_frames(setup)
    depth[5:9, 10:30] = np.nan  # a hole
    a = SarProjection(setup, backend="numba", splat=splat)(depth, thermal)
    b = SarProjection(setup, backend="numpy", splat=splat)(depth, thermal)
    assert a.stats == b.stats
    both = np.isfinite(a.temperature_c) & np.isfinite(b.temperature_c)
    assert np.array_equal(np.isfinite(a.temperature_c), np.isfinite(b.temperature_c))
    assert (
        np.abs(a.temperature_c[both] - b.temperature_c[both]).max() < tol.SAR_BACKEND_TEMPERATURE_C
    )
    assert np.array_equal(np.isinf(a.projector_z_m), np.isinf(b.projector_z_m))


def test_occlusion_from_the_thermal_view(setup: SarSetup) -> None:
    # a wide thermal baseline: the plate's thermal shadow on the wall is ~9 depth pixels wide
    wide = setup.thermal_from_depth.copy()
    wide[0, 3] = 0.3
    setup = SarSetup(setup.depth, setup.thermal, setup.projector, wide,
                     setup.projector_from_depth)  # fmt: skip
    depth, thermal = _scene.layered_frames(setup)
    out = SarProjection(setup)(depth, thermal)
    pts = out.points_depth.reshape(-1, 3).astype(np.float64)
    hidden = _scene.hidden_from_thermal(setup, pts).reshape(depth.shape)
    no_temp = np.isnan(out.point_temperature_c)
    # compare away from the shadow's outline (one thermal pixel there is mixed)
    core_hidden = ndimage.binary_erosion(hidden, iterations=2)
    core_seen = ndimage.binary_erosion(~hidden, iterations=2)
    assert core_hidden.sum() > 20
    assert no_temp[core_hidden].all()
    wall = (depth > 1.5) & core_seen
    seen_wall = wall & ~no_temp
    assert seen_wall.sum() > 0.9 * wall.sum()
    # the wall points the thermal camera sees are the wall's temperature, not the plate's
    t = out.point_temperature_c[ndimage.binary_erosion(seen_wall, iterations=2)]
    assert np.abs(t - _scene.WALL_C).max() < 0.5
    assert out.stats.occluded >= int(core_hidden.sum())


def test_projector_z_buffer_nearest_wins(setup: SarSetup) -> None:
    depth, thermal = _scene.layered_frames(setup)
    out = SarProjection(setup, ColourScale(10, 60))(depth, thermal)
    plate = _scene.projector_sees_plate(setup)
    core = ndimage.binary_erosion(plate, iterations=3)
    assert core.sum() > 50
    # wall points project onto those pixels too, but the plate is nearer
    assert np.abs(out.projector_z_m[core] - 1.0).max() < 0.1
    # the temperature: the plate's, away from its outline in the coarse thermal image (the
    # bilinear sample mixes wall and plate within one thermal pixel ≈ 8 projector pixels)
    inner = ndimage.binary_erosion(plate, iterations=16)
    assert inner.sum() > 50
    assert np.abs(out.temperature_c[inner] - _scene.PLATE_C).max() < 0.5
    colour = ColourScale(10, 60)(np.array([_scene.PLATE_C]))[0]
    assert (out.image_rgb[inner] == colour).all()


@pytest.mark.parametrize("splat", ["mesh", "square"])
def test_no_holes_when_the_projector_is_denser(setup: SarSetup, splat: str) -> None:
    # a projector with 4× the depth camera's angular resolution: a continuous plane stays
    # covered without holes (splatting the points alone would leave most pixels empty)
    dense = PinholeCamera.from_hfov((640, 384), 40.0)
    s = SarSetup(setup.depth, setup.thermal, dense, setup.thermal_from_depth,
                 setup.projector_from_depth)  # fmt: skip
    depth, thermal = _scene.plane_frames(s)
    out = SarProjection(s, splat=splat)(depth, thermal)
    covered = np.isfinite(out.projector_z_m)
    filled = ndimage.binary_fill_holes(covered)
    assert covered.sum() > 0.3 * covered.size
    assert (filled & ~covered).sum() == 0


def test_depth_holes_are_blank_and_counted(setup: SarSetup) -> None:
    depth, thermal = _scene.plane_frames(setup)
    depth[20:24, 30:34] = np.nan
    depth[0, 0] = 0.0
    depth[1, 1] = np.inf
    out = SarProjection(setup)(depth, thermal)
    assert out.stats.depth_holes == 16 + 2
    assert np.isnan(out.points_depth[20:24, 30:34]).all()
    full = SarProjection(setup)(*_scene.plane_frames(setup))
    assert out.stats.blank_pixels > full.stats.blank_pixels


def test_bad_input(setup: SarSetup) -> None:
    depth, thermal = _scene.plane_frames(setup)
    sp = SarProjection(setup)
    with pytest.raises(InvalidInputError, match="depth image must be"):
        sp(depth[:-1], thermal)
    with pytest.raises(InvalidInputError, match="divide raw units by the depth scale"):
        sp((depth * 1000).astype(np.uint16), thermal)
    with pytest.raises(InvalidInputError, match="thermal image must be"):
        sp(depth, thermal.T)
    with pytest.raises(InvalidInputError, match=r"ThermalFrame\.celsius"):
        sp(depth, thermal.astype(np.uint16))
    with pytest.raises(InvalidInputError, match="calibrate the projector at the resolution"):
        SarProjection(setup, projector_resolution_wh=(1920, 1080))
    with pytest.raises(InvalidInputError, match="backend"):
        SarProjection(setup, backend="cuda")
    with pytest.raises(InvalidInputError, match="splat must be one of"):
        SarProjection(setup, splat="disc")
    with pytest.raises(InvalidInputError, match="min_depth_m"):
        SarProjection(setup, min_depth_m=3.0, max_depth_m=1.0)
    with pytest.raises(InvalidInputError, match="max_triangle_px"):
        SarProjection(setup, max_triangle_px=0)


def test_fourteen_coefficient_lens_needs_numpy(setup: SarSetup) -> None:
    coeffs = [-0.2, 0.05, 0.001, -0.001, 0.0, 0, 0, 0, 0.001, 0, 0.001, 0, 0, 0]
    thermal = PinholeCamera.from_hfov((40, 30), 62.0, RadTanDistortion(coeffs))
    s = SarSetup(setup.depth, thermal, setup.projector, setup.thermal_from_depth,
                 setup.projector_from_depth)  # fmt: skip
    with pytest.raises(InvalidInputError, match="backend='numpy'"):
        SarProjection(s)
    depth, th = _scene.plane_frames(s)
    out = SarProjection(s, backend="numpy")(depth, th)
    assert np.isfinite(out.temperature_c).any()


def test_square_splat_on_the_plane(setup: SarSetup) -> None:
    # the square splat paints each pixel with one point's temperature: within the field's
    # change over one depth pixel of the truth, and it covers at least the mesh's pixels
    depth, thermal = _scene.plane_frames(setup)
    mesh = SarProjection(setup)(depth, thermal)
    sq = SarProjection(setup, splat="square")(depth, thermal)
    truth_c, _ = _scene.plane_projector_truth(setup)
    inner = ndimage.binary_erosion(np.isfinite(mesh.temperature_c), iterations=3)
    step_c = np.hypot(20.0, 12.0) * 1.3 / setup.depth.fx  # |∇T| · one depth pixel at 1.3 m
    assert np.abs(sq.temperature_c[inner] - truth_c[inner]).max() < step_c
    assert np.isfinite(sq.projector_z_m[np.isfinite(mesh.projector_z_m)]).all()
