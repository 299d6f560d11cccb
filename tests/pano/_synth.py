"""Synthetic frames with exactly known geometry for the pano / localize / registration tests.

Each frame is computed pixel by pixel from the camera model and the rig pose (forward:
camera pixel → ray → scene), never through the code under test (backward tables).
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit.camera import CylindricalCamera, Rig


def cylinder_hits(rig: Rig, name: str, radius_m: float) -> np.ndarray:
    """(H·W, 3) rig-frame points where each pixel's ray meets the cylinder of radius R."""
    cam = rig[name]
    pose = rig.rig_from_cam[name]
    d = cam.unproject(cam.pixel_grid()) @ pose[:3, :3].T
    c = pose[:3, 3]
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (c[0] * d[:, 0] + c[1] * d[:, 1])
    cc = c[0] ** 2 + c[1] ** 2 - radius_m**2
    s = (-b + np.sqrt(b * b - 4 * a * cc)) / (2 * a)
    return c + s[:, None] * d


def coordinate_frames(
    rig: Rig, pano: CylindricalCamera, radius_m: float
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per camera two float32 images: the panorama (u, v) where a perfect stitch shows each pixel.

    ``u`` is stored relative to the camera's own centre column (continuous).
    """
    out = {}
    for name in rig.names:
        cam = rig[name]
        q = cylinder_hits(rig, name, radius_m)
        u = pano.u_from_azimuth(np.arctan2(q[:, 1], q[:, 0]))
        v = pano.cy - pano.focal_px * q[:, 2] / radius_m
        axis = rig.rig_from_cam[name][:3, 2]
        u0 = float(pano.u_from_azimuth(np.arctan2(axis[1], axis[0])))
        du = pano.cyclic_du(np.full_like(u, u0), u)
        out[name] = (
            du.reshape(cam.height, cam.width).astype(np.float32),
            v.reshape(cam.height, cam.width).astype(np.float32),
        )
    return out


def smooth_scene_c(azimuth_rad: np.ndarray, height: np.ndarray) -> np.ndarray:
    """A smooth 'temperature' (°C) on the projection cylinder (azimuth, height z/R)."""
    return (
        20.0
        + 6.0 * np.sin(3 * azimuth_rad)
        + 3.0 * np.cos(2 * azimuth_rad + 2 * height)
        + 5.0 * height
    )


def scene_frames(rig: Rig, radius_m: float) -> dict[str, np.ndarray]:
    """Per camera float32 °C frames of :func:`smooth_scene_c` on the cylinder of radius R."""
    out = {}
    for name in rig.names:
        cam = rig[name]
        q = cylinder_hits(rig, name, radius_m)
        t = smooth_scene_c(np.arctan2(q[:, 1], q[:, 0]), q[:, 2] / radius_m)
        out[name] = t.reshape(cam.height, cam.width).astype(np.float32)
    return out


def render_marker(
    rig: Rig,
    name: str,
    vehicle_from_rig: np.ndarray,
    corners_vehicle: np.ndarray,
    *,
    marker_id: int = 7,
    supersample: int = 6,
    psf_sigma_px: float = 0.6,
    noise_c: float = 0.05,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """°C image of camera ``name``: a horizontal ArUco hood marker on a warm hood plane.

    ``corners_vehicle`` (4, 3) are the marker's outer corners in ArUco order (TL, TR, BR, BL).
    Warm paint (41 °C apparent) for white cells and the one-cell quiet zone, cold bare steel
    (−8 °C apparent) for black cells, 30 °C hood around it, −20 °C sky above the horizon.
    """
    cam = rig[name]
    bits = (
        cv2.aruco.generateImageMarker(
            cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), marker_id, 6
        )
        > 127
    )
    tl, tr, _, bl = corners_vehicle
    ex, ey = tr - tl, bl - tl
    size = np.linalg.norm(ex)
    ex, ey = ex / size, ey / size
    z_m = tl[2]
    vehicle_from_cam = vehicle_from_rig @ rig.rig_from_cam[name]
    w, h = cam.resolution_wh
    o = vehicle_from_cam[:3, 3]

    def shade(uv: np.ndarray) -> np.ndarray:
        d = cam.unproject(uv) @ vehicle_from_cam[:3, :3].T
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (z_m - o[2]) / d[:, 2]
        rel = o + s[:, None] * d - tl
        a = rel @ ex / (size / 6)  # cells along the pattern rows
        b = rel @ ey / (size / 6)
        hit = (s > 0) & (a >= -1) & (a < 7) & (b >= -1) & (b < 7)
        inside = hit & (a >= 0) & (a < 6) & (b >= 0) & (b < 6)
        white = np.ones(len(a), bool)
        ai = np.clip(np.floor(np.nan_to_num(a)), 0, 5).astype(int)
        bi = np.clip(np.floor(np.nan_to_num(b)), 0, 5).astype(int)
        white[inside] = bits[bi[inside], ai[inside]]
        return np.where(hit, np.where(white, 41.0, -8.0), np.where(d[:, 2] > 0, -20.0, 30.0))

    n = supersample
    acc = shade(cam.pixel_grid()).reshape(h, w) * n**2
    # supersample the marker's neighbourhood only
    uv_c = cam.project((corners_vehicle - o) @ vehicle_from_cam[:3, :3])
    pad = 0.4 * float(np.ptp(uv_c[:, 0])) + 3
    c0, c1 = int(max(0, uv_c[:, 0].min() - pad)), int(min(w, uv_c[:, 0].max() + pad + 1))
    r0, r1 = int(max(0, uv_c[:, 1].min() - pad)), int(min(h, uv_c[:, 1].max() + pad + 1))
    uu, vv = np.meshgrid(np.arange(c0, c1, dtype=float), np.arange(r0, r1, dtype=float))
    sub = (np.arange(n) + 0.5) / n - 0.5
    patch = np.zeros(uu.shape)
    for dy in sub:
        for dx in sub:
            patch += shade(np.stack([(uu + dx).ravel(), (vv + dy).ravel()], 1)).reshape(uu.shape)
    acc[r0:r1, c0:c1] = patch
    img = (acc / n**2).astype(np.float32)
    if psf_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), psf_sigma_px)
    if noise_c > 0:
        gen = rng if rng is not None else np.random.default_rng(0)
        img = img + gen.normal(0, noise_c, img.shape).astype(np.float32)
    return img
