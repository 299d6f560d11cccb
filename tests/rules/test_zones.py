"""Rule geometry: Zone (polygon) and Line (polyline with an in / out side)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from thermokit import InvalidInputError
from thermokit.rules import Line, Zone, zones_from_polygons

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
# an L shape: the square [0, 2]² without its top-right quarter [1, 2]²
ELL = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])


# --- Zone -------------------------------------------------------------------------------------


def test_zone_contains_known_points() -> None:
    zone = Zone("sq", SQUARE)
    inside = zone.contains([[1.0, 1.0], [0.1, 1.9], [2.5, 1.0], [-0.1, 1.0], [1.0, 3.0]])
    assert inside.tolist() == [True, True, False, False, False]
    assert zone.area_m2 == pytest.approx(4.0)
    assert zone.frame == "vehicle"


def test_zone_concave_notch_is_outside() -> None:
    zone = Zone("ell", ELL)
    assert zone.contains([[0.5, 1.5], [1.5, 0.5], [1.5, 1.5]]).tolist() == [True, True, False]
    assert zone.area_m2 == pytest.approx(3.0)


def test_zone_matches_opencv_point_polygon_test(rng: np.random.Generator) -> None:
    poly = np.array([[0.0, 0.0], [4.0, -1.0], [5.0, 3.0], [2.0, 1.5], [0.5, 4.0]])
    pts = rng.uniform(-1.0, 6.0, (500, 2))
    signed = np.array(
        [cv2.pointPolygonTest(poly.astype(np.float32), (float(x), float(y)), True) for x, y in pts]
    )
    away = np.abs(signed) > 1e-3  # edge points may fall either way
    assert np.array_equal(Zone("p", poly).contains(pts)[away], signed[away] > 0)


def test_zone_no_points_and_closed_ring() -> None:
    zone = Zone("sq", np.vstack([SQUARE, SQUARE[:1]]))  # first vertex repeated at the end
    assert len(zone.polygon_xy_m) == 4
    assert zone.contains(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(ValueError, match="read-only"):
        zone.polygon_xy_m[0, 0] = 5.0


def test_zone_in_a_named_frame() -> None:
    zone = Zone("yard", SQUARE * 10.0, frame="site")
    assert zone.frame == "site"
    assert "site" in repr(zone)
    assert zone.contains([[5.0, 5.0]]).tolist() == [True]


@pytest.mark.parametrize(
    ("polygon", "match"),
    [
        ([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], "degenerate"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 0.0]], "degenerate"),
        ([[0.0, 0.0], [1.0, 0.0]], "at least 3"),
        ([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]], "non-finite"),
        ([0.0, 1.0, 2.0], "shape"),
    ],
)
def test_zone_rejects_bad_polygons(polygon: list, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Zone("bad", np.array(polygon))


def test_zone_rejects_bad_name_and_frame() -> None:
    with pytest.raises(InvalidInputError, match="non-empty"):
        Zone("", SQUARE)
    with pytest.raises(InvalidInputError, match=r"frame name such as 'vehicle' or 'site'"):
        Zone("sq", SQUARE, frame="")
    with pytest.raises(InvalidInputError, match="frame"):
        Zone("sq", SQUARE, frame=3)  # type: ignore[arg-type]


def test_zones_from_polygons() -> None:
    zones = zones_from_polygons([("a", SQUARE.tolist()), ("b", ELL)])
    assert [z.name for z in zones] == ["a", "b"]
    assert {z.frame for z in zones} == {"vehicle"}
    assert zones_from_polygons([("a", SQUARE)], frame="site")[0].frame == "site"


# --- Line -------------------------------------------------------------------------------------

# along +x: its left side (in) is y > 0
X_AXIS = Line("gate", np.array([[0.0, 0.0], [4.0, 0.0]]))


def test_line_basics() -> None:
    line = Line("kerb", np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]]), frame="site")
    assert line.length_m == pytest.approx(6.0)  # 5 + 1
    assert line.frame == "site"
    assert "kerb" in repr(line)
    with pytest.raises(ValueError, match="read-only"):
        line.points_xy_m[0, 0] = 1.0


def test_line_crossing_known_points_and_directions() -> None:
    # right (y < 0) to left (y > 0) is "in"; the diagonal (1, -1) → (3, 1) meets y = 0 at x = 2
    assert X_AXIS.crossings((1.0, -1.0), (3.0, 1.0)) == [(2.0, 0.0, "in")]
    assert X_AXIS.crossings((3.0, 0.5), (3.0, -1.5)) == [(3.0, 0.0, "out")]
    # the same side, or past either end of the segment: nothing
    assert X_AXIS.crossings((1.0, 1.0), (3.0, 2.0)) == []
    assert X_AXIS.crossings((5.0, -1.0), (5.0, 1.0)) == []
    assert X_AXIS.crossings((-0.5, -1.0), (-0.5, 1.0)) == []


def test_line_points_on_the_line_count_as_out() -> None:
    # stepping onto the line from the right and back: no crossing
    assert X_AXIS.crossings((1.0, -1.0), (1.0, 0.0)) == []
    assert X_AXIS.crossings((1.0, 0.0), (1.0, -1.0)) == []
    # from the left onto the line: "out" there; from the line on to the right: nothing more
    assert X_AXIS.crossings((1.0, 1.0), (1.0, 0.0)) == [(1.0, 0.0, "out")]
    assert X_AXIS.crossings((1.0, 0.0), (1.0, -1.0)) == []


def test_polyline_crossed_twice_in_order() -> None:
    roof = Line("roof", np.array([[0.0, 0.0], [2.0, 2.0], [4.0, 0.0]]))  # a ^ shape
    # walking along y = 1 from x = -1 to x = 5: through the left slope at x = 1, leaving the
    # up-left side of (0,0)→(2,2) ("out"), then through the right slope at x = 3, onto the
    # up-right side of (2,2)→(4,0), its left ("in")
    assert roof.crossings((-1.0, 1.0), (5.0, 1.0)) == [(1.0, 1.0, "out"), (3.0, 1.0, "in")]
    assert roof.crossings((5.0, 1.0), (-1.0, 1.0)) == [(3.0, 1.0, "out"), (1.0, 1.0, "in")]


def test_polyline_shared_vertex_counts_once() -> None:
    line = Line("straight", np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]]))
    assert line.crossings((2.0, -1.0), (2.0, 1.0)) == [(2.0, 0.0, "in")]
    assert line.crossings((4.0, -1.0), (4.0, 1.0)) == [(4.0, 0.0, "in")]  # the last end is in


@given(
    st.lists(st.floats(-10, 10), min_size=4, max_size=4),
    st.lists(st.floats(-10, 10), min_size=4, max_size=4),
)
def test_reversing_a_line_swaps_in_and_out(line_xy: list[float], move_xy: list[float]) -> None:
    a, b = np.array(line_xy[:2]), np.array(line_xy[2:])
    assume(np.linalg.norm(b - a) > 1e-3)
    forward = Line("f", np.array([a, b]))
    backward = Line("b", np.array([b, a]))
    p0, p1 = (move_xy[0], move_xy[1]), (move_xy[2], move_xy[3])
    there = forward.crossings(p0, p1)
    flipped = {"in": "out", "out": "in"}
    # points on the line are "out" for both lines, so only moves that start and end clear of
    # it are compared
    d = (b - a) / np.linalg.norm(b - a)
    dist = [d[0] * (p[1] - a[1]) - d[1] * (p[0] - a[0]) for p in (p0, p1)]
    assume(min(abs(v) for v in dist) > 1e-6)
    # and clear of the line's ends (exactly at an end, rounding decides either way)
    m = np.subtract(p1, p0)
    assume(np.linalg.norm(m) > 1e-6)
    m = m / np.linalg.norm(m)
    assume(min(abs(m[0] * (q[1] - p0[1]) - m[1] * (q[0] - p0[0])) for q in (a, b)) > 1e-6)
    assert [d for *_, d in backward.crossings(p0, p1)] == [flipped[d] for *_, d in there]
    assert len(there) <= 1  # a straight move crosses a straight segment at most once


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[0.0, 0.0]], "at least 2 points"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]], r"points 1 and 2 coincide"),
        ([[0.0, 0.0], [np.inf, 0.0]], "non-finite"),
        ([0.0, 1.0], "shape"),
    ],
)
def test_line_rejects_bad_points(points: list, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Line("bad", np.array(points))


def test_line_rejects_bad_name_and_frame() -> None:
    with pytest.raises(InvalidInputError, match="Line name must be a non-empty string"):
        Line("", np.array([[0.0, 0.0], [1.0, 0.0]]))
    with pytest.raises(InvalidInputError, match="frame name"):
        Line("l", np.array([[0.0, 0.0], [1.0, 0.0]]), frame="")


def test_line_crossings_rejects_bad_positions() -> None:
    with pytest.raises(InvalidInputError, match=r"start_xy_m must have shape \(2\)"):
        X_AXIS.crossings((1.0, 2.0, 3.0), (1.0, 1.0))
    with pytest.raises(InvalidInputError, match="end_xy_m contains 1 non-finite"):
        X_AXIS.crossings((1.0, -1.0), (1.0, np.nan))
