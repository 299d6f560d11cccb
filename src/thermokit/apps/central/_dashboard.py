"""The operator dashboard's server side: site plan, login rate limit, CSRF tokens, assets.

The pages themselves are static files in ``static/`` (plain JS and CSS, no CDN); the
routes are in ``_http.py``. See ``docs/central.md``, "Dashboard".
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import threading
import time
from collections import deque
from importlib import resources
from pathlib import Path
from typing import Any

from thermokit._errors import InvalidInputError

#: Mean Earth radius of the local projection, metres (WGS84 authalic radius).
EARTH_RADIUS_M = 6_371_007.2

#: Static files anyone may fetch (the login page's); every other asset needs a session.
PUBLIC_ASSETS = frozenset({"login.html", "login.js", "common.css"})

_MEDIA = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".txt": "text/plain",
}


class SitePlanError(InvalidInputError):
    """A site plan (``--site``) that cannot be read or does not describe a site."""


def load_assets() -> dict[str, tuple[bytes, str]]:
    """The dashboard's static files: name → (content, media type), read once at start."""
    out = {}
    folder = resources.files("thermokit.apps.central") / "static"
    for entry in folder.iterdir():
        suffix = Path(entry.name).suffix
        if entry.is_file() and suffix in _MEDIA:
            out[entry.name] = (entry.read_bytes(), _MEDIA[suffix])
    return out


def csrf_token(secret: bytes, session_token: str) -> str:
    """The CSRF token of a session: an HMAC of its token (nothing to store per session)."""
    return hmac.new(secret, session_token.encode(), hashlib.sha256).hexdigest()[:40]


def csrf_ok(secret: bytes, session_token: str, given: str | None) -> bool:
    """True when ``given`` is the session's CSRF token (constant-time compare)."""
    return bool(given) and hmac.compare_digest(csrf_token(secret, session_token), given or "")


class LoginLimiter:
    """Wrong passwords per user name and per client address, in a sliding window.

    After ``max_failures`` wrong logins within ``window_s`` for one name or one address,
    further attempts for it — right or wrong — are refused until the oldest failure leaves
    the window.

    Parameters
    ----------
    max_failures : int
        Wrong logins allowed per window, >= 1.
    window_s : float
        The window, seconds, > 0.
    """

    def __init__(self, max_failures: int = 5, window_s: float = 60.0) -> None:
        if max_failures < 1 or not window_s > 0:
            raise InvalidInputError("a login limit needs max_failures >= 1 and window_s > 0")
        self.max_failures = max_failures
        self.window_s = window_s
        self._failures: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def _recent(self, key: str, now: float) -> deque[float]:
        q = self._failures.setdefault(key, deque())
        while q and q[0] <= now - self.window_s:
            q.popleft()
        return q

    def retry_after(self, *keys: str) -> float:
        """Seconds until a login for these keys is allowed again; 0 = allowed now."""
        now = time.monotonic()
        wait = 0.0
        with self._lock:
            for key in keys:
                q = self._recent(key, now)
                if len(q) >= self.max_failures:
                    wait = max(wait, q[0] + self.window_s - now)
        return wait

    def failed(self, *keys: str) -> None:
        """Count one wrong login for each key."""
        now = time.monotonic()
        with self._lock:
            for key in keys:
                self._recent(key, now).append(now)
            if len(self._failures) > 10_000:  # forget idle keys (bounded memory)
                for key in [k for k, q in self._failures.items() if not q]:
                    del self._failures[key]


def _lonlat_to_local(lon: float, lat: float, origin: tuple[float, float]) -> tuple[float, float]:
    """Local east / north metres of a WGS84 point (equirectangular about ``origin``)."""
    lon0, lat0 = origin
    x = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    y = math.radians(lat - lat0) * EARTH_RADIUS_M
    return x, y


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SitePlanError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _position(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) < 2:
        raise SitePlanError(f"{where}: a position is [x, y] or [lon, lat], got {value!r}")
    return _number(value[0], where), _number(value[1], where)


def _rings(geometry: dict[str, Any], where: str) -> list[list[tuple[float, float]]]:
    kind = geometry.get("type")
    coords = geometry.get("coordinates")
    polygons: Any
    if kind == "Polygon":
        polygons = [coords]
    elif kind == "MultiPolygon":
        polygons = coords
    else:
        raise SitePlanError(
            f"{where}: an outline or zone is a Polygon or MultiPolygon, got {kind!r}"
        )
    if not isinstance(polygons, list) or not polygons:
        raise SitePlanError(f"{where}: a {kind} without coordinates")
    rings = []
    for polygon in polygons:
        if not isinstance(polygon, list) or not polygon:
            raise SitePlanError(f"{where}: a polygon is a list of rings")
        for ring in polygon:
            if not isinstance(ring, list) or len(ring) < 4:
                raise SitePlanError(
                    f"{where}: a polygon ring has at least 4 positions (closed), got "
                    f"{len(ring) if isinstance(ring, list) else ring!r}"
                )
            rings.append([_position(p, where) for p in ring])
    return rings


def load_site_plan(path: str | Path) -> dict[str, Any]:
    """Read a site plan (GeoJSON) into the dashboard's local metric form.

    The plan is a GeoJSON ``FeatureCollection`` (RFC 7946, WGS84 lon / lat). Features by
    their ``kind`` property: ``outline`` (Polygon / MultiPolygon, the site's boundary),
    ``zone`` (Polygon, ``name`` = the rule name the nodes' events carry), ``node`` (Point,
    ``node_id``, optional ``heading_deg`` — compass bearing of the view's centre, 0 =
    north, 90 = east —, ``fov_deg`` and ``range_m``: the field of view). A foreign member
    ``"thermokit": {"frame": "site", "origin": [lon, lat]}`` names the site frame the
    nodes' positions are in and its origin (x east, y north, metres); without it the origin
    is the first outline position. With ``"thermokit": {"crs": "local"}`` the coordinates
    are already metres in the site frame (a plan with no geodetic anchor).

    Parameters
    ----------
    path : path
        The GeoJSON file.

    Returns
    -------
    dict
        ``name``, ``frame``, ``origin`` ({``lon``, ``lat``} or None), ``outline`` (rings of
        [x, y] metres), ``zones`` ([{``name``, ``rings``}]), ``nodes`` ([{``node_id``,
        ``x_m``, ``y_m``, ``heading_deg``, ``fov_deg``, ``range_m``}]), ``bounds``
        ([min x, min y, max x, max y]).

    Raises
    ------
    SitePlanError
        The file is missing, not JSON, or not a site plan (the message says what is wrong).
    """
    path = Path(path)
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SitePlanError(f"cannot read the site plan {path}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise SitePlanError(f"the site plan {path} is not JSON: {exc}") from exc
    where = str(path)
    if not isinstance(raw, dict) or raw.get("type") != "FeatureCollection":
        raise SitePlanError(f"{where}: a site plan is a GeoJSON FeatureCollection")
    features = raw.get("features")
    if not isinstance(features, list) or not features:
        raise SitePlanError(f"{where}: the FeatureCollection has no features")
    meta = raw.get("thermokit") or {}
    if not isinstance(meta, dict):
        raise SitePlanError(f"{where}: 'thermokit' is an object: {{'frame': ..., 'origin': ...}}")
    local = meta.get("crs") == "local"
    if meta.get("crs") not in (None, "local", "wgs84"):
        raise SitePlanError(f"{where}: thermokit.crs is 'wgs84' (default) or 'local'")
    frame = meta.get("frame", "site")
    if not isinstance(frame, str) or not 1 <= len(frame) <= 128:
        raise SitePlanError(f"{where}: thermokit.frame is a frame name of 1-128 characters")
    outline: list[list[tuple[float, float]]] = []
    zones: list[dict[str, Any]] = []
    nodes: list[dict[str, Any]] = []
    raw_nodes: list[tuple[dict[str, Any], tuple[float, float], str]] = []
    for i, feat in enumerate(features):
        fw = f"{where}: feature {i}"
        if not isinstance(feat, dict) or not isinstance(feat.get("geometry"), dict):
            raise SitePlanError(f"{fw}: a Feature with a geometry")
        props = feat.get("properties") or {}
        kind = props.get("kind")
        geometry = feat["geometry"]
        if kind == "outline":
            outline.extend(_rings(geometry, fw))
        elif kind == "zone":
            name = props.get("name")
            if not isinstance(name, str) or not name:
                raise SitePlanError(f"{fw}: a zone has a 'name' (the rule name of its events)")
            zones.append({"name": name, "rings": _rings(geometry, fw)})
        elif kind == "node":
            if geometry.get("type") != "Point":
                raise SitePlanError(f"{fw}: a node is a Point, got {geometry.get('type')!r}")
            node_id = props.get("node_id")
            if not isinstance(node_id, str) or not node_id:
                raise SitePlanError(f"{fw}: a node has a 'node_id'")
            raw_nodes.append((props, _position(geometry.get("coordinates"), fw), fw))
        else:
            raise SitePlanError(
                f"{fw}: properties.kind must be 'outline', 'zone' or 'node', got {kind!r}"
            )
    if not outline:
        raise SitePlanError(f"{where}: no feature of kind 'outline' (the site's boundary)")
    origin: tuple[float, float] | None = None
    if not local:
        origin = (
            _position(meta["origin"], f"{where}: thermokit.origin")
            if "origin" in meta
            else outline[0][0]
        )
        if not (-180 <= origin[0] <= 180 and -90 < origin[1] < 90):
            raise SitePlanError(
                f"{where}: the origin {origin} is not a WGS84 lon / lat; for a plan in metres "
                'set "thermokit": {"crs": "local"}'
            )

    def conv(p: tuple[float, float]) -> tuple[float, float]:
        if origin is None:
            return p
        if not (-180 <= p[0] <= 180 and -90 <= p[1] <= 90):
            raise SitePlanError(
                f"{where}: {p} is not a WGS84 lon / lat; for metres set "
                '"thermokit": {"crs": "local"}'
            )
        return _lonlat_to_local(p[0], p[1], origin)

    outline = [[conv(p) for p in ring] for ring in outline]
    for z in zones:
        z["rings"] = [[conv(p) for p in ring] for ring in z["rings"]]
    for props, pos, fw in raw_nodes:
        x, y = conv(pos)
        node = {"node_id": props["node_id"], "x_m": x, "y_m": y}
        for key, default in (("heading_deg", None), ("fov_deg", None), ("range_m", None)):
            v = props.get(key, default)
            node[key] = None if v is None else _number(v, f"{fw}: {key}")
        if node["fov_deg"] is not None and not 0 < node["fov_deg"] <= 360:
            raise SitePlanError(f"{fw}: fov_deg is in (0, 360], got {node['fov_deg']}")
        if node["range_m"] is not None and not node["range_m"] > 0:
            raise SitePlanError(f"{fw}: range_m is > 0, got {node['range_m']}")
        nodes.append(node)
    xs = [p[0] for ring in outline for p in ring]
    ys = [p[1] for ring in outline for p in ring]
    return {
        "name": str(meta.get("name") or path.stem),
        "frame": frame,
        "origin": None if origin is None else {"lon": origin[0], "lat": origin[1]},
        "outline": outline,
        "zones": zones,
        "nodes": nodes,
        "bounds": [min(xs), min(ys), max(xs), max(ys)],
    }
