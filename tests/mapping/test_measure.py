"""Measurements on temperature meshes, against analytic truth and an independent sampling."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.mapping import (
    Mesh,
    point_distance,
    region_mask,
    region_stats,
    temperature_area,
    triangle_areas_m2,
)
from thermokit.mapping._render import palette_colours, thermal_highlight


def plate(n: int = 20, jitter: float = 0.0, seed: int = 0) -> Mesh:
    """A 1 m × 1 m plate at z = 2 m, temperature 10 + 20·x °C (linear: exact on triangles)."""
    rng = np.random.default_rng(seed)
    g = np.linspace(0.0, 1.0, n + 1)
    x, y = np.meshgrid(g, g)
    inner = (x > 0) & (x < 1) & (y > 0) & (y < 1)
    x = x + inner * rng.uniform(-jitter, jitter, x.shape) / n
    y = y + inner * rng.uniform(-jitter, jitter, y.shape) / n
    v = np.stack([x.ravel(), y.ravel(), np.full(x.size, 2.0)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    tri = np.concatenate(
        [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    )
    return Mesh(v, tri, properties={"temperature": 10.0 + 20.0 * v[:, 0]})


def test_area_above_and_below_a_temperature_is_exact_for_linear_fields() -> None:
    m = plate(jitter=0.2)  # irregular triangles, none folded over
    # 10 + 20x > 20 ⇔ x > 0.5: half the plate; < 15 ⇔ x < 0.25; between 15 and 25: 0.5
    assert temperature_area(m, above_c=20.0).area_m2 == pytest.approx(0.5, abs=1e-9)
    assert temperature_area(m, below_c=15.0).area_m2 == pytest.approx(0.25, abs=1e-9)
    between = temperature_area(m, above_c=15.0, below_c=25.0)
    assert between.area_m2 == pytest.approx(0.5, abs=1e-9)
    assert between.observed_m2 == pytest.approx(1.0, abs=1e-9) and between.unobserved_m2 == 0.0
    assert temperature_area(m, above_c=40.0).area_m2 == 0.0
    assert temperature_area(m, above_c=0.0).area_m2 == pytest.approx(1.0)


def test_area_matches_monte_carlo_sampling_on_a_random_mesh() -> None:
    rng = np.random.default_rng(7)
    v = rng.normal(size=(60, 3))
    tri = rng.integers(0, 60, size=(150, 3))
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    t = rng.uniform(0, 50, 60)
    m = Mesh(v, tri, properties={"temperature": t})
    # independent reference: uniform samples in every triangle, linear interpolation
    k = 4000
    r1, r2 = rng.random((2, len(tri), k))
    s = np.sqrt(r1)
    w0, w1, w2 = 1 - s, s * (1 - r2), s * r2
    samples = w0 * t[tri[:, 0], None] + w1 * t[tri[:, 1], None] + w2 * t[tri[:, 2], None]
    ref = (triangle_areas_m2(m) * (samples > 30.0).mean(axis=1)).sum()
    got = temperature_area(m, above_c=30.0).area_m2
    assert got == pytest.approx(ref, rel=0.01)


def test_unobserved_triangles_count_apart() -> None:
    m = plate(n=10)
    t = m.properties["temperature"].copy()
    t[m.vertices_m[:, 0] > 0.85] = np.nan  # the last column of vertices was never seen
    m.properties["temperature"] = t
    a = temperature_area(m, above_c=20.0)
    assert a.unobserved_m2 == pytest.approx(0.2)  # two cell columns touch a NaN vertex
    assert a.observed_m2 == pytest.approx(0.8)
    assert a.area_m2 == pytest.approx(0.3)  # x in (0.5, 0.8)


def test_region_statistics_of_a_box() -> None:
    m = plate(n=40)
    mask = region_mask(m, box_m=(0.5, 0.0, 1.0, 0.0, 1.0, 3.0))  # x in [0, 0.5]
    s = region_stats(m, mask)
    assert s.area_m2 == pytest.approx(0.5, abs=1e-9)
    assert s.mean_c == pytest.approx(15.0, abs=1e-9)  # mean of 10 + 20x over x in [0, 0.5]
    assert s.min_c == pytest.approx(10.0) and s.max_c == pytest.approx(20.0)
    assert s.median_c == pytest.approx(15.0, abs=0.3)
    assert s.std_c == pytest.approx(10.0 / np.sqrt(12), abs=0.1)  # uniform over 10 K
    sphere = region_mask(m, sphere_m=(0.5, 0.5, 2.0, 0.2))
    assert region_stats(m, sphere).area_m2 == pytest.approx(np.pi * 0.04, rel=0.05)


def test_distance_snaps_to_the_surface_and_refuses_points_off_it() -> None:
    m = plate(n=10)
    d = point_distance(m, (0.0, 0.0, 2.01), (1.0, 0.0, 1.99))
    assert d.distance_m == pytest.approx(1.0) and d.snap_m == pytest.approx((0.01, 0.01))
    assert d.temperature_c == pytest.approx((10.0, 30.0))
    free = point_distance(m, (0, 0, 0), (3, 4, 0), snap=False)
    assert free.distance_m == 5.0
    with pytest.raises(InvalidInputError, match="--no-snap"):
        point_distance(m, (0.0, 0.0, 0.0), (1.0, 0.0, 2.0))


def test_bad_measurement_input() -> None:
    m = plate(n=4)
    with pytest.raises(InvalidInputError, match="above_c, below_c"):
        temperature_area(m)
    with pytest.raises(InvalidInputError, match="must be below"):
        temperature_area(m, above_c=30.0, below_c=20.0)
    with pytest.raises(InvalidInputError, match="no per-vertex 'temperature'"):
        temperature_area(Mesh(m.vertices_m, m.triangles), above_c=1.0)
    with pytest.raises(InvalidInputError, match="no triangle"):
        region_stats(m, region_mask(m, box_m=(5, 5, 5, 6, 6, 6)))
    with pytest.raises(InvalidInputError, match="radius > 0"):
        region_mask(m, sphere_m=(0, 0, 0, -1))
    with pytest.raises(InvalidInputError, match="one per triangle"):
        region_stats(m, np.ones(3, bool))


def test_thermal_highlight_keeps_rgb_for_ordinary_and_palette_for_extremes() -> None:
    rng = np.random.default_rng(1)
    t = np.concatenate([rng.normal(20.0, 0.5, 500), [60.0, np.nan]])
    rgb = np.full((len(t), 3), 90, np.uint8)
    out = thermal_highlight(t, rgb, (15.0, 65.0))
    ordinary = np.abs(t - 20.0) < 0.5
    assert np.array_equal(out[ordinary], rgb[ordinary])
    assert np.array_equal(out[-2], palette_colours(t[-2:-1], (15.0, 65.0))[0])
    assert np.array_equal(out[-1], rgb[-1])  # no temperature: the RGB look
    with pytest.raises(InvalidInputError, match="low_z < high_z"):
        thermal_highlight(t, rgb, (15.0, 65.0), low_z=3.0, high_z=1.0)
