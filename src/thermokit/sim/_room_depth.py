"""A Kinect-like structured-light depth sensor: what is wrong with real depth images.

From the ideal per-pixel z (metres, camera frame) and the surface's incidence angle:

1. **lateral jitter**: each pixel reads the ideal depth at a position shifted by a Gaussian
   of ``lateral_sigma_px`` (the correlation window of the speckle matcher), nearest sample —
   at depth edges this is what puts foreground depths on background pixels and back;
2. **disparity noise and quantisation**: ``d = f·b / z`` gets Gaussian noise of
   ``disparity_sigma_px`` and is rounded to ``1 / subpixel`` px, so the z error grows as z²
   (σ_z ≈ z² σ_d / (f·b): 1.4 mm at 1 m, 1.2 cm at 3 m with the defaults) and z takes
   discrete values;
3. **holes**: beyond ``max_range_m`` or nearer than ``min_range_m``; at grazing incidence
   (dropout probability rising from 0 at ``grazing_deg[0]`` to 1 at ``grazing_deg[1]``,
   linear in the cosine); on
   surfaces that return no pattern (glass, black plastic: a per-part probability); in the
   projector's shadow — a band on the background side of each depth edge, as wide as the
   disparity jump (projector to the right of the camera, baseline ``baseline_m``);
4. **flying pixels**: at depth edges a fraction of pixels gets a depth between the two sides.

Output: (H, W) float32 metres, 0 = no measurement, never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class DepthNoise:
    """Parameters of :func:`kinect_depth` (defaults: Kinect v1, Khoshelham & Elberink 2012)."""

    baseline_m: float = 0.075
    disparity_sigma_px: float = 0.06
    subpixel: int = 8
    lateral_sigma_px: float = 0.35
    min_range_m: float = 0.45
    max_range_m: float = 4.5
    grazing_deg: tuple[float, float] = (72.0, 84.0)
    edge_jump: float = 0.04  # relative depth jump that makes an edge
    flying_fraction: float = 0.25
    edge_dropout: float = 0.3


def kinect_depth(
    z_m: np.ndarray,
    cos_incidence: np.ndarray,
    dropout: np.ndarray,
    focal_px: float,
    rng: np.random.Generator,
    params: DepthNoise | None = None,
) -> np.ndarray:
    """Noisy depth image from the ideal one.

    Parameters
    ----------
    z_m : (H, W) float32 ideal z (camera frame), metres; inf / NaN / ≤ 0 = nothing there
    cos_incidence : (H, W) float32 |cos| of the angle between viewing ray and surface normal
    dropout : (H, W) float32 per-pixel probability that the surface returns nothing
    focal_px : the depth camera's focal length, pixels
    rng : the frame's generator
    params : sensor parameters

    Returns
    -------
    (H, W) float32 metres, 0 = no data
    """
    p = params or DepthNoise()
    h, w = z_m.shape
    z = np.where(np.isfinite(z_m) & (z_m > 0), z_m, 0.0).astype(np.float32)
    # 1. lateral jitter (nearest sample: no averaging across edges)
    gx, gy = _pixel_grid(h, w)
    jitter = rng.standard_normal((2, h, w), np.float32) * np.float32(p.lateral_sigma_px)
    jx, jy = gx + jitter[0], gy + jitter[1]
    z = np.asarray(
        cv2.remap(z, jx, jy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE), np.float32
    )
    cos_i = cv2.remap(
        cos_incidence.astype(np.float32), jx, jy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE
    )
    drop = cv2.remap(
        dropout.astype(np.float32), jx, jy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE
    )
    valid = (z >= p.min_range_m) & (z <= p.max_range_m)  # no pattern is decoded beyond
    z[~valid] = 0.0
    fb = np.float32(focal_px * p.baseline_m)
    disparity = np.zeros_like(z)
    disparity[valid] = fb / z[valid]
    # 3. edges and the projector's shadow (on the ideal disparity)
    edge = _edges(z, valid, p.edge_jump)
    shadow = _projector_shadow(disparity, valid)
    # 2. disparity noise and quantisation
    noisy = disparity + rng.standard_normal((h, w), np.float32) * np.float32(p.disparity_sigma_px)
    q = np.rint(noisy * p.subpixel) / np.float32(p.subpixel)
    out = np.zeros_like(z)
    ok = valid & (q > 0)
    out[ok] = fb / q[ok]
    # 4. flying pixels: a mix of the two sides of the edge
    u_edge = rng.random(int(edge.sum()), np.float32)
    flying = np.zeros((h, w), bool)
    flying[edge] = u_edge < p.flying_fraction
    edge_lost = np.zeros((h, w), bool)
    edge_lost[edge] = (u_edge >= p.flying_fraction) & (
        u_edge < p.flying_fraction + (1 - p.flying_fraction) * p.edge_dropout
    )
    if flying.any():
        near = cv2.erode(np.where(valid, z, np.float32(1e4)), np.ones((3, 3), np.uint8))
        far = cv2.dilate(z, np.ones((3, 3), np.uint8))
        mix = rng.random(int(flying.sum()), np.float32)
        out[flying] = near[flying] + mix * (far[flying] - near[flying])
    # holes
    # grazing: probability linear in the angle between the two limits (cosines compared)
    c0, c1 = np.cos(np.deg2rad(p.grazing_deg)).astype(np.float32)
    grazing = np.clip((c0 - cos_i) / (c0 - c1), 0.0, 1.0)
    lost = rng.random((h, w), np.float32) < np.maximum(grazing, drop)
    lost |= shadow
    lost |= edge_lost
    lost |= (out < p.min_range_m) | (out > p.max_range_m)
    out[lost] = 0.0
    return out.astype(np.float32)


_GRIDS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


def _pixel_grid(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Column and row coordinates (H, W) float32 (cached per image size; read-only)."""
    if (h, w) not in _GRIDS:
        gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        gx.flags.writeable = gy.flags.writeable = False
        _GRIDS[(h, w)] = (gx, gy)
    return _GRIDS[(h, w)]


def _edges(z: np.ndarray, valid: np.ndarray, jump: float) -> np.ndarray:
    """Pixels next to a depth discontinuity (relative jump > ``jump``) or to a hole."""
    zz = np.where(valid, z, np.float32(0))
    hi = cv2.dilate(zz, np.ones((3, 3), np.uint8))
    lo = cv2.erode(np.where(valid, zz, np.float32(1e4)), np.ones((3, 3), np.uint8))
    return valid & ((hi - lo) > jump * np.maximum(lo, 0.1))


def _projector_shadow(disparity: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Pixels the projector (``baseline_m`` to the camera's right) cannot light.

    The pattern that would land on pixel c is blocked when a pixel j > c to its right is
    nearer by more than the column distance in disparity: ``d[j] − d[c] > j − c``, i.e.
    ``max_{j > c} (d[j] − j) > d[c] − c`` — one reverse running maximum per row. Surfaces
    that turn away from the projector (disparity growing by more than 1 px per px) are
    shadowed by the same test.
    """
    h, w = disparity.shape
    g = np.where(valid, disparity, 0.0).astype(np.float32) - np.arange(w, dtype=np.float32)
    suffix = np.maximum.accumulate(g[:, ::-1], axis=1)[:, ::-1]
    beyond = np.full((h, w), -np.inf, np.float32)
    beyond[:, :-1] = suffix[:, 1:]
    return valid & (beyond > g + 0.5)
