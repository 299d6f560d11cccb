"""Measurements on a temperature mesh: distances, area above / below a temperature, regions.

The temperature is taken as linear over each triangle (between its vertices' values), which
is how the map's renderings and viewers show it. Triangles with a vertex that carries no
temperature (NaN: never seen by a valid thermal frame) are *unobserved*: they count in no
temperature area and in no statistic, and their area is reported separately so that "20 cm²
above 60 °C" is never read as "the rest is cooler".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.mapping._mesh import Mesh


def _temperature(mesh: Mesh, name: str) -> np.ndarray:
    if name not in mesh.properties:
        have = ", ".join(mesh.properties) or "none"
        raise InvalidInputError(
            f"the mesh has no per-vertex {name!r} property (it has: {have}): measure a mesh "
            "written by `thermokit map` (mesh.ply) or pass the property's name"
        )
    t = np.asarray(mesh.properties[name], dtype=np.float64).reshape(-1)
    if len(t) != len(mesh):
        raise InvalidInputError(f"property {name!r} has {len(t)} values for {len(mesh)} vertices")
    return t


def triangle_areas_m2(mesh: Mesh) -> np.ndarray:
    """(M,) area of each triangle, square metres."""
    v = mesh.vertices_m[mesh.triangles]
    return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)


def _fraction_above(t: np.ndarray, threshold: float) -> np.ndarray:
    """Per triangle, the fraction of its area where the linear temperature exceeds ``threshold``.

    ``t`` is (M, 3) finite vertex temperatures. With the vertices sorted ``a ≤ b ≤ c``, the
    iso-line ``t = threshold`` cuts off a corner triangle: at ``c`` (threshold in [b, c)) its
    area fraction is the product of the cut fractions along ``c→a`` and ``c→b``; at ``a``
    (threshold in (a, b)) the part below is that corner, and the rest is above.
    """
    s = np.sort(t, axis=1)
    a, b, c = s[:, 0], s[:, 1], s[:, 2]
    out = np.zeros(len(s))
    out[threshold < a] = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        top = (threshold >= b) & (threshold < c)
        f_top = (c - threshold) / (c - a) * (c - threshold) / (c - b)
        low = (threshold >= a) & (threshold < b)
        f_low = 1.0 - (threshold - a) / (b - a) * (threshold - a) / (c - a)
    out[top] = f_top[top]
    out[low] = f_low[low]
    return np.clip(out, 0.0, 1.0)


@dataclass(frozen=True)
class TemperatureArea:
    """Surface area by temperature.

    Attributes
    ----------
    area_m2 : area whose temperature is in the asked range (above ``above_c`` and / or below
        ``below_c``), square metres
    observed_m2 : area of the triangles that carry a temperature
    unobserved_m2 : area of the triangles with a vertex without temperature
    above_c, below_c : the asked limits (None = open)
    """

    area_m2: float
    observed_m2: float
    unobserved_m2: float
    above_c: float | None
    below_c: float | None

    @property
    def fraction(self) -> float:
        """``area_m2`` over the observed area (NaN when nothing is observed)."""
        return self.area_m2 / self.observed_m2 if self.observed_m2 > 0 else float("nan")


def temperature_area(
    mesh: Mesh,
    *,
    above_c: float | None = None,
    below_c: float | None = None,
    mask: np.ndarray | None = None,
    prop: str = "temperature",
) -> TemperatureArea:
    """Area of the surface warmer than ``above_c`` and / or colder than ``below_c``.

    Exact for a temperature linear over each triangle (the iso-line cuts triangles; no
    vertex-count approximation). With both limits, the area in between (``above_c <
    below_c``); ``mask`` (M,) bool restricts to some triangles (e.g. :func:`region_mask`).

    >>> import numpy as np
    >>> m = Mesh(np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]),
    ...          properties={"temperature": np.array([10.0, 30.0, 10.0])})
    >>> round(temperature_area(m, above_c=20.0).area_m2, 4)   # the corner at (1, 0): 1/4
    0.125
    """
    if above_c is None and below_c is None:
        raise InvalidInputError("give above_c, below_c or both (degrees Celsius)")
    for name, v in (("above_c", above_c), ("below_c", below_c)):
        if v is not None and not np.isfinite(v):
            raise InvalidInputError(f"{name} must be a finite temperature, got {v!r}")
    if above_c is not None and below_c is not None and not above_c < below_c:
        raise InvalidInputError(
            f"above_c ({above_c}) must be below below_c ({below_c}) for the area in between"
        )
    t = _temperature(mesh, prop)[mesh.triangles]
    areas = triangle_areas_m2(mesh)
    keep = np.ones(len(areas), bool) if mask is None else _check_mask(mask, len(areas))
    observed = np.isfinite(t).all(axis=1)
    use = keep & observed
    tu, au = t[use], areas[use]
    frac = np.ones(len(au))
    if above_c is not None:
        frac = _fraction_above(tu, float(above_c))
    if below_c is not None:
        below = 1.0 - _fraction_above(tu, float(below_c))
        frac = below if above_c is None else np.clip(frac + below - 1.0, 0.0, 1.0)
    return TemperatureArea(
        area_m2=float((frac * au).sum()),
        observed_m2=float(au.sum()),
        unobserved_m2=float(areas[keep & ~observed].sum()),
        above_c=above_c,
        below_c=below_c,
    )


def _check_mask(mask: np.ndarray, m: int) -> np.ndarray:
    arr = np.asarray(mask)
    if arr.dtype != bool or arr.shape != (m,):
        raise InvalidInputError(
            f"mask must be ({m},) bool (one per triangle), got {arr.shape} {arr.dtype}"
        )
    return arr


def region_mask(
    mesh: Mesh,
    *,
    box_m: tuple[float, float, float, float, float, float] | None = None,
    sphere_m: tuple[float, float, float, float] | None = None,
) -> np.ndarray:
    """(M,) bool: triangles whose centroid lies in an axis-aligned box or a sphere (map metres).

    ``box_m`` = ``(x0, y0, z0, x1, y1, z1)`` (any corner order), ``sphere_m`` = ``(x, y, z,
    radius)``; with both, the intersection.
    """
    if box_m is None and sphere_m is None:
        raise InvalidInputError("give a box (x0 y0 z0 x1 y1 z1) or a sphere (x y z radius)")
    centre = mesh.vertices_m[mesh.triangles].mean(axis=1)
    keep = np.ones(len(centre), bool)
    if box_m is not None:
        b = np.asarray(box_m, dtype=np.float64)
        if b.shape != (6,) or not np.isfinite(b).all():
            raise InvalidInputError(
                f"box_m must be 6 finite numbers x0 y0 z0 x1 y1 z1, got {box_m}"
            )
        lo, hi = np.minimum(b[:3], b[3:]), np.maximum(b[:3], b[3:])
        keep &= ((centre >= lo) & (centre <= hi)).all(axis=1)
    if sphere_m is not None:
        s = np.asarray(sphere_m, dtype=np.float64)
        if s.shape != (4,) or not np.isfinite(s).all() or s[3] <= 0:
            raise InvalidInputError(
                f"sphere_m must be x y z radius with radius > 0, got {sphere_m}"
            )
        keep &= np.linalg.norm(centre - s[:3], axis=1) <= s[3]
    return keep


@dataclass(frozen=True)
class RegionStats:
    """Temperature statistics over part of the surface (area-weighted).

    Attributes
    ----------
    triangles : triangles in the region
    area_m2, observed_m2 : the region's area and the part of it that carries a temperature
    mean_c : area-weighted mean (exact for linear temperature: a triangle's mean is the mean
        of its vertices)
    min_c, max_c : over the observed vertices of the region
    p05_c, median_c, p95_c : area-weighted percentiles of the triangles' mean temperatures
    std_c : area-weighted standard deviation of the triangles' mean temperatures
    """

    triangles: int
    area_m2: float
    observed_m2: float
    mean_c: float
    min_c: float
    max_c: float
    p05_c: float
    median_c: float
    p95_c: float
    std_c: float


def _weighted_percentile(x: np.ndarray, w: np.ndarray, q: float) -> float:
    order = np.argsort(x)
    cw = np.cumsum(w[order])
    return float(x[order][np.searchsorted(cw, q / 100.0 * cw[-1], side="left").clip(0, len(x) - 1)])


def region_stats(
    mesh: Mesh, mask: np.ndarray | None = None, *, prop: str = "temperature"
) -> RegionStats:
    """Temperature statistics of the triangles in ``mask`` (all when None).

    Raises
    ------
    InvalidInputError
        The region holds no triangle, or none of its triangles carries a temperature.
    """
    t = _temperature(mesh, prop)
    areas = triangle_areas_m2(mesh)
    keep = np.ones(len(areas), bool) if mask is None else _check_mask(mask, len(areas))
    if not keep.any():
        raise InvalidInputError("the region holds no triangle of the mesh: enlarge it or move it")
    tt = t[mesh.triangles[keep]]
    ak = areas[keep]
    observed = np.isfinite(tt).all(axis=1) & (ak > 0)
    if not observed.any():
        raise InvalidInputError(
            "no triangle in the region carries a temperature (never seen by a valid thermal "
            "frame): choose a region the thermal camera saw"
        )
    means, w = tt[observed].mean(axis=1), ak[observed]
    verts = np.unique(mesh.triangles[keep][observed])
    mean = float(np.average(means, weights=w))
    return RegionStats(
        triangles=int(keep.sum()),
        area_m2=float(ak.sum()),
        observed_m2=float(w.sum()),
        mean_c=mean,
        min_c=float(np.nanmin(t[verts])),
        max_c=float(np.nanmax(t[verts])),
        p05_c=_weighted_percentile(means, w, 5.0),
        median_c=_weighted_percentile(means, w, 50.0),
        p95_c=_weighted_percentile(means, w, 95.0),
        std_c=float(np.sqrt(np.average((means - mean) ** 2, weights=w))),
    )


@dataclass(frozen=True)
class Distance:
    """Distance between two points, and the surface points they were snapped to.

    Attributes
    ----------
    distance_m : straight-line distance between ``a_m`` and ``b_m``
    a_m, b_m : the two points (the nearest mesh vertices when snapped)
    snap_m : how far each given point moved when snapped (0 without snapping)
    temperature_c : the snapped vertices' temperatures (NaN when unobserved / not snapped)
    """

    distance_m: float
    a_m: tuple[float, float, float]
    b_m: tuple[float, float, float]
    snap_m: tuple[float, float]
    temperature_c: tuple[float, float]


def point_distance(
    mesh: Mesh,
    a_m: tuple[float, float, float],
    b_m: tuple[float, float, float],
    *,
    snap: bool = True,
    max_snap_m: float = 0.05,
    prop: str = "temperature",
) -> Distance:
    """Distance between two points of the model (map metres).

    With ``snap`` each point moves to the nearest mesh vertex (how a click on a viewer picks
    a surface point); a point farther than ``max_snap_m`` from every vertex is refused: it is
    not on the model.
    """
    pts = np.asarray([a_m, b_m], dtype=np.float64)
    if pts.shape != (2, 3) or not np.isfinite(pts).all():
        raise InvalidInputError(f"points must be two finite (x, y, z), got {a_m} and {b_m}")
    temps = (float("nan"), float("nan"))
    snaps = (0.0, 0.0)
    if snap:
        if len(mesh) == 0:
            raise InvalidInputError("the mesh has no vertex to snap to: use snap=False")
        from scipy.spatial import cKDTree

        d, idx = cKDTree(mesh.vertices_m).query(pts)
        far = d > max_snap_m
        if far.any():
            which = " and ".join(n for n, f in zip(("first", "second"), far, strict=True) if f)
            raise InvalidInputError(
                f"the {which} point is {float(d.max()):.3f} m from the model (more than "
                f"max_snap_m {max_snap_m} m): pick points on the surface, raise --max-snap "
                "or measure without snapping (--no-snap)"
            )
        pts = mesh.vertices_m[idx]
        snaps = (float(d[0]), float(d[1]))
        if prop in mesh.properties:
            t = _temperature(mesh, prop)
            temps = (float(t[idx[0]]), float(t[idx[1]]))
    return Distance(
        distance_m=float(np.linalg.norm(pts[1] - pts[0])),
        a_m=(float(pts[0, 0]), float(pts[0, 1]), float(pts[0, 2])),
        b_m=(float(pts[1, 0]), float(pts[1, 1]), float(pts[1, 2])),
        snap_m=snaps,
        temperature_c=temps,
    )
