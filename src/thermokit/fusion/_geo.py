"""The site anchor: site metres (local east-north-up at a geodetic point) ↔ WGS84."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError


def _pymap3d() -> Any:
    try:
        import pymap3d
    except ImportError as exc:  # pragma: no cover - pymap3d is in the node extra
        raise ThermokitError(
            "WGS84 conversions need pymap3d: pip install 'thermokit[node]' (or pymap3d)"
        ) from exc
    return pymap3d


@dataclass(frozen=True)
class SiteAnchor:
    """The geodetic origin of a site frame (x east, y north, z up, metres; WGS84 ellipsoid).

    Conversions go through ``pymap3d`` (ENU ↔ geodetic on the WGS84 ellipsoid).

    Examples
    --------
    >>> a = SiteAnchor(48.0, 11.0, 500.0)
    >>> lat, lon, alt = a.to_wgs84([[0.0, 111.2, 0.0]])
    >>> round(float(lat[0]) - 48.0, 4), round(float(lon[0]), 6)
    (0.001, 11.0)
    >>> np.round(a.from_wgs84(lat, lon, alt), 3).tolist()
    [[0.0, 111.2, 0.0]]
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "alt_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InvalidInputError(f"site anchor {name} must be a finite number, got {v!r}")
        if abs(self.lat_deg) > 90 or abs(self.lon_deg) > 180:
            raise InvalidInputError(
                f"site anchor ({self.lat_deg}, {self.lon_deg}) is not a latitude/longitude"
            )

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], where: str = "site anchor") -> SiteAnchor:
        """From ``{lat_deg, lon_deg, alt_m}`` (alt_m optional, 0)."""
        try:
            return cls(float(doc["lat_deg"]), float(doc["lon_deg"]), float(doc.get("alt_m", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"{where} needs lat_deg, lon_deg (and alt_m) numbers, got {dict(doc)!r}"
            ) from exc

    def to_wgs84(self, xyz_m: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Site metres (N, 3) → latitude, longitude (degrees), altitude (m), each (N,)."""
        pymap3d = _pymap3d()
        p = np.asarray(xyz_m, np.float64).reshape(-1, 3)
        lat, lon, alt = pymap3d.enu2geodetic(
            p[:, 0], p[:, 1], p[:, 2], self.lat_deg, self.lon_deg, self.alt_m
        )
        return np.asarray(lat, float), np.asarray(lon, float), np.asarray(alt, float)

    def from_wgs84(self, lat_deg: object, lon_deg: object, alt_m: object = 0.0) -> np.ndarray:
        """WGS84 → site metres (N, 3)."""
        pymap3d = _pymap3d()
        lat = np.atleast_1d(np.asarray(lat_deg, float))
        lon = np.atleast_1d(np.asarray(lon_deg, float))
        alt = np.broadcast_to(np.asarray(alt_m, float), lat.shape)
        e, n, u = pymap3d.geodetic2enu(lat, lon, alt, self.lat_deg, self.lon_deg, self.alt_m)
        return np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=1).reshape(-1, 3)
