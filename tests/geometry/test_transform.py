import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tests.tolerances import TRANSFORM_ATOL
from thermokit import InvalidInputError
from thermokit.geometry import (
    apply_transform,
    check_transform,
    invert_transform,
    quaternion_from_transform,
    rotate_vectors,
    rotation_angle_rad,
    rvec_tvec_from_transform,
    transform_from,
    transform_from_quaternion,
    transform_from_rvec_tvec,
)

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite)
rotvec = st.tuples(*(st.floats(-3, 3, allow_nan=False),) * 3)


def _t(rv, t):
    return transform_from(Rotation.from_rotvec(rv), t)


@given(rotvec, vec3)
def test_inverse_round_trip(rv, t):
    a_from_b = _t(rv, t)
    assert np.allclose(invert_transform(a_from_b) @ a_from_b, np.eye(4), atol=TRANSFORM_ATOL)
    assert np.allclose(a_from_b @ invert_transform(a_from_b), np.eye(4), atol=TRANSFORM_ATOL)


@given(rotvec, vec3, rotvec, vec3)
@settings(max_examples=50)
def test_composition_chains_names(rv1, t1, rv2, t2):
    world_from_rig, rig_from_cam = _t(rv1, t1), _t(rv2, t2)
    world_from_cam = world_from_rig @ rig_from_cam
    p_cam = np.array([[0.3, -1.0, 4.0], [1.0, 2.0, 3.0]])
    direct = apply_transform(world_from_cam, p_cam)
    chained = apply_transform(world_from_rig, apply_transform(rig_from_cam, p_cam))
    assert np.allclose(direct, chained, atol=1e-9)


@given(rotvec, vec3)
def test_rvec_and_quaternion_round_trips(rv, t):
    a = _t(rv, t)
    r, tv = rvec_tvec_from_transform(a)
    assert np.allclose(transform_from_rvec_tvec(r, tv), a, atol=TRANSFORM_ATOL)
    q, tq = quaternion_from_transform(a)
    assert q[3] >= 0
    assert np.allclose(transform_from_quaternion(q, tq), a, atol=TRANSFORM_ATOL)


def test_known_values():
    # 90° about z: x axis goes to y; translation added after rotation
    a = transform_from(Rotation.from_euler("z", 90, degrees=True), [1.0, 0.0, 0.0])
    assert np.allclose(apply_transform(a, [[1.0, 0.0, 0.0]]), [[1.0, 1.0, 0.0]])
    assert np.allclose(rotate_vectors(a, [[1.0, 0.0, 0.0]]), [[0.0, 1.0, 0.0]])
    assert rotation_angle_rad(a) == pytest.approx(np.pi / 2)
    # opencv convention: rvec (0, 0, pi/2) is the same rotation
    b = transform_from_rvec_tvec([0, 0, np.pi / 2], [1, 0, 0])
    assert np.allclose(a, b)
    # quaternion of 90° about z: (0, 0, sin 45°, cos 45°)
    q, _ = quaternion_from_transform(a)
    assert np.allclose(q, [0, 0, np.sqrt(0.5), np.sqrt(0.5)])


def test_empty_points():
    out = apply_transform(np.eye(4), np.zeros((0, 3)))
    assert out.shape == (0, 3)


def test_errors():
    with pytest.raises(InvalidInputError, match=r"shape \(4, 4\)"):
        check_transform(np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = 2
    with pytest.raises(InvalidInputError, match="not a proper rotation"):
        check_transform(bad)
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(InvalidInputError, match="not a proper rotation"):
        check_transform(mirror)
    row = np.eye(4)
    row[3, 0] = 1
    with pytest.raises(InvalidInputError, match="last row"):
        check_transform(row)
    nan = np.eye(4)
    nan[0, 3] = np.nan
    with pytest.raises(InvalidInputError, match="non-finite"):
        invert_transform(nan)
    with pytest.raises(InvalidInputError, match=r"shape \(N, 3\)"):
        apply_transform(np.eye(4), np.zeros(3))
    with pytest.raises(InvalidInputError, match="zero norm"):
        transform_from_quaternion([0, 0, 0, 0], [0, 0, 0])
