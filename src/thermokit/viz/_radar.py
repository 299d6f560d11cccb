"""Top-down radar view of the vehicle's surroundings (OpenCV drawing, RGB out).

Pixel mapping (the only maths here): the vehicle origin is the image centre, x (forward) points
up and y (left) points left, at ``px_per_m = (size_px / 2 − margin_px) / range_m``::

    col = size_px / 2 − y_m · px_per_m        row = size_px / 2 − x_m · px_per_m

(pixel centres, OpenCV ``uv``; ``margin_px = max(36, size_px // 16)`` by default). Azimuths are
``atan2(y, x)`` in the vehicle frame (0 ahead, +π/2 left), as ``heading_rad`` of
:mod:`thermokit.localize`.
"""

from __future__ import annotations

import functools
from collections.abc import Collection, Mapping, Sequence
from typing import Protocol

import cv2
import numpy as np

from thermokit._check import check_array, check_points, check_positive
from thermokit._errors import InvalidInputError
from thermokit.vehicle import DEFAULT_VEHICLE
from thermokit.viz._style import ALERT_RGB, TEXT_RGB, put_text, text_size, track_rgb

_BG_RGB = (14, 18, 26)
_DISC_RGB = (22, 28, 40)
_RING_RGB = (58, 70, 90)
_OUTER_RGB = (105, 120, 145)
_LABEL_RGB = (150, 162, 182)
_CAR_FILL_RGB = (62, 68, 82)
_CAR_EDGE_RGB = (225, 230, 240)
_ZONE_RGB = (255, 190, 0)  # amber outline of a free zone
_BLIND_RGB = (95, 95, 100)
_HATCH_RGB = (150, 150, 155)
_TRAIL_STEPS = 6  # brightness steps of a fading trail


class ZoneLike(Protocol):
    """Anything with a ``name`` and a ``polygon_xy_m`` (K, 2) in metres (e.g. a ``Zone``).

    Read-only members, so a frozen dataclass such as ``Zone`` matches.
    """

    @property
    def name(self) -> str: ...

    @property
    def polygon_xy_m(self) -> np.ndarray: ...


def radar_scale_px_per_m(size_px: int, range_m: float, margin_px: int | None = None) -> float:
    """Pixels per metre of :func:`render_radar` for these settings."""
    margin = max(36, size_px // 16) if margin_px is None else margin_px
    return (size_px / 2 - margin) / range_m


def render_radar(
    tracks_xy_m: object,
    ids: object,
    zones: Sequence[ZoneLike] = (),
    occupied: Collection[str] = (),
    blind_sectors: Sequence[tuple[float, float]] = (),
    trails: Mapping[int, np.ndarray] | None = None,
    *,
    distances_m: object | None = None,
    velocities_mps: object | None = None,
    arrow_s: float = 1.0,
    size_px: int = 640,
    range_m: float = 20.0,
    ring_step_m: float = 5.0,
    margin_px: int | None = None,
    car_length_m: float = DEFAULT_VEHICLE.length_m,
    car_width_m: float = DEFAULT_VEHICLE.width_m,
    sector_origin_xy_m: tuple[float, float] = (0.0, 0.0),
    title: str | None = None,
) -> np.ndarray:
    """Draw tracks, zones and blind sectors around the car, seen from above.

    Parameters
    ----------
    tracks_xy_m : (N, 2) float64, metres, vehicle frame (x forward, y left)
        Track ground positions; N may be 0. Tracks beyond ``range_m`` are drawn as hollow
        circles on the rim, in their direction.
    ids : (N,) int
        Tracker ids (label ``#id`` and colour; −1 = untracked).
    zones : sequence of Zone
        Outlined in amber; those named in ``occupied`` are filled red.
    occupied : collection of str
        Names of occupied zones (e.g. ``ZoneMonitor.occupied``).
    blind_sectors : sequence of (start_rad, end_rad)
        Azimuth intervals, radians, ``atan2(y, x)``, swept counter-clockwise (towards +y)
        from start to end (end < start wraps through π), seen from ``sector_origin_xy_m``:
        greyed and hatched, e.g. the field of view of a camera that is down.
    trails : dict[int, (K, 2) float64 metres], optional
        Past positions per track id, oldest first, drawn as fading lines.
    distances_m : (N,) float, optional
        Distance labels, metres (e.g. ``data["distance_m"]`` of the Localizer); default the
        distance from the vehicle origin, ``hypot(x, y)``.
    velocities_mps : (N, 2) float, m/s, vehicle frame, optional
        Track velocities (e.g. ``data["track_velocity_mps"]``), drawn as arrows from each
        dot to where the track will be in ``arrow_s`` seconds; NaN rows get no arrow.
    arrow_s : float
        Look-ahead of the velocity arrows, seconds.
    size_px : int
        Width = height of the square image, pixels (≥ 128).
    range_m : float
        Distance from the vehicle origin to the outer ring, metres.
    ring_step_m : float
        Spacing of the labelled range rings, metres.
    margin_px : int, optional
        Border outside the outer ring (heading labels), pixels; default ``max(36, size_px // 16)``.
    car_length_m, car_width_m : float
        Vehicle outline, drawn to scale and centred on the origin.
    sector_origin_xy_m : (float, float)
        Apex of the blind sectors (the rig's position), metres, vehicle frame.
    title : str, optional
        Text in the top-left corner.

    Returns
    -------
    (size_px, size_px, 3) uint8 RGB
    """
    pts = check_points(tracks_xy_m, "tracks_xy_m", 2)
    n = len(pts)
    track_ids = _check_ids(ids, n)
    dist = (
        np.hypot(pts[:, 0], pts[:, 1])
        if distances_m is None
        else check_array(distances_m, "distances_m", (n,))
    )
    size_px = int(size_px)
    if size_px < 128:
        raise InvalidInputError(f"size_px must be >= 128, got {size_px}")
    range_m = check_positive(range_m, "range_m")
    ring_step_m = check_positive(ring_step_m, "ring_step_m")
    margin_px = max(36, size_px // 16) if margin_px is None else int(margin_px)
    if not 0 <= margin_px < size_px // 4:
        raise InvalidInputError(f"margin_px must be in [0, {size_px // 4}), got {margin_px}")
    sectors = _check_sectors(blind_sectors)
    occupied = set(occupied)
    vel = (
        None
        if velocities_mps is None
        else check_array(velocities_mps, "velocities_mps", (n, 2), finite=False)
    )
    arrow_s = check_positive(arrow_s, "arrow_s")

    scale = radar_scale_px_per_m(size_px, range_m, int(margin_px))
    centre = size_px / 2
    static, blind = _static_layer(
        size_px, range_m, ring_step_m, int(margin_px), float(car_length_m), float(car_width_m)
    )
    out = static.copy()

    apex = _px(np.asarray([sector_origin_xy_m], dtype=np.float64), centre, scale)[0]
    radius_px = round(range_m * scale)
    car_half_diag_px = 0.5 * float(np.hypot(car_length_m, car_width_m)) * scale
    for start, end in sectors:
        _draw_blind_sector(out, blind, apex, radius_px, car_half_diag_px, start, end)

    for zone in zones:
        _draw_zone(out, zone, zone.name in occupied, centre, scale)

    rim = range_m * scale
    for tid, trail in (trails or {}).items():
        trail_m = check_points(trail, f"trails[{tid}]", 2)
        _draw_trail(out, _px(trail_m, centre, scale), track_rgb(int(tid)), centre, rim)

    font = max(0.36, 0.42 * size_px / 640 + 0.08)
    for k in range(n):
        uv = _px(pts[k : k + 1], centre, scale)[0]
        rgb = track_rgb(int(track_ids[k]))
        offset = uv - centre
        r = float(np.hypot(*offset))
        if r > rim:
            uv = centre + offset * (rim / r)
        c = (round(uv[0]), round(uv[1]))
        dot = max(4, size_px // 110)
        if vel is not None and r <= rim and np.all(np.isfinite(vel[k])):
            tip = _px(pts[k : k + 1] + arrow_s * vel[k : k + 1], centre, scale)[0]
            if np.hypot(*(tip - uv)) >= dot + 2:  # standing still: no arrow
                head = (round(tip[0]), round(tip[1]))
                tip_len = min(1.0, 8.0 / float(np.hypot(*(tip - uv))))
                cv2.arrowedLine(out, c, head, (0, 0, 0), 4, cv2.LINE_AA, tipLength=tip_len)
                cv2.arrowedLine(out, c, head, rgb, 2, cv2.LINE_AA, tipLength=tip_len)
        if r > rim:
            cv2.circle(out, c, dot, rgb, 2, cv2.LINE_AA)
        else:
            cv2.circle(out, c, dot + 1, (0, 0, 0), -1, cv2.LINE_AA)
            cv2.circle(out, c, dot, rgb, -1, cv2.LINE_AA)
        label = (f"#{track_ids[k]} " if track_ids[k] >= 0 else "") + f"{dist[k]:.1f} m"
        w, h, _ = text_size(label, font)
        x = c[0] + dot + 4 if c[0] + dot + 4 + w < size_px else c[0] - dot - 4 - w
        put_text(out, label, (x, c[1] + h // 2), font, rgb)

    if title:
        put_text(out, title, (8, 8 + text_size(title, font * 1.2)[1]), font * 1.2, TEXT_RGB)
    return out


def _check_ids(ids: object, n: int) -> np.ndarray:
    arr = np.asarray(ids)
    if arr.shape != (n,):
        raise InvalidInputError(f"ids must have shape ({n},) like tracks_xy_m, got {arr.shape}")
    if n and arr.dtype.kind not in "iu":
        raise InvalidInputError(f"ids must be integers (tracker ids), got {arr.dtype}")
    return arr.astype(np.int64)


def _check_sectors(sectors: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    out = []
    for item in sectors:
        pair = np.asarray(item, dtype=np.float64)
        if pair.shape != (2,) or not np.all(np.isfinite(pair)):
            raise InvalidInputError(
                f"blind_sectors must be (start_rad, end_rad) pairs of finite radians, got {item!r}"
            )
        out.append((float(pair[0]), float(pair[1])))
    return out


def _px(xy_m: np.ndarray, centre: float, scale: float) -> np.ndarray:
    """(N, 2) metres, vehicle frame → (N, 2) float64 uv pixels."""
    return np.stack([centre - xy_m[:, 1] * scale, centre - xy_m[:, 0] * scale], axis=1)


def _image_angle_deg(azimuth_rad: float) -> float:
    """Vehicle azimuth → OpenCV drawing angle (degrees from +col towards +row)."""
    return -90.0 - float(np.degrees(azimuth_rad))


@functools.lru_cache(maxsize=8)
def _static_layer(
    size_px: int,
    range_m: float,
    ring_step_m: float,
    margin_px: int,
    car_length_m: float,
    car_width_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Background, rings, heading ticks and the car, and its blind-sector version.

    Drawn once per setting (read-only).
    """
    img = np.empty((size_px, size_px, 3), np.uint8)
    img[:] = _BG_RGB
    scale = radar_scale_px_per_m(size_px, range_m, margin_px)
    c = size_px / 2
    ci = (round(c), round(c))
    rim = round(range_m * scale)
    font = max(0.34, 0.38 * size_px / 640 + 0.08)
    cv2.circle(img, ci, rim, _DISC_RGB, -1, cv2.LINE_AA)
    for end in ((0, rim), (0, -rim), (rim, 0), (-rim, 0)):
        cv2.line(img, ci, (ci[0] + end[0], ci[1] + end[1]), _RING_RGB, 1, cv2.LINE_AA)
    n_rings = int(np.floor(range_m / ring_step_m + 1e-9))
    label_dir = np.array([np.cos(np.radians(-55)), np.sin(np.radians(-55))])
    for k in range(1, n_rings + 1):
        r_m = k * ring_step_m
        r_px = round(r_m * scale)
        cv2.circle(img, ci, r_px, _RING_RGB, 1, cv2.LINE_AA)
        label = f"{r_m:g} m"
        pos = c + label_dir * r_px
        put_text(img, label, (int(pos[0]) + 3, int(pos[1]) - 3), font, _LABEL_RGB)
    cv2.circle(img, ci, rim, _OUTER_RGB, 1, cv2.LINE_AA)
    for deg in range(0, 360, 10):
        a = np.radians(_image_angle_deg(np.radians(deg)))
        d = np.array([np.cos(a), np.sin(a)])
        inner = rim - (9 if deg % 30 == 0 else 4)
        p0, p1 = c + d * inner, c + d * rim
        cv2.line(img, tuple(np.round(p0).astype(int)), tuple(np.round(p1).astype(int)),
                 _OUTER_RGB, 1, cv2.LINE_AA)  # fmt: skip
        if deg % 30 == 0:
            signed = deg if deg <= 180 else deg - 360
            side = "" if signed in (0, 180) else ("L" if signed > 0 else "R")
            label = f"{abs(signed)}°{side}"
            w, h, _ = text_size(label.replace("°", "o"), font)
            pos = c + d * (rim + 5 + abs(d[0]) * w / 2 + abs(d[1]) * h / 2)
            _put_degree_text(img, label, (int(pos[0] - w / 2), int(pos[1] + h / 2)), font)
    blind = _blind_layer(img)
    for layer in (img, blind):  # the car stays on top of a blind sector
        _draw_car(layer, c, scale, car_length_m, car_width_m)
        layer.flags.writeable = False
    return img, blind


def _put_degree_text(img: np.ndarray, label: str, org: tuple[int, int], font: float) -> None:
    """Hershey fonts have no '°': draw the text, then a small ring for the degree sign."""
    head, _, tail = label.partition("°")
    put_text(img, head, org, font, _LABEL_RGB)
    w, h, _ = text_size(head, font)
    ring_r = max(2, round(h / 5))
    centre = (org[0] + w + ring_r + 1, org[1] - h + ring_r)
    cv2.circle(img, centre, ring_r, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.circle(img, centre, ring_r, _LABEL_RGB, 1, cv2.LINE_AA)
    if tail:
        put_text(img, tail, (org[0] + w + 2 * ring_r + 3, org[1]), font, _LABEL_RGB)


def _draw_car(img: np.ndarray, c: float, scale: float, length_m: float, width_m: float) -> None:
    hx, hy = length_m / 2, width_m / 2
    ch = min(0.35, 0.25 * width_m)  # chamfered corners, metres
    body = np.array(
        [
            (hx, hy - ch), (hx - ch, hy), (-hx + ch, hy), (-hx, hy - ch),
            (-hx, -hy + ch), (-hx + ch, -hy), (hx - ch, -hy), (hx, -hy + ch),
        ]
    )  # fmt: skip
    poly = np.round(_px(body, c, scale) * 16).astype(np.int32)
    cv2.fillPoly(img, [poly], _CAR_FILL_RGB, cv2.LINE_AA, shift=4)
    cv2.polylines(img, [poly], True, _CAR_EDGE_RGB, 1, cv2.LINE_AA, shift=4)
    # windscreen and rear window: where the cabin starts and ends
    for x_m, inset in ((0.22 * length_m, 0.15), (-0.3 * length_m, 0.2)):
        seg = np.array([(x_m, hy - inset * width_m), (x_m, -hy + inset * width_m)])
        p = np.round(_px(seg, c, scale) * 16).astype(np.int32)
        cv2.line(img, tuple(p[0]), tuple(p[1]), _CAR_EDGE_RGB, 1, cv2.LINE_AA, shift=4)
    # forward arrow on the bonnet
    tip = np.array([(hx - 0.08 * length_m, 0.0), (hx - 0.2 * length_m, 0.22 * width_m),
                    (hx - 0.2 * length_m, -0.22 * width_m)])  # fmt: skip
    cv2.fillPoly(img, [np.round(_px(tip, c, scale) * 16).astype(np.int32)], _CAR_EDGE_RGB,
                 cv2.LINE_AA, shift=4)  # fmt: skip


def _draw_blind_sector(
    img: np.ndarray,
    blind_layer: np.ndarray,
    apex: np.ndarray,
    radius_px: int,
    inner_px: float,
    start_rad: float,
    end_rad: float,
) -> None:
    sweep = float(np.degrees((end_rad - start_rad) % (2 * np.pi)))
    if sweep == 0.0:
        sweep = 360.0 if end_rad != start_rad else 0.0
    if sweep == 0.0:
        return
    a_end = _image_angle_deg(start_rad)  # counter-clockwise on screen = decreasing angle
    a_start = a_end - sweep
    centre = (round(apex[0]), round(apex[1]))
    mask = np.zeros(img.shape[:2], np.uint8)
    cv2.ellipse(mask, centre, (radius_px, radius_px), 0.0, a_start, a_end, 255, -1, cv2.LINE_8)
    cv2.copyTo(blind_layer, mask, img)  # greyed + hatched background inside the sector
    for a in (a_start, a_end):  # the edges, from outside the car to the rim
        d = np.array([np.cos(np.radians(a)), np.sin(np.radians(a))])
        p0 = tuple(np.round(apex + d * inner_px).astype(int))
        p1 = tuple(np.round(apex + d * radius_px).astype(int))
        cv2.line(img, p0, p1, _HATCH_RGB, 1, cv2.LINE_AA)
    mid = np.radians((a_start + a_end) / 2)
    font = 0.4 * radius_px / 290 + 0.1
    label = "NO VIEW"
    w, h, _ = text_size(label, font)
    pos = apex + np.array([np.cos(mid), np.sin(mid)]) * radius_px * 0.62
    put_text(img, label, (int(pos[0] - w / 2), int(pos[1] + h / 2)), font, (220, 220, 225))


def _blind_layer(static: np.ndarray) -> np.ndarray:
    """The static layer greyed and hatched: what a blind sector shows."""
    grey = np.empty_like(static)
    grey[:] = _BLIND_RGB
    out = cv2.addWeighted(static, 0.4, grey, 0.6, 0.0)
    rows = np.arange(static.shape[0])[:, None]
    cols = np.arange(static.shape[1])[None, :]
    out[((rows + cols) % 9) < 2] = _HATCH_RGB
    return out


def _draw_zone(img: np.ndarray, zone: ZoneLike, occupied: bool, c: float, scale: float) -> None:
    poly_m = check_points(zone.polygon_xy_m, f"zone {zone.name!r} polygon_xy_m", 2)
    uv = _px(poly_m, c, scale)
    poly = np.round(uv * 16).astype(np.int32)
    if occupied:
        x0, y0 = np.maximum(np.floor(uv.min(axis=0)).astype(int) - 1, 0)
        x1, y1 = np.minimum(np.ceil(uv.max(axis=0)).astype(int) + 2, img.shape[1::-1])
        if x1 > x0 and y1 > y0:
            roi = img[y0:y1, x0:x1]
            mask = np.zeros(roi.shape[:2], np.uint8)
            shifted = poly - np.array([x0, y0], np.int32) * 16
            cv2.fillPoly(mask, [shifted], 255, cv2.LINE_8, shift=4)
            sel = mask.astype(bool)
            mixed = (roi[sel].astype(np.uint16) * 2 + np.array(ALERT_RGB, np.uint16) * 3) // 5
            roi[sel] = mixed.astype(np.uint8)
    edge = ALERT_RGB if occupied else _ZONE_RGB
    cv2.polylines(img, [poly], True, edge, 2 if occupied else 1, cv2.LINE_AA, shift=4)
    if occupied:
        _zone_alert_label(img, zone.name, uv, c)


def _zone_alert_label(img: np.ndarray, name: str, uv: np.ndarray, c: float) -> None:
    """White-on-red name of an occupied zone, outside the polygon, away from the car."""
    font = 0.36 * img.shape[0] / 640 + 0.06
    label = name.replace("_", " ").upper()
    w, h, base = text_size(label, font)
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    dx, dy = uv.mean(axis=0) - c
    if abs(dx) >= abs(dy):
        x = lo[0] - 6 - w if dx < 0 else hi[0] + 6
        y = uv.mean(axis=0)[1] + h / 2
    else:
        x = uv.mean(axis=0)[0] - w / 2
        y = lo[1] - 6 - base if dy < 0 else hi[1] + 6 + h
    x = int(min(max(x, 2), img.shape[1] - w - 2))
    y = int(min(max(y, h + 2), img.shape[0] - base - 2))
    cv2.rectangle(img, (x - 3, y - h - 3), (x + w + 3, y + base + 1), ALERT_RGB, -1)
    cv2.putText(img, label, (x, y), cv2.FONT_HERSHEY_SIMPLEX, font, (255, 255, 255), 1,
                cv2.LINE_AA)  # fmt: skip


def _draw_trail(
    img: np.ndarray, uv: np.ndarray, rgb: tuple[int, int, int], centre: float, rim: float
) -> None:
    """Oldest part faint, newest in full colour (a few polylines of stepped brightness).

    Points beyond the outer ring are left out.
    """
    k = len(uv)
    if k < 2:
        return
    inside = np.hypot(uv[:, 0] - centre, uv[:, 1] - centre) <= rim
    pts = np.round(uv * 16).astype(np.int32)
    bg = np.array(_DISC_RGB, np.float64)
    colour = np.array(rgb, np.float64)
    steps = min(_TRAIL_STEPS, k - 1)
    edges = np.linspace(0, k - 1, steps + 1).round().astype(int)
    for i in range(steps):
        alpha = 0.15 + 0.85 * (i + 1) / steps
        seg_rgb = tuple(int(v) for v in np.round(bg + (colour - bg) * alpha))
        lo, hi = edges[i], edges[i + 1] + 1
        chunk, ok = pts[lo:hi], inside[lo:hi]
        runs = [chunk] if ok.all() else _runs(chunk, ok)
        if runs:
            cv2.polylines(img, runs, False, seg_rgb, 2, cv2.LINE_AA, shift=4)


def _runs(points: np.ndarray, keep: np.ndarray) -> list[np.ndarray]:
    """Maximal runs of consecutive kept points with at least two points."""
    idx = np.flatnonzero(keep)
    if len(idx) < 2:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1) + 1
    return [points[r] for r in np.split(idx, breaks) if len(r) >= 2]
