import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.tolerances import ROUND_TRIP_PX
from thermokit import InvalidInputError
from thermokit.camera import CylindricalCamera


def test_known_directions_default_origin():
    pano = CylindricalCamera((800, 200))
    assert pano.focal_px == pytest.approx(800 / (2 * np.pi))
    # forward (+x) at the centre column, left (+y) a quarter to the left, rear at the seam
    dirs = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, -1.0, 0]])
    uv = pano.project(dirs)
    assert np.allclose(uv[:, 0], [400, 200, 0, 600])
    assert np.allclose(uv[:, 1], pano.cy)
    # 45° above the horizon lies focal_px rows above the horizon row
    assert pano.project([[1.0, 0, 1.0]])[0, 1] == pytest.approx(pano.cy - pano.focal_px)


@given(st.floats(-2000, 2000), st.floats(-100, 300))
def test_round_trip_and_cyclic_columns(u, v):
    pano = CylindricalCamera((770, 240), azimuth_origin_rad=0.3)
    uv = np.array([[u, v]])
    back = pano.project(pano.unproject(uv))
    assert back[0, 0] == pytest.approx(np.mod(u, 770), abs=ROUND_TRIP_PX) or abs(
        back[0, 0] - np.mod(u, 770)
    ) == pytest.approx(770, abs=ROUND_TRIP_PX)
    assert back[0, 1] == pytest.approx(v, abs=ROUND_TRIP_PX)
    assert 0 <= back[0, 0] < 770


def test_cyclic_du_wraps():
    pano = CylindricalCamera((100, 50))
    assert pano.cyclic_du(np.array([98.0]), np.array([2.0]))[0] == pytest.approx(4.0)
    assert pano.cyclic_du(np.array([2.0]), np.array([98.0]))[0] == pytest.approx(-4.0)
    assert pano.azimuth_from_u(np.array([0.0]))[0] == pytest.approx(np.pi)


def test_errors():
    pano = CylindricalCamera((100, 50))
    with pytest.raises(InvalidInputError, match="cylinder axis"):
        pano.project([[0.0, 0.0, 1.0]])
    _, valid = pano.project([[0.0, 0.0, 1.0], [1.0, 0, 0]], return_valid=True)
    assert valid.tolist() == [False, True]
    with pytest.raises(InvalidInputError, match="resolution_wh"):
        CylindricalCamera((0, 10))
    with pytest.raises(InvalidInputError, match="focal_px"):
        CylindricalCamera((10, 10), focal_px=-1)
