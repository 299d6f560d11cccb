"""Visible-band appearance: procedural albedo textures, Lambertian lighting, a colour sensor.

The thermal renderer gives, per pixel, the part hit first and the distance to it; this module
turns that into a colour image:

1. hit points and surface normals in each part's local frame (normals flipped to face the
   camera: every surface is two-sided, like the thermal renderer's);
2. albedo (linear RGB in [0, 1]) from a :class:`Look` per part: uniform colours, tiled
   procedural images (paint, wood, tiles; sampled in the two local coordinates across the
   dominant normal axis, so boxes and cylinders are textured on every face) and decals
   (posters, pictures) on walls;
3. light: ambient + point lights (inverse-square, cosine law; no shadows, no
   inter-reflection) + emission (lamps, a screen, daylight through a window);
4. the colour camera (:class:`ColorSensor`): auto-exposure that follows the scene's mean
   brightness one frame late and clamps at its maximum gain (lights off → a near-black,
   noisy image), shot and read noise amplified by the gain, sRGB encoding, 8 bits.

Everything random is drawn from seeded generators at build time (textures) or from the
sensor's own generator (noise), in frame order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.sim._kernels import group_by_part
from thermokit.sim._objects import PosedPart
from thermokit.sim._room_kernels import hit_geometry, pack_parts, point_light_irradiance

#: An albedo / emission function: local hit points (3, N) float32 and local unit normals
#: (3, N) float32 → (N, 3) float32 linear RGB.
ColorFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


# ----------------------------------------------------------------------------- colour fns
@dataclass(frozen=True)
class Uniform:
    """One linear-RGB colour everywhere."""

    rgb: tuple[float, float, float]

    def __call__(self, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.rgb, np.float32), (p.shape[1], 3))


@dataclass(frozen=True, eq=False)
class Tiled:
    """A texture image repeated over the surface, ``metres_per_texel`` per texel.

    The two coordinates across the normal's dominant local axis address the image (walls and
    floors: local x → columns, local y → rows; box faces and cylinder sides: the face's two
    in-plane axes). ``offset_m`` shifts the pattern, ``tint`` multiplies it.
    """

    image: np.ndarray  # (H, W, 3) float32 linear RGB
    metres_per_texel: float
    offset_m: tuple[float, float] = (0.0, 0.0)
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __call__(self, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        a, b = _face_coordinates(p, n)
        h, w = self.image.shape[:2]
        col = np.floor((a + self.offset_m[0]) / self.metres_per_texel).astype(np.int64) % w
        row = np.floor((b + self.offset_m[1]) / self.metres_per_texel).astype(np.int64) % h
        return self.image[row, col] * np.asarray(self.tint, np.float32)


@dataclass(frozen=True, eq=False)
class Decals:
    """A base colour function with images stuck on it (posters on a wall).

    ``decals``: ``(x0, y0, x1, y1, image)`` rectangles in local x, y (metres; image row 0 at
    y1, the top) — for Rect parts (the local plane z = 0).
    """

    base: ColorFn
    decals: tuple[tuple[float, float, float, float, np.ndarray], ...] = ()

    def __call__(self, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        out = np.array(self.base(p, n), np.float32)
        x, y = p[0], p[1]
        for x0, y0, x1, y1, img in self.decals:
            inside = (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
            if not inside.any():
                continue
            h, w = img.shape[:2]
            col = np.clip(((x[inside] - x0) / (x1 - x0) * w).astype(np.int64), 0, w - 1)
            row = np.clip(((y1 - y[inside]) / (y1 - y0) * h).astype(np.int64), 0, h - 1)
            out[inside] = img[row, col]
        return out


def _face_coordinates(p: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two in-plane coordinates per point: drop the normal's dominant local axis."""
    axis = np.argmax(np.abs(n), axis=0)
    a = np.where(axis == 0, p[1], p[0])
    b = np.where(axis == 2, p[1], p[2])
    return a, b


@dataclass(frozen=True)
class Look:
    """How a part looks in the visible band.

    Parameters
    ----------
    albedo : colour function (linear RGB reflectance, 0 … 1)
    emission : colour function of emitted radiance (lamps, screens, daylight), or None
    emits_when_dark : the emission stays on in the dark variant (a lamp ball, a screen)
    depth_dropout : probability that the depth camera returns nothing (glass, black plastic)
    """

    albedo: ColorFn
    emission: ColorFn | None = None
    emits_when_dark: bool = False
    depth_dropout: float = 0.0


# ----------------------------------------------------------------------------- lighting
@dataclass(frozen=True)
class Lighting:
    """Ambient light and point lights (positions in the scene frame, linear RGB intensity)."""

    ambient: tuple[float, float, float] = (0.25, 0.25, 0.25)
    lights: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = ()
    emission_on: bool = True  # lamps, window daylight
    dark: bool = False  # True: only ``emits_when_dark`` emission stays on


@dataclass
class SurfaceHits:
    """Per-pixel hit geometry of one view (arrays flattened over the N pixels)."""

    depth_m: np.ndarray  # (N,) float32 distance along the ray (inf: nothing hit)
    part_index: np.ndarray  # (N,) int32 (−1: nothing hit)
    normals_cam: np.ndarray  # (3, N) float32 unit normals facing the camera (0: no hit)
    cos_incidence: np.ndarray  # (N,) float32 |cos| between ray and normal (0: no hit)
    dropout: np.ndarray  # (N,) float32 depth dropout probability of the surface hit
    albedo: np.ndarray | None = None  # (N, 3) float32
    emission: np.ndarray | None = None  # (N, 3) float32


def surface_hits(
    parts: Sequence[PosedPart],
    looks: Sequence[Look],
    rays_cam: tuple[np.ndarray, np.ndarray, np.ndarray],
    world_from_cam: np.ndarray,
    depth_m: np.ndarray,
    part_index: np.ndarray,
    *,
    lighting: Lighting | None = None,
) -> SurfaceHits:
    """Geometry (and, with ``lighting``, albedo / emission) of the first hits of N rays.

    Parameters
    ----------
    parts, looks : the posed parts traced and one :class:`Look` per part (same order)
    rays_cam : three (N,) float32 arrays, unit viewing rays, camera frame
    world_from_cam : (4, 4) the camera pose (scene frame)
    depth_m : (N,) float32 distance along each ray (inf: nothing hit)
    part_index : (N,) int32 part hit (−1: nothing)
    lighting : shade (albedo, emission) under this lighting; None: geometry only
    """
    n = len(part_index)
    kinds, params, rot, origin = pack_parts(list(parts), world_from_cam)
    p_local = np.empty((3, n), np.float32)
    n_local = np.empty((3, n), np.float32)
    n_cam = np.empty((3, n), np.float32)
    cos_inc = np.empty(n, np.float32)
    depth = np.where(part_index >= 0, depth_m, np.float32(0.0))
    hit_geometry(
        rays_cam[0],
        rays_cam[1],
        rays_cam[2],
        depth,
        part_index,
        kinds,
        params,
        rot,
        origin,
        p_local,
        n_local,
        n_cam,
        cos_inc,
    )
    drop_by_part = np.array([lk.depth_dropout for lk in looks] + [0.0], np.float32)
    out = SurfaceHits(depth_m, part_index, n_cam, cos_inc, drop_by_part[part_index])
    if lighting is None:
        return out
    albedo = np.zeros((n, 3), np.float32)
    emission = np.zeros((n, 3), np.float32)
    order = np.empty(n, np.int64)
    bounds = np.empty(len(parts) + 2, np.int64)
    group_by_part(part_index, len(parts), order, bounds)
    for k in range(len(parts)):
        lo, hi = int(bounds[k + 1]), int(bounds[k + 2])
        if hi == lo:
            continue
        sel = order[lo:hi]
        pl, nl = p_local[:, sel], n_local[:, sel]
        look = looks[k]
        albedo[sel] = look.albedo(pl, nl)
        if (
            look.emission is not None
            and lighting.emission_on
            and (not lighting.dark or look.emits_when_dark)
        ):
            emission[sel] = look.emission(pl, nl)
    out.albedo, out.emission = albedo, emission
    return out


def radiance(
    hits: SurfaceHits,
    rays_cam: tuple[np.ndarray, np.ndarray, np.ndarray],
    world_from_cam: np.ndarray,
    lighting: Lighting,
) -> np.ndarray:
    """(N, 3) float32 linear radiance towards the camera: albedo × irradiance + emission.

    Irradiance: ambient plus every point light (cosine law, inverse square; no shadows).
    """
    if hits.albedo is None or hits.emission is None:
        raise InvalidInputError("radiance() needs surface_hits(..., lighting=...) (shaded hits)")
    cam_from_world = np.linalg.inv(world_from_cam)
    if lighting.lights:
        pos = np.array([p for p, _ in lighting.lights], float)
        lights_cam = pos @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        intensity = np.array([i for _, i in lighting.lights], float)
    else:
        lights_cam, intensity = np.zeros((0, 3)), np.zeros((0, 3))
    n = len(hits.part_index)
    e = np.empty((3, n), np.float32)
    depth = np.where(hits.part_index >= 0, hits.depth_m, np.float32(0.0))
    point_light_irradiance(
        rays_cam[0],
        rays_cam[1],
        rays_cam[2],
        depth,
        hits.part_index,
        hits.normals_cam,
        np.asarray(lighting.ambient, float),
        lights_cam,
        intensity,
        e,
    )
    return hits.albedo * e.T + hits.emission


# ----------------------------------------------------------------------------- sensor
@dataclass(frozen=True)
class ColorSensorParams:
    """A small colour camera with auto-exposure.

    Parameters
    ----------
    target_mean : mean linear value the auto-exposure aims at
    smoothing : fraction of the way towards the target exposure taken per frame
    exposure_range : (min, max) exposure gain (max: the longest exposure × highest gain)
    read_noise : σ of the read noise at gain 1, linear units
    shot_noise : shot-noise scale: σ² = shot_noise · value · gain
    blur_px : σ of the optical blur, pixels
    """

    target_mean: float = 0.18
    smoothing: float = 0.35
    exposure_range: tuple[float, float] = (0.05, 8.0)
    read_noise: float = 0.0006
    shot_noise: float = 0.0004
    blur_px: float = 0.6


@dataclass(eq=False)
class ColorSensor:
    """Stateful colour sensor: exposure follows the scene one frame late (see module doc)."""

    rng: np.random.Generator
    params: ColorSensorParams = field(default_factory=ColorSensorParams)
    exposure: float = 1.0

    def capture(self, radiance_img: np.ndarray) -> tuple[np.ndarray, float]:
        """(H, W, 3) float32 linear radiance → ((H, W, 3) uint8 sRGB, exposure used)."""
        p = self.params
        used = self.exposure
        img = radiance_img * np.float32(used)
        if p.blur_px > 0:
            img = np.asarray(cv2.GaussianBlur(img, (0, 0), p.blur_px), np.float32)
        gain = max(used, 1.0)  # beyond gain 1 the noise is amplified with the signal
        sigma = np.sqrt(p.shot_noise * gain * np.clip(img, 0, 1) + (p.read_noise * gain) ** 2)
        img = img + sigma.astype(np.float32) * self.rng.standard_normal(img.shape, np.float32)
        mean = float(np.mean(radiance_img))
        lo, hi = p.exposure_range
        target = hi if mean <= 0 else float(np.clip(p.target_mean / mean, lo, hi))
        self.exposure = float(np.clip(used + p.smoothing * (target - used), lo, hi))
        return srgb_u8(img), used


def _srgb_table(n: int = 16384) -> np.ndarray:
    x = np.linspace(0.0, 1.0, n)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.rint(s * 255.0).astype(np.uint8)


_SRGB = _srgb_table()


def srgb_u8(linear: np.ndarray) -> np.ndarray:
    """Linear RGB (clipped to [0, 1]) → sRGB-encoded uint8 (a 14-bit look-up table)."""
    n = len(_SRGB) - 1
    index = (np.clip(linear, 0.0, 1.0) * np.float32(n) + np.float32(0.5)).astype(np.int32)
    return _SRGB[index]


# ----------------------------------------------------------------------------- textures
def value_noise(rng: np.random.Generator, shape: tuple[int, int], cell: float) -> np.ndarray:
    """Smooth value noise, zero mean, unit σ, features about ``cell`` texels wide."""
    h, w = shape
    small = rng.standard_normal((max(2, int(h / cell) + 2), max(2, int(w / cell) + 2)))
    big = cv2.resize(small.astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    return (big - big.mean()) / max(float(big.std()), 1e-6)


def paint_texture(
    rng: np.random.Generator, rgb: tuple[float, float, float], size: int = 256
) -> np.ndarray:
    """Painted plaster: a colour with faint blotches and grain (256² texels)."""
    tone = (
        1.0 + 0.05 * value_noise(rng, (size, size), 40) + 0.025 * value_noise(rng, (size, size), 3)
    )
    return (np.asarray(rgb, np.float32)[None, None, :] * tone[..., None]).astype(np.float32)


def wood_texture(
    rng: np.random.Generator,
    rgb: tuple[float, float, float],
    planks: int = 8,
    plank_texels: int = 36,
    length: int = 1024,
) -> np.ndarray:
    """Wood planks along the columns: per-plank tone, grain lines, joints, knots."""
    h, w = planks * plank_texels, length
    rows = np.arange(h)[:, None].astype(np.float32)
    warp = 6.0 * value_noise(rng, (h, w), 60)
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * (rows + warp) / rng.uniform(5, 8))
    tone = 1.0 + 0.12 * (grain - 0.5) + 0.04 * value_noise(rng, (h, w), 2)
    img = np.asarray(rgb, np.float32)[None, None, :] * tone[..., None].astype(np.float32)
    for k in range(planks):
        band = slice(k * plank_texels, (k + 1) * plank_texels)
        img[band] *= np.float32(rng.uniform(0.8, 1.15))
        img[k * plank_texels] *= 0.45  # the joint between planks
        for joint in rng.uniform(0, w, 2).astype(int):
            img[band, joint : joint + 2] *= 0.5
        for _ in range(rng.integers(0, 3)):
            cx, cy = (
                int(rng.uniform(0, w)),
                int(k * plank_texels + rng.uniform(8, plank_texels - 8)),
            )
            cv2.ellipse(
                img,
                (cx, cy),
                (int(rng.uniform(4, 9)), int(rng.uniform(2, 5))),
                0,
                0,
                360,
                tuple(float(v) * 0.45 for v in rgb),
                -1,
            )
    return img.astype(np.float32)


def tile_texture(
    rng: np.random.Generator,
    rgb: tuple[float, float, float],
    tiles: int = 4,
    tile_texels: int = 60,
    grout: int = 2,
) -> np.ndarray:
    """Square floor tiles with grout lines, per-tile tint and speckle."""
    size = tiles * tile_texels
    img = np.empty((size, size, 3), np.float32)
    speck = 0.05 * value_noise(rng, (size, size), 1.5)
    for i in range(tiles):
        for j in range(tiles):
            tint = np.asarray(rgb, np.float32) * np.float32(rng.uniform(0.9, 1.1))
            img[
                i * tile_texels : (i + 1) * tile_texels, j * tile_texels : (j + 1) * tile_texels
            ] = tint
    img *= (1.0 + speck)[..., None]
    for k in range(tiles):
        img[k * tile_texels : k * tile_texels + grout] = 0.25
        img[:, k * tile_texels : k * tile_texels + grout] = 0.25
    return img.astype(np.float32)


def poster_image(rng: np.random.Generator, size_wh: tuple[int, int] = (200, 280)) -> np.ndarray:
    """A random poster: coloured background, shapes, a title bar and lines of 'text'."""
    w, h = size_wh
    bg = rng.uniform(0.2, 0.9, 3)
    img = np.empty((h, w, 3), np.float32)
    img[:] = bg
    for _ in range(int(rng.integers(5, 12))):
        colour = tuple(float(v) for v in rng.uniform(0.02, 0.95, 3))
        x, y = int(rng.uniform(0, w)), int(rng.uniform(0, h * 0.7))
        r = int(rng.uniform(8, w / 4))
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), r, colour, -1)
        else:
            cv2.rectangle(img, (x - r, y - r // 2), (x + r, y + r), colour, -1)
    dark = tuple(float(v) for v in rng.uniform(0.0, 0.15, 3))
    cv2.rectangle(img, (int(w * 0.08), int(h * 0.74)), (int(w * 0.92), int(h * 0.80)), dark, -1)
    for k in range(4):
        y = int(h * (0.84 + 0.035 * k))
        x1 = int(w * rng.uniform(0.5, 0.9))
        cv2.line(img, (int(w * 0.08), y), (x1, y), dark, 2)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (0.05, 0.05, 0.05), 3)  # the frame
    return img


def screen_image(rng: np.random.Generator, size_wh: tuple[int, int] = (160, 96)) -> np.ndarray:
    """A desktop on a monitor: a background gradient and a few windows (emitted radiance)."""
    w, h = size_wh
    ramp = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None, None]
    top, bottom = rng.uniform(0.1, 0.6, 3), rng.uniform(0.1, 0.6, 3)
    img = np.broadcast_to(top * (1 - ramp) + bottom * ramp, (h, w, 3)).astype(np.float32).copy()
    for _ in range(3):
        x0, y0 = int(rng.uniform(0, w * 0.6)), int(rng.uniform(0, h * 0.6))
        x1, y1 = x0 + int(rng.uniform(w * 0.2, w * 0.4)), y0 + int(rng.uniform(h * 0.2, h * 0.4))
        cv2.rectangle(img, (x0, y0), (x1, y1), (0.9, 0.9, 0.9), -1)
        cv2.rectangle(img, (x0, y0), (x1, y0 + 5), (0.2, 0.3, 0.7), -1)
        for y in range(y0 + 9, y1 - 3, 5):
            cv2.line(
                img,
                (x0 + 3, y),
                (x0 + int((x1 - x0) * rng.uniform(0.3, 0.9)), y),
                (0.2, 0.2, 0.2),
                1,
            )
    return img
