"""A survey drawn for the ground-calibration tests (independent of the code under test).

A mast camera (9 m, looking north, tilted down) over three ground planes — ``lot`` (z = 0),
``pavement`` (kerb-raised, z = 0.15 m, west of the lot) and ``ramp`` (east of the lot,
sloping down 8 %) — with hot-water buckets (vertical cylinders, r 0.15 m, h 0.3 m: top
60 °C, wall 50 °C) and white painted discs (0.3 m) at surveyed points, a warm person and a
hot car bonnet as distractors, and a shadow over part of the lot (a 30:1 sun/shade scene
for the visible cameras). Every pixel is ray-cast through the *true, distorted* camera at
``SUPERSAMPLE``² rays and box-filtered, blurred and given noise; buckets are intersected as
cylinders (wall and top), so their blob is the real silhouette. The truth is the camera's
pose and the surveyed points.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from thermokit.camera import PinholeCamera, RadTanDistortion, save
from thermokit.geometry import invert_transform, transform_from
from thermokit.io import Recording
from thermokit.sim import look_rotation
from thermokit.thermal import LinearRadiometry, ThermalFrame

SUPERSAMPLE = 2
#: plane name → (x0, x1) extent in x; every plane spans y 6 … 45 m
PLANES = {"pavement": (-14.0, -5.0), "lot": (-5.0, 6.0), "ramp": (6.0, 16.0)}
Y_RANGE = (6.0, 45.0)
BUCKET_R, BUCKET_H = 0.15, 0.3
MARK_D = 0.3
#: a person and a warm box: (base point, radius, height)
DISTRACTORS = [(np.array([1.0, 20.0, 0.0]), 0.25, 1.7), (np.array([-8.0, 26.0, 0.15]), 0.9, 0.8)]
DISTRACTORS_XY = [q[:2] for q, _, _ in DISTRACTORS]


def plane_z(name: str, x: np.ndarray) -> np.ndarray:
    if name == "pavement":
        return np.full_like(x, 0.15)
    if name == "ramp":
        return -0.08 * (x - 6.0)
    return np.zeros_like(x)


def plane_abc(name: str) -> tuple[float, float, float]:
    return {"pavement": (0.0, 0.0, 0.15), "lot": (0.0, 0.0, 0.0), "ramp": (-0.08, 0.0, 0.48)}[name]


@dataclass
class DrawnCamera:
    name: str
    kind: str
    camera: PinholeCamera
    cam_from_site: np.ndarray


@dataclass
class DrawnSurvey:
    folder: Path
    cameras: dict[str, DrawnCamera]
    points: dict[str, np.ndarray]  # point id -> xyz
    kinds: dict[str, str]
    planes: dict[str, str]


def mast(
    name: str, kind: str, resolution_wh: tuple[int, int], hfov_deg: float, offset_x: float
) -> DrawnCamera:
    dist = RadTanDistortion((-0.10, 0.02, 0.0, 0.0, 0.0))
    cam = PinholeCamera.from_hfov(resolution_wh, hfov_deg, dist)
    site_from_cam = transform_from(
        look_rotation(np.deg2rad(90.0 + 2.0), np.deg2rad(27.0), np.deg2rad(0.8)),
        (0.5 + offset_x, -2.0, 9.0),
    )
    return DrawnCamera(name, kind, cam, invert_transform(site_from_cam))


def _which_plane(x: np.ndarray) -> np.ndarray:
    out = np.full(x.shape, "", dtype=object)
    for name, (x0, x1) in PLANES.items():
        out[(x >= x0) & (x < x1)] = name
    return out


def place_points(
    cams: list[DrawnCamera], rng: np.random.Generator, per_plane: int
) -> tuple[dict[str, np.ndarray], dict[str, str], dict[str, str]]:
    """Buckets and marks spread over each plane's part that every camera sees."""
    pts: dict[str, np.ndarray] = {}
    kinds: dict[str, str] = {}
    planes: dict[str, str] = {}
    n = 0
    for name, (x0, x1) in PLANES.items():
        for kind in ("bucket", "mark"):
            m = 3000
            xy = np.c_[rng.uniform(x0 + 0.6, x1 - 0.6, m), rng.uniform(Y_RANGE[0] + 1.0, 34.0, m)]
            cand = np.c_[xy, plane_z(name, xy[:, 0])]
            ok = np.ones(m, bool)
            uvs = []
            for c in cams:
                pc = cand @ c.cam_from_site[:3, :3].T + c.cam_from_site[:3, 3]
                uv, valid = c.camera.project(pc, return_valid=True)
                uv = np.nan_to_num(uv, nan=-1e9)
                ok &= valid & c.camera.in_image(uv, 0.08 * c.camera.width)
                for q, r, hh in DISTRACTORS:  # not hidden behind a distractor
                    box = q + np.array(
                        [[i * r, j * r, k * hh] for i in (-1, 1) for j in (-1, 1) for k in (0, 1)]
                    )
                    buv = c.camera.project(box @ c.cam_from_site[:3, :3].T + c.cam_from_site[:3, 3])
                    inside = np.all(uv > buv.min(axis=0) - 6, axis=1)
                    ok &= ~(inside & np.all(uv < buv.max(axis=0) + 6, axis=1))
                uvs.append((uv, 0.04 * c.camera.width))
            chosen: list[int] = []
            prev = np.array(list(pts.values())).reshape(-1, 3)
            prev_uv = []
            for c in cams:
                if len(prev):
                    pc = prev @ c.cam_from_site[:3, :3].T + c.cam_from_site[:3, 3]
                    prev_uv.append(c.camera.project(pc))
                else:
                    prev_uv.append(np.zeros((0, 2)))
            for i in np.flatnonzero(ok):
                if len(chosen) >= per_plane:
                    break
                if len(prev) and np.min(np.linalg.norm(prev[:, :2] - cand[i, :2], axis=1)) < 2.0:
                    continue
                if chosen and np.min(np.linalg.norm(cand[chosen, :2] - cand[i, :2], axis=1)) < 2.0:
                    continue
                if any(np.hypot(*(cand[i, :2] - q)) < 2.0 for q in DISTRACTORS_XY):
                    continue
                far = True
                for (uv, gap), puv in zip(uvs, prev_uv, strict=True):
                    others = np.r_[puv, uv[chosen]]
                    if len(others) and np.min(np.linalg.norm(others - uv[i], axis=1)) < gap:
                        far = False
                if far:
                    chosen.append(int(i))
            for i in chosen:
                n += 1
                pid = f"{'B' if kind == 'bucket' else 'M'}{n:02d}"
                pts[pid], kinds[pid], planes[pid] = cand[i], kind, name
    return pts, kinds, planes


def _rays(camera: PinholeCamera, s: int) -> np.ndarray:
    w, h = camera.resolution_wh
    u = (np.arange(w * s) + 0.5) / s - 0.5
    v = (np.arange(h * s) + 0.5) / s - 0.5
    uu, vv = np.meshgrid(u, v)
    rays, ok = camera.unproject(np.c_[uu.ravel(), vv.ravel()], return_valid=True)
    rays[~ok] = np.nan
    return rays


def render(
    dc: DrawnCamera,
    points: dict[str, np.ndarray],
    kinds: dict[str, str],
    rng: np.random.Generator,
) -> np.ndarray:
    """The camera's survey image as recorded (thermal °C float32, hdr uint16, color RGB)."""
    s = SUPERSAMPLE
    cam = dc.camera
    w, h = cam.resolution_wh
    site_from_cam = invert_transform(dc.cam_from_site)
    d = _rays(cam, s) @ site_from_cam[:3, :3].T
    o = site_from_cam[:3, 3]
    thermal = dc.kind == "thermal"
    best = np.full(len(d), np.inf)
    value = np.full(len(d), -20.0 if thermal else 0.6)  # sky
    with np.errstate(invalid="ignore", divide="ignore"):
        for name, (x0, x1) in PLANES.items():
            a, _, c = plane_abc(name)
            # z = a x + c on the plane: o_z + t d_z = a (o_x + t d_x) + c
            t = (a * o[0] + c - o[2]) / (d[:, 2] - a * d[:, 0])
            p = o + t[:, None] * d
            hit = (t > 0) & (p[:, 0] >= x0) & (p[:, 0] < x1) & (p[:, 1] > -5) & (t < best)
            best[hit] = t[hit]
            gx, gy = p[hit, 0], p[hit, 1]
            grain = np.sin(1.7 * gx + 0.3) * np.cos(1.3 * gy) + 0.5 * np.sin(5.1 * gx * 0.7 + gy)
            if thermal:
                base = {"lot": 12.0, "pavement": 14.0, "ramp": 11.0}[name]
                value[hit] = base + 0.6 * grain + 0.02 * gy
            else:
                albedo = {"lot": 0.08, "pavement": 0.18, "ramp": 0.1}[name] * (1 + 0.15 * grain)
                shade = (gx > -2.0) & (gx < 3.0) & (gy > 14.0)  # a building's shadow
                value[hit] = albedo * np.where(shade, 1.0 / 30.0, 1.0)
                # painted discs: a coarse grid of the hit points finds the few near each disc
                cell = np.floor(np.c_[gx, gy] / 0.5).astype(np.int64)
                key = cell[:, 0] * 100000 + cell[:, 1]
                order = np.argsort(key, kind="stable")
                skey = key[order]
                hit_idx = np.flatnonzero(hit)
                for pid, q in points.items():
                    if kinds[pid] != "mark":
                        continue
                    cx, cy = int(np.floor(q[0] / 0.5)), int(np.floor(q[1] / 0.5))
                    for ix in (cx - 1, cx, cx + 1):
                        lo = np.searchsorted(skey, ix * 100000 + cy - 1)
                        hi = np.searchsorted(skey, ix * 100000 + cy + 2)
                        sel = order[lo:hi]
                        on = (gx[sel] - q[0]) ** 2 + (gy[sel] - q[1]) ** 2 <= (MARK_D / 2) ** 2
                        sel = sel[on]
                        value[hit_idx[sel]] = 0.85 * np.where(shade[sel], 1.0 / 30.0, 1.0)
        # vertical cylinders: buckets (and a person, a car bonnet box as distractors)
        cyl = [
            (q, BUCKET_R, BUCKET_H, 50.0, 60.0, 0.35)
            for pid, q in points.items()
            if kinds[pid] == "bucket"
        ]
        (p0, r0, h0), (p1, r1, h1) = DISTRACTORS
        cyl.append((p0, r0, h0, 29.0, 33.0, 0.3))  # a person
        cyl.append((p1, r1, h1, 45.0, 55.0, 0.4))  # a warm box
        grid = np.arange(len(d)).reshape(h * s, w * s)
        for q, r, hh, wall, top, alb in cyl:
            corners = q + np.array(
                [[i * r, j * r, k * hh] for i in (-1, 1) for j in (-1, 1) for k in (0, 1)]
            )
            pc = corners @ dc.cam_from_site[:3, :3].T + dc.cam_from_site[:3, 3]
            if np.any(pc[:, 2] <= 0):
                continue
            uv = cam.project(pc)
            u0, v0 = np.floor((uv.min(axis=0) - 3) * s).astype(int)
            u1, v1 = np.ceil((uv.max(axis=0) + 3) * s).astype(int)
            if u1 < 0 or v1 < 0 or u0 >= w * s or v0 >= h * s:
                continue
            idx = grid[max(v0, 0) : v1, max(u0, 0) : u1].ravel()
            dd = d[idx]
            dx, dy = o[0] - q[0], o[1] - q[1]
            aa = dd[:, 0] ** 2 + dd[:, 1] ** 2
            bb = 2 * (dx * dd[:, 0] + dy * dd[:, 1])
            cc = dx * dx + dy * dy - r * r
            disc = bb * bb - 4 * aa * cc
            t = (-bb - np.sqrt(disc)) / (2 * aa)
            z = o[2] + t * dd[:, 2]
            hit = (disc > 0) & (t > 0) & (z >= q[2]) & (z <= q[2] + hh) & (t < best[idx])
            best[idx[hit]] = t[hit]
            value[idx[hit]] = wall if thermal else alb * 0.7
            tt = (q[2] + hh - o[2]) / dd[:, 2]
            pt = o + tt[:, None] * dd
            hit = (tt > 0) & ((pt[:, 0] - q[0]) ** 2 + (pt[:, 1] - q[1]) ** 2 <= r * r)
            hit &= tt < best[idx]
            best[idx[hit]] = tt[hit]
            value[idx[hit]] = top if thermal else alb
    value = np.nan_to_num(value, nan=-20.0 if thermal else 0.6)
    img = cv2.resize(value.reshape(h * s, w * s), (w, h), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    if thermal:
        return (img + rng.normal(0, 0.08, img.shape)).astype(np.float32)
    counts = img * 40000.0
    counts = counts + rng.normal(0, 1.0, counts.shape) * np.sqrt(counts + 4.0)
    if dc.kind == "hdr":
        return np.clip(np.rint(counts), 0, 65535).astype(np.uint16)
    lin = np.clip(counts / 40000.0 * 1.2, 0, 1)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    g = np.clip(np.rint(srgb * 255), 0, 255).astype(np.uint8)
    return np.dstack([g, g, g])


def outline_uv(dc: DrawnCamera, name: str) -> np.ndarray:
    """The plane's visible outline in the undistorted image (as an installer would draw it)."""
    x0, x1 = PLANES[name]
    y0, y1 = Y_RANGE
    t = np.linspace(0, 1, 40)
    edges = [
        np.c_[x0 + (x1 - x0) * t, np.full(40, y0)],
        np.c_[np.full(40, x1), y0 + (y1 - y0) * t],
        np.c_[x1 - (x1 - x0) * t, np.full(40, y1)],
        np.c_[np.full(40, x0), y1 - (y1 - y0) * t],
    ]
    xy = np.concatenate(edges)
    xyz = np.c_[xy, plane_z(name, xy[:, 0])]
    pc = xyz @ dc.cam_from_site[:3, :3].T + dc.cam_from_site[:3, 3]
    uv = (pc / pc[:, 2:3]) @ dc.camera.K.T
    w, h = dc.camera.resolution_wh
    rect = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], np.float32)
    hull = cv2.convexHull(uv[:, :2].astype(np.float32))
    _area, inter = cv2.intersectConvexConvex(hull, rect)
    return np.asarray(inter, float).reshape(-1, 2)


def write_survey(
    folder: Path,
    cams: list[DrawnCamera],
    rng: np.random.Generator,
    *,
    per_plane: int = 7,
    columns: str = "site",
) -> DrawnSurvey:
    """Render and write a survey folder like ``R/survey`` (calibration in ``folder/calibration``).

    ``columns``: ``site`` (point_id,kind,plane,x_m,y_m,z_m,lat_deg,lon_deg) or ``wgs84``
    (point_id,kind,plane,lat_deg,lon_deg,alt_m).
    """
    import pymap3d

    pts, kinds, planes = place_points(cams, rng, per_plane)
    anchor = {"lat_deg": 48.137, "lon_deg": 11.575, "alt_m": 520.0}
    rad = LinearRadiometry(gain_c_per_count=0.01, offset_c=-100.0)
    with Recording.create(
        folder,
        {c.name: c.camera for c in cams},
        radiometry=rad,
        kinds={c.name: c.kind for c in cams if c.kind != "thermal"},
        metadata={"site_anchor": anchor},
    ) as rec:
        for c in cams:
            img = render(c, pts, kinds, rng)
            if c.kind == "thermal":
                counts = np.clip(np.rint((img + 100.0) / 0.01), 0, 65535).astype(np.uint16)
                rec.append(ThermalFrame(counts, rad, c.name, 0, 0.0))
            else:
                rec.append_image(c.name, 0, 0.0, img)
    for c in cams:
        save(c.camera, folder / "calibration" / f"{c.name}.yaml", camera_id=c.name)
    with (folder / "points.csv").open("w", encoding="utf-8") as f:
        if columns == "site":
            f.write("point_id,kind,plane,x_m,y_m,z_m,lat_deg,lon_deg\n")
        else:
            f.write("point_id,kind,plane,lat_deg,lon_deg,alt_m\n")
        for pid, p in pts.items():
            lat, lon, alt = pymap3d.enu2geodetic(
                p[0], p[1], p[2], anchor["lat_deg"], anchor["lon_deg"], anchor["alt_m"]
            )
            if columns == "site":
                f.write(
                    f"{pid},{kinds[pid]},{planes[pid]},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},"
                    f"{float(lat):.9f},{float(lon):.9f}\n"
                )
            else:
                f.write(
                    f"{pid},{kinds[pid]},{planes[pid]},{float(lat):.10f},{float(lon):.10f},"
                    f"{float(alt):.4f}\n"
                )
    doc = {
        "cameras": {
            c.name: {n: np.round(outline_uv(c, n), 2).tolist() for n in PLANES} for c in cams
        }
    }
    (folder / "planes.yaml").write_text(yaml.safe_dump(doc), encoding="utf-8")
    return DrawnSurvey(folder, {c.name: c for c in cams}, pts, kinds, planes)


def default_cameras(scale: float = 0.5) -> list[DrawnCamera]:
    """Thermal 640×480 (× scale), hdr 1280×800 (× scale), colour 1536×1024 (× scale)."""

    def wh(w: int, h: int) -> tuple[int, int]:
        return int(w * scale), int(h * scale)

    return [
        mast("thermal", "thermal", wh(640, 480), 50.0, 0.0),
        mast("hdr", "hdr", wh(1280, 800), 60.0, 0.2),
        mast("color", "color", wh(1536, 1024), 60.0, -0.2),
    ]
