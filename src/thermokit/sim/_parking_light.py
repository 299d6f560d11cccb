"""Outdoor visible-band light and the head's two visible sensors for the ``parking`` test bed.

What :mod:`thermokit.sim._visible` has (albedo looks, point lights, the auto-exposed 8-bit
colour sensor) plus what an outdoor scene needs:

- **sun**: a directional light with hard shadows from a shadow map (the casters traced by
  the renderer through a far, narrow pinhole looking along the sun's rays);
- **sky**: ambient light from the visible part of the sky (a surface tilted by ``n`` sees
  ``(1 + n_z) / 2`` of it) plus light bounced off the ground; under a car the sky is only
  seen through the gap between body and ground, ``½ sin²(atan(h / d))`` of it (``h`` the
  gap, ``d`` the distance to the nearest footprint edge) — the deep shadow that makes the
  sunlit lot a 10⁴:1 scene;
- **lamps** (night): the street lamps as point lights (inverse square, no shadows), their
  heads and the moving cars' headlights as emitters;
- :class:`HdrSensor`: linear 16-bit grey, exposure following the previous frame's brightest
  pixel with headroom (no clipping unless the scene brightens by more than that between
  frames), shot and read noise;
- :func:`tca_remap`: transversal chromatic aberration (per-channel radial scale about the
  principal point), applied to the colour camera's radiance before its sensor.

Radiance units: the sun gives irradiance 1 on a surface facing it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numba
import numpy as np

from thermokit.camera import PinholeCamera
from thermokit.geometry import transform_from
from thermokit.sim._objects import Scene
from thermokit.sim._render import Renderer
from thermokit.sim._visible import Lighting, SurfaceHits

#: objects that only receive light (the ground planes)
GROUND_CLASSES = ("ground", "pavement", "ramp", "road")
#: sun: from the south-south-west, 40° up
SUN_AZIMUTH_DEG = 215.0  # clockwise from north
SUN_ELEVATION_DEG = 40.0
_UNDER_CAR_GAP_M = 0.25  # the car body's lower face (see thermokit.sim.car)


@dataclass(frozen=True)
class OutdoorLight:
    """One lighting condition: sun, sky, lamps, emitters on or off."""

    name: str
    sun_irradiance: float
    sky_irradiance: float
    lamps: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = ()
    emission_on: bool = False
    sun_dir: np.ndarray = field(default_factory=lambda: sun_direction())

    def lighting(self) -> Lighting:
        """The point-light part for :func:`thermokit.sim._visible.radiance`."""
        return Lighting(ambient=(0.0, 0.0, 0.0), lights=self.lamps, emission_on=self.emission_on)


def sun_direction(
    azimuth_deg: float = SUN_AZIMUTH_DEG, elevation_deg: float = SUN_ELEVATION_DEG
) -> np.ndarray:
    """(3,) unit vector towards the sun, site frame (x east, y north, z up)."""
    az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    return np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)])


def outdoor_light(name: str, lamp_heads: list[tuple[float, float, float]]) -> OutdoorLight:
    """``sun`` (clear day), ``shade`` (overcast: sky only) or ``night`` (street lamps)."""
    if name == "sun":
        return OutdoorLight("sun", 1.0, 0.12)
    if name == "shade":
        return OutdoorLight("shade", 0.0, 0.3)
    warm = (0.011, 0.0088, 0.006)  # ~30 lux under a 6 m lamp (sun = 100 klux)
    return OutdoorLight("night", 0.0, 2e-5, tuple((p, warm) for p in lamp_heads), True)


class SunShadow:
    """Shadow map of the sun: which site points see it.

    A pinhole 3 km up the sun's rays looking at ``centre`` covers ``extent_m`` with
    ``resolution`` texels (nearly orthographic); the renderer traces the casters (every
    object but the ground planes) into it.
    """

    def __init__(
        self, sun_dir: np.ndarray, centre: tuple[float, float, float] = (26.0, 0.0, 0.0),
        extent_m: float = 90.0, resolution: int = 1536,
    ) -> None:  # fmt: skip
        distance = 3000.0
        f = distance * resolution / extent_m
        c = (resolution - 1) / 2
        self.camera = PinholeCamera(np.array([[f, 0, c], [0, f, c], [0, 0, 1.0]]),
                                    (resolution, resolution))  # fmt: skip
        z = -np.asarray(sun_dir, float)
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        self.world_from_cam = transform_from(np.stack([x, y, z], 1),
                                             np.asarray(centre) - distance * z)  # fmt: skip
        self.cam_from_world = np.linalg.inv(self.world_from_cam)
        self.renderer = Renderer(self.camera, supersample=1, psf_sigma_px=0.0)
        self.texel_m = extent_m / resolution

    def depth(self, scene: Scene, t_s: float) -> np.ndarray:
        """(R, R) float32 distance from the sun camera to the first caster (inf: none)."""
        casters = Scene([o for o in scene.objects if o.class_name not in GROUND_CLASSES])
        depth, _, _ = self.renderer.trace(casters, self.world_from_cam, t_s)
        return depth


def _cars(scene: Scene, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Active cars: (C, 3, 3) rotations, (C, 3) origins (site), (C, 3) body half-size + gap."""
    rots, origins, ext = [], [], []
    for obj in scene.objects:
        if obj.class_name != "car" or not obj.is_active(t_s):
            continue
        body = obj.parts[0].shape
        lo, hi = np.asarray(body.lo), np.asarray(body.hi)  # type: ignore[union-attr]
        pose = obj.world_from_object(t_s)
        rots.append(pose[:3, :3])
        origins.append(pose[:3, 3])
        ext.append((hi[0], hi[1], lo[2]))
    if not rots:
        return np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 3))
    return np.array(rots), np.array(origins), np.array(ext)


@numba.njit(cache=True)
def _irradiance(
    pts,
    nrm,
    hit,
    sun_dir,
    sun_e,
    sky_e,
    bounce_e,
    use_shadow,
    sun_from_world,
    f,
    c,
    depth,
    bias,
    car_rot,
    car_origin,
    car_ext,
    out,
):  # pragma: no cover - compiled
    n = pts.shape[1]
    res = depth.shape[0]
    for i in range(n):
        if not hit[i]:
            out[i] = 0.0
            continue
        x, y, z = pts[0, i], pts[1, i], pts[2, i]
        nz = nrm[2, i]
        vis = 1.0
        for k in range(car_rot.shape[0]):  # under a car: sky through the gap only
            dx, dy, dz = x - car_origin[k, 0], y - car_origin[k, 1], z - car_origin[k, 2]
            r = car_rot[k]
            qx = r[0, 0] * dx + r[1, 0] * dy + r[2, 0] * dz
            qy = r[0, 1] * dx + r[1, 1] * dy + r[2, 1] * dz
            qz = r[0, 2] * dx + r[1, 2] * dy + r[2, 2] * dz
            hx, hy, gap = car_ext[k, 0], car_ext[k, 1], car_ext[k, 2]
            if abs(qx) < hx and abs(qy) < hy and qz < gap:
                d = max(min(hx - abs(qx), hy - abs(qy)), 1e-3)
                h = max(gap - qz, 0.01)
                s = math.sin(math.atan2(h, d))
                vis = min(vis, 0.5 * s * s)
        e = sky_e * 0.5 * (1.0 + nz) * vis + bounce_e * 0.5 * (1.0 - nz) * vis
        if sun_e > 0:
            cos = nrm[0, i] * sun_dir[0] + nrm[1, i] * sun_dir[1] + nrm[2, i] * sun_dir[2]
            if cos > 0:
                lit = 1.0
                if use_shadow:
                    m = sun_from_world
                    px = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z + m[0, 3]
                    py = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z + m[1, 3]
                    pz = m[2, 0] * x + m[2, 1] * y + m[2, 2] * z + m[2, 3]
                    if pz > 0:  # 2 x 2 percentage-closer filtering (bilinear weights)
                        fu = f * px / pz + c
                        fv = f * py / pz + c
                        u0 = math.floor(fu)
                        v0 = math.floor(fv)
                        au, av = fu - u0, fv - v0
                        dist = math.sqrt(px * px + py * py + pz * pz)
                        acc = 0.0
                        for dv in range(2):
                            for du in range(2):
                                uu, vv = u0 + du, v0 + dv
                                wgt = (au if du else 1.0 - au) * (av if dv else 1.0 - av)
                                if 0 <= uu < res and 0 <= vv < res:
                                    if depth[vv, uu] >= dist - bias:
                                        acc += wgt
                                else:
                                    acc += wgt
                        lit = acc
                e += sun_e * cos * lit
        out[i] = e


def sun_and_sky(
    hits: SurfaceHits, points_world: np.ndarray, world_from_cam: np.ndarray,
    light: OutdoorLight, scene: Scene, t_s: float, shadow: SunShadow | None,
    shadow_depth: np.ndarray | None,
) -> np.ndarray:  # fmt: skip
    """(N,) float32 irradiance from the sun (with shadows) and the sky (with occlusion).

    ``points_world``: (3, N) float32 hit points, site frame.
    """
    hit = hits.part_index >= 0
    n_world = np.ascontiguousarray(world_from_cam[:3, :3].astype(np.float32) @ hits.normals_cam)
    bounce = 0.1 * (light.sun_irradiance * light.sun_dir[2] + light.sky_irradiance)
    rot, origin, ext = _cars(scene, t_s)
    out = np.empty(len(hit), np.float32)
    use = shadow is not None and shadow_depth is not None
    sun_from_world = shadow.cam_from_world if shadow is not None else np.eye(4)
    f = float(shadow.camera.K[0, 0]) if shadow is not None else 1.0
    c = float(shadow.camera.K[0, 2]) if shadow is not None else 0.0
    depth = shadow_depth if shadow_depth is not None else np.zeros((1, 1), np.float32)
    bias = 0.03 + 2.5 * shadow.texel_m if shadow is not None else 0.0
    _irradiance(np.ascontiguousarray(points_world, np.float32), n_world, hit,
                np.asarray(light.sun_dir, float), float(light.sun_irradiance),
                float(light.sky_irradiance), float(bounce), use, sun_from_world, f, c, depth,
                bias, rot, origin, ext, out)  # fmt: skip
    return out


def sky_radiance(rays_world_z: np.ndarray, light: OutdoorLight) -> np.ndarray:
    """(N,) radiance of the sky where nothing is hit (brighter towards the horizon)."""
    base = light.sky_irradiance / np.pi
    return (base * (1.4 - 0.6 * np.clip(rays_world_z, 0.0, 1.0))).astype(np.float32)


# ----------------------------------------------------------------------------- sensors
@dataclass(frozen=True)
class HdrParams:
    """A linear 16-bit high-dynamic-range grey camera.

    Parameters
    ----------
    headroom : the exposure puts the previous frame's brightest pixel at
        ``full_scale / headroom``
    counts_per_electron : conversion gain (shot noise σ² = counts / gain … in counts²)
    read_noise_counts : σ of the read noise, counts
    blur_px : σ of the optical blur, pixels
    """

    headroom: float = 1.6
    counts_per_electron: float = 0.5
    read_noise_counts: float = 1.2
    blur_px: float = 0.5
    full_scale: int = 65535


@dataclass(eq=False)
class HdrSensor:
    """Stateful HDR sensor: the exposure follows the previous frame's maximum."""

    rng: np.random.Generator
    params: HdrParams = field(default_factory=HdrParams)
    exposure: float | None = None

    def capture(self, radiance_grey: np.ndarray) -> tuple[np.ndarray, float]:
        """(H, W) float32 linear radiance → ((H, W) uint16 counts, exposure used)."""
        p = self.params
        peak = float(np.max(radiance_grey)) if radiance_grey.size else 0.0
        if self.exposure is None:  # the first frame: metered on itself
            self.exposure = p.full_scale / p.headroom / max(peak, 1e-9)
        used = self.exposure
        img = radiance_grey * np.float32(used)
        if p.blur_px > 0:
            img = np.asarray(cv2.GaussianBlur(img, (0, 0), p.blur_px), np.float32)
        sigma = np.sqrt(np.maximum(img, 0) * p.counts_per_electron + p.read_noise_counts**2)
        img = img + sigma.astype(np.float32) * self.rng.standard_normal(img.shape, np.float32)
        self.exposure = p.full_scale / p.headroom / max(peak, 1e-9)
        return np.clip(np.rint(img), 0, p.full_scale).astype(np.uint16), used


def grey(rgb: np.ndarray) -> np.ndarray:
    """Linear RGB (…, 3) → linear luminance (Rec. 709 weights; the HDR camera is mono)."""
    return (rgb @ np.array([0.2126, 0.7152, 0.0722], np.float32)).astype(np.float32)


_TCA_MAPS: dict[tuple[int, int, float, float, float], tuple[np.ndarray, np.ndarray]] = {}


def tca_remap(
    rgb: np.ndarray, principal_uv: tuple[float, float], scale: dict[str, float]
) -> np.ndarray:
    """Apply transversal chromatic aberration: channel c scaled by ``scale[c]`` about the centre.

    A point imaged at ``u`` in green appears at ``c + s · (u − c)`` in a channel of scale
    ``s`` (bilinear resampling, edge pixels replicated).
    """
    h, w = rgb.shape[:2]
    out = rgb.copy()
    cx, cy = principal_uv
    for ch, key in ((0, "r"), (2, "b")):
        s = float(scale[key])
        if s == 1.0:
            continue
        cache = (w, h, cx, cy, s)
        if cache not in _TCA_MAPS:
            u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
            _TCA_MAPS[cache] = (
                (cx + (u - cx) / s).astype(np.float32),
                (cy + (v - cy) / s).astype(np.float32),
            )
        mx, my = _TCA_MAPS[cache]
        out[..., ch] = cv2.remap(np.ascontiguousarray(rgb[..., ch]), mx, my, cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    return out
