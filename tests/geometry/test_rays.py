import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from thermokit import InvalidInputError
from thermokit.geometry import intersect_rays_plane


def test_ground_plane_known_value():
    # camera 2 m up looking 45° down along +x hits the ground at x = 2
    pts, s, valid = intersect_rays_plane([0.0, 0.0, 2.0], [[1.0, 0.0, -1.0]], [0.0, 0.0, 1.0], 0.0)
    assert valid.tolist() == [True]
    assert np.allclose(pts, [[2.0, 0.0, 0.0]])
    assert s[0] == pytest.approx(2.0)


def test_parallel_and_backward_rays_are_invalid():
    pts, s, valid = intersect_rays_plane(
        np.tile([0.0, 0.0, 2.0], (3, 1)),
        [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]],
        [0, 0, 1],
        0.0,
    )
    assert valid.tolist() == [False, False, True]
    assert np.isnan(pts[0]).all() and np.isnan(pts[1]).all()
    assert np.isnan(s[:2]).all()


@given(st.floats(0.1, 20), st.floats(-np.pi, np.pi), st.floats(0.05, 1.4), st.floats(-3, 3))
def test_hit_lies_on_plane_and_ray(height, azimuth, depression, offset):
    d = np.array([[np.cos(azimuth), np.sin(azimuth), -np.tan(depression)]])
    origin = np.array([0.5, -0.2, offset + height])
    pts, s, valid = intersect_rays_plane(origin, d, [0, 0, 2.0], 2.0 * offset)
    assert valid[0]
    assert pts[0, 2] == pytest.approx(offset, abs=1e-9)
    assert np.allclose(pts[0], origin + s[0] * d[0])


def test_empty_and_errors():
    pts, s, valid = intersect_rays_plane([0, 0, 1.0], np.zeros((0, 3)), [0, 0, 1], 0)
    assert pts.shape == (0, 3) and s.shape == (0,) and valid.shape == (0,)
    with pytest.raises(InvalidInputError, match="non-zero"):
        intersect_rays_plane([0, 0, 1.0], [[1, 0, 0]], [0, 0, 0], 0)
    with pytest.raises(InvalidInputError, match="rows"):
        intersect_rays_plane(np.zeros((2, 3)), np.ones((3, 3)), [0, 0, 1], 0)
    with pytest.raises(InvalidInputError, match="non-finite"):
        intersect_rays_plane([0, 0, 1.0], [[np.nan, 0, 0]], [0, 0, 1], 0)
