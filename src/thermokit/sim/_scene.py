"""Scene primitives (analytic ray intersection) and thermal materials.

Every shape lives in its own *local* frame (metres) and is placed in the world by a
``world_from_local`` (4, 4) transform. Intersections take the ray origin as three floats and
the directions as three same-shape float32 arrays (structure of arrays, local frame, unit
length) and return the ray distance ``t`` (float32, ``inf`` where the ray misses).

A :class:`Material` gives each surface point a physical temperature (°C) and an emissivity;
what the camera sees is the apparent temperature ``ε·T + (1 − ε)·T_reflected`` (the linear
approximation of radiance mixing, good to a few tenths of a degree over −20 … 60 °C).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from thermokit._errors import InvalidInputError

Arrays = tuple[np.ndarray, np.ndarray, np.ndarray]
_INF = np.float32(np.inf)


def _check_size(value: float, name: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise InvalidInputError(f"{name} must be a finite size > 0 m, got {value!r}")
    return v


# ----------------------------------------------------------------------------- shapes
@dataclass(frozen=True)
class Plane:
    """The infinite plane z = 0 of its local frame (the ground), seen from both sides."""

    def intersect(self, o: Sequence[float], d: Arrays) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.float32(-o[2]) / d[2]
        return np.where(t > 0, t, _INF)

    def bounding_sphere(self) -> tuple[np.ndarray, float] | None:
        return None  # unbounded

    def surface_samples(self) -> np.ndarray:
        return np.zeros((0, 3))


@dataclass(frozen=True)
class Rect:
    """The rectangle ``x0 ≤ x ≤ x1, y0 ≤ y ≤ y1`` of the local plane z = 0 (two-sided)."""

    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        if not (self.x1 > self.x0 and self.y1 > self.y0):
            raise InvalidInputError(f"a Rect needs x1 > x0 and y1 > y0, got {self}")

    def intersect(self, o: Sequence[float], d: Arrays) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.float32(-o[2]) / d[2]
            x = o[0] + t * d[0]
            y = o[1] + t * d[1]
        hit = (t > 0) & (x >= self.x0) & (x <= self.x1) & (y >= self.y0) & (y <= self.y1)
        return np.where(hit, t, _INF)

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        c = np.array([(self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2, 0.0])
        return c, 0.5 * float(np.hypot(self.x1 - self.x0, self.y1 - self.y0))

    def surface_samples(self) -> np.ndarray:
        s = np.linspace(0.0, 1.0, 9)
        x = self.x0 + s * (self.x1 - self.x0)
        y = self.y0 + s * (self.y1 - self.y0)
        edges = [np.stack([x, np.full_like(x, yy), 0 * x], 1) for yy in (self.y0, self.y1)]
        edges += [np.stack([np.full_like(y, xx), y, 0 * y], 1) for xx in (self.x0, self.x1)]
        return np.concatenate(edges)


@dataclass(frozen=True)
class Box:
    """The axis-aligned box ``lo ≤ p ≤ hi`` of its local frame.

    From inside, rays hit the far walls (a room).
    """

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
            raise InvalidInputError(
                f"a Box needs lo and hi as 3 coordinates with hi > lo (positive size), got {self}"
            )
        object.__setattr__(self, "lo", tuple(float(v) for v in lo))
        object.__setattr__(self, "hi", tuple(float(v) for v in hi))

    def intersect(self, o: Sequence[float], d: Arrays) -> np.ndarray:
        def slab(k: int) -> tuple[np.ndarray, np.ndarray]:
            inv = np.float32(1.0) / d[k]
            t1 = (self.lo[k] - o[k]) * inv
            t2 = (self.hi[k] - o[k]) * inv
            return np.minimum(t1, t2), np.maximum(t1, t2)

        with np.errstate(divide="ignore", invalid="ignore"):
            t_near, t_far = slab(0)
            for k in (1, 2):
                lo_k, hi_k = slab(k)
                t_near = np.maximum(t_near, lo_k)
                t_far = np.minimum(t_far, hi_k)
        t = np.where(t_near > 0, t_near, t_far)
        return np.where((t_far >= t_near) & (t > 0), t, _INF)

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        return (lo + hi) / 2, 0.5 * float(np.linalg.norm(hi - lo))

    def surface_samples(self) -> np.ndarray:
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        s = np.linspace(0.0, 1.0, 9)
        out = []
        for axis in range(3):  # the 12 edges, sampled (they curve under distortion)
            others = [a for a in range(3) if a != axis]
            for a_val in (lo[others[0]], hi[others[0]]):
                for b_val in (lo[others[1]], hi[others[1]]):
                    pts = np.empty((len(s), 3))
                    pts[:, axis] = lo[axis] + s * (hi[axis] - lo[axis])
                    pts[:, others[0]], pts[:, others[1]] = a_val, b_val
                    out.append(pts)
        return np.concatenate(out)


@dataclass(frozen=True)
class Sphere:
    """A sphere of ``radius`` centred on the local origin."""

    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _check_size(self.radius, "sphere radius"))

    def intersect(self, o: Sequence[float], d: Arrays) -> np.ndarray:
        b = o[0] * d[0] + o[1] * d[1] + o[2] * d[2]
        c = o[0] ** 2 + o[1] ** 2 + o[2] ** 2 - self.radius**2
        disc = b * b - np.float32(c)
        with np.errstate(invalid="ignore"):
            root = np.sqrt(disc)
        t = -b - root if c > 0 else -b + root
        return np.where((disc >= 0) & (t > 0), t, _INF)

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        return np.zeros(3), self.radius

    def surface_samples(self) -> np.ndarray:
        lat = np.linspace(-np.pi / 2, np.pi / 2, 25)
        lon = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        la, lo = np.meshgrid(lat, lon, indexing="ij")
        r = self.radius
        return np.stack(
            [r * np.cos(la) * np.cos(lo), r * np.cos(la) * np.sin(lo), r * np.sin(la)], -1
        ).reshape(-1, 3)


@dataclass(frozen=True)
class Cylinder:
    """A capped cylinder about the local z axis, ``z0 ≤ z ≤ z1``, of ``radius``."""

    radius: float
    z0: float
    z1: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _check_size(self.radius, "cylinder radius"))
        if not self.z1 > self.z0:
            raise InvalidInputError(
                f"a Cylinder needs z1 > z0 (a positive height), got z0={self.z0}, z1={self.z1}"
            )

    def intersect(self, o: Sequence[float], d: Arrays) -> np.ndarray:
        r2 = self.radius**2
        a = d[0] * d[0] + d[1] * d[1]
        b = o[0] * d[0] + o[1] * d[1]
        c = o[0] ** 2 + o[1] ** 2 - r2
        disc = b * b - a * np.float32(c)
        with np.errstate(divide="ignore", invalid="ignore"):
            root = np.sqrt(disc)
            t_side = (-b - root) / a if c > 0 else (-b + root) / a
            z = o[2] + t_side * d[2]
            side_ok = (disc >= 0) & (t_side > 0) & (z >= self.z0) & (z <= self.z1)
            t = np.where(side_ok, t_side, _INF)
            for zc in (self.z0, self.z1):
                tc = np.float32(zc - o[2]) / d[2]
                xc = o[0] + tc * d[0]
                yc = o[1] + tc * d[1]
                cap_ok = (tc > 0) & (xc * xc + yc * yc <= r2)
                t = np.where(cap_ok & (tc < t), tc, t)
        return t

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        h = (self.z1 - self.z0) / 2
        return np.array([0.0, 0.0, self.z0 + h]), float(np.hypot(h, self.radius))

    def surface_samples(self) -> np.ndarray:
        ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        zs = np.linspace(self.z0, self.z1, 9)
        a, z = np.meshgrid(ang, zs, indexing="ij")
        r = self.radius
        return np.stack([r * np.cos(a), r * np.sin(a), z], -1).reshape(-1, 3)


Shape = Plane | Rect | Box | Sphere | Cylinder


# ----------------------------------------------------------------------------- materials
#: A texture maps local surface points (three float32 arrays, metres) to (°C, emissivity),
#: each an array of the points' shape or a scalar.
Texture = Callable[
    [np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray | float, np.ndarray | float]
]


@dataclass(frozen=True)
class Material:
    """Temperature (°C) and emissivity of a surface: uniform, or given by a texture.

    Parameters
    ----------
    temperature_c : physical temperature for a uniform material.
    emissivity : in (0, 1].
    texture : optional callable ``(x, y, z) local float32 -> (temperature_c, emissivity)``
        arrays (or scalars) that overrides both.
    """

    temperature_c: float = 20.0
    emissivity: float = 0.95
    texture: Texture | None = None

    def __post_init__(self) -> None:
        if not np.isfinite(self.temperature_c):
            raise InvalidInputError(f"temperature_c must be finite, got {self.temperature_c}")
        if not 0.0 < float(self.emissivity) <= 1.0:
            raise InvalidInputError(f"emissivity must be in (0, 1], got {self.emissivity}")

    def evaluate(
        self, x: np.ndarray, y: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray | float, np.ndarray | float]:
        if self.texture is None:
            return self.temperature_c, self.emissivity
        return self.texture(x, y, z)


@dataclass(frozen=True)
class HotZones:
    """Uniform base with warmer/colder axis-aligned zones in the local frame.

    For vehicles: hood, engine, exhaust, tyres. Later zones win where zones overlap.
    """

    base_c: float
    zones: tuple[tuple[tuple[float, float, float], tuple[float, float, float], float], ...]
    emissivity: float = 0.9

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
        t = np.full(x.shape, self.base_c, np.float32)
        for lo, hi, temp_c in self.zones:
            inside = (
                (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1])
                & (z >= lo[2]) & (z <= hi[2])
            )  # fmt: skip
            t[inside] = temp_c
        return t, self.emissivity


@dataclass(frozen=True)
class HeightProfile:
    """Temperature interpolated over local height z from ``(z_m, °C)`` knots.

    For people: legs, clothed torso, warm neck/face.
    """

    knots: tuple[tuple[float, float], ...]
    emissivity: float = 0.98

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
        zk, tk = zip(*self.knots, strict=True)
        return np.interp(z, zk, tk).astype(np.float32), self.emissivity


@dataclass(frozen=True)
class GroundTexture:
    """Ground z = 0: a base surface with rectangular patches (asphalt, grass) and painted lines.

    A smooth low-frequency temperature variation (seeded) is added.

    Parameters
    ----------
    base_c, base_emissivity : the base surface (e.g. asphalt).
    patches : ``((x0, y0, x1, y1), temperature_c, emissivity)`` in world metres, in order.
    variation_c : amplitude of the smooth variation, °C.
    seed : seed of the variation's phases.
    grain_c : RMS of the fine grain (asphalt aggregate, cracks, stains), °C; 0 = none. Value
        noise on a ``grain_m`` grid plus an octave at a third of it, so that a camera sees
        the texture that feature tracking and stabilisation need.
    grain_m : cell size of the grain, metres.
    """

    base_c: float
    base_emissivity: float = 0.95
    patches: tuple[tuple[tuple[float, float, float, float], float, float], ...] = ()
    variation_c: float = 0.5
    seed: int = 0
    grain_c: float = 0.0
    grain_m: float = 0.3
    _waves: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.grain_c) and self.grain_c >= 0):
            raise InvalidInputError(f"grain_c must be >= 0 °C, got {self.grain_c!r}")
        _check_size(self.grain_m, "grain cell size grain_m")
        rng = np.random.default_rng(self.seed)
        # (kx, ky, phase) of 6 plane waves with wavelengths 3 … 25 m
        wavelength = rng.uniform(3.0, 25.0, 6)
        angle = rng.uniform(0, 2 * np.pi, 6)
        k = 2 * np.pi / wavelength
        waves = np.stack([k * np.cos(angle), k * np.sin(angle), rng.uniform(0, 2 * np.pi, 6)], 1)
        object.__setattr__(self, "_waves", waves.astype(np.float32))

    def __call__(
        self, x: np.ndarray, y: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        t = np.full(x.shape, self.base_c, np.float32)
        eps = np.full(x.shape, self.base_emissivity, np.float32)
        if self.variation_c:
            var = np.zeros(x.shape, np.float32)
            for kx, ky, ph in self._waves:
                var += np.sin(kx * x + ky * y + ph)
            t += np.float32(self.variation_c / np.sqrt(len(self._waves))) * var
        if self.grain_c:
            grain = _value_noise(x, y, self.grain_m, self.seed) + 0.5 * _value_noise(
                x, y, self.grain_m / 3.0, self.seed + 1
            )
            t += np.float32(self.grain_c / _GRAIN_RMS) * grain.astype(np.float32)
        for (x0, y0, x1, y1), temp_c, e in self.patches:
            inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
            t[inside] = temp_c
            eps[inside] = e
        return t, eps


#: RMS of ``noise(cell) + 0.5 · noise(cell / 3)`` for value noise uniform in [−1, 1] and
#: bilinearly interpolated (≈ 0.44 per octave): scales the grain to ``grain_c`` RMS.
_GRAIN_RMS = 0.44 * np.sqrt(1.25)


def _value_noise(x: np.ndarray, y: np.ndarray, cell_m: float, seed: int) -> np.ndarray:
    """Bilinear value noise in [−1, 1] on a ``cell_m`` grid (hashed lattice, no state)."""
    u = np.asarray(x, np.float32) * np.float32(1.0 / cell_m)
    v = np.asarray(y, np.float32) * np.float32(1.0 / cell_m)
    fi, fj = np.floor(u), np.floor(v)
    fu, fv = u - fi, v - fj
    fu, fv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)  # smoothstep: no grid creases
    i, j = fi.astype(np.int64), fj.astype(np.int64)
    salt = np.int64((seed * 0x9E3779B1) & 0x7FFFFFFF)

    def h(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        n = (a * 73856093) ^ (b * 19349663) ^ salt  # integer lattice hash, then a mix
        n = ((n >> 13) ^ n) * 1274126177
        n = (n >> 16) ^ n
        return (n & 0xFFFF).astype(np.float32) * np.float32(2.0 / 0xFFFF) - np.float32(1.0)

    top = h(i, j) * (1 - fu) + h(i + 1, j) * fu
    bottom = h(i, j + 1) * (1 - fu) + h(i + 1, j + 1) * fu
    return top * (1 - fv) + bottom * fv


@dataclass(frozen=True)
class Sky:
    """Clear sky: apparent temperature from ``horizon_c`` (elevation 0) to ``zenith_c``.

    ``T(el) = horizon_c + (zenith_c − horizon_c) · sin(el)^0.5`` for el > 0, ``horizon_c`` below.
    """

    zenith_c: float = -35.0
    horizon_c: float = -5.0

    def __call__(self, dz_world: np.ndarray) -> np.ndarray:
        s = np.sqrt(np.clip(dz_world, 0.0, 1.0))
        return (self.horizon_c + (self.zenith_c - self.horizon_c) * s).astype(np.float32)


@dataclass(frozen=True)
class Part:
    """One shape of an object, with its material and pose in the object's frame."""

    shape: Shape
    material: Material
    object_from_part: np.ndarray = field(default_factory=lambda: np.eye(4))
