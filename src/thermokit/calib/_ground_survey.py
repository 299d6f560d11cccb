"""The installer's survey: surveyed points (``points.csv``) and plane outlines (``planes.yaml``).

``points.csv`` has a header and one row per surveyed target::

    point_id,kind,plane,x_m,y_m,z_m,lat_deg,lon_deg

``kind`` is ``bucket`` (hot water, seen by thermal cameras) or ``mark`` (painted, seen by
visible cameras); ``plane`` names the ground plane the point lies on. Site metres (x east,
y north, z up at the site anchor) are used when present; a file with ``lat_deg`` / ``lon_deg``
only (and optionally ``alt_m``) is converted to site metres at the site anchor with
``pymap3d`` (local east-north-up). ``kind`` and ``plane`` may be absent: every point is then a
candidate target of every camera and plane, and the matching decides.

``planes.yaml`` holds each camera's plane outlines in its undistorted image::

    cameras:
      thermal: {lot: [[u, v], ...], ramp: [...]}
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from thermokit._errors import InvalidInputError, ThermokitIOError

KINDS = ("bucket", "mark")


@dataclass(frozen=True)
class SitePoints:
    """Surveyed points in site metres (parallel arrays).

    Attributes
    ----------
    point_id : (N,) str
    kind : (N,) str, ``bucket``, ``mark`` or ``""`` (not given)
    plane : (N,) str, the plane's name or ``""`` (not given)
    xyz_m : (N, 3) float64, site frame (x east, y north, z up), metres
    """

    point_id: np.ndarray
    kind: np.ndarray
    plane: np.ndarray
    xyz_m: np.ndarray

    def __len__(self) -> int:
        return len(self.point_id)

    def __getitem__(self, mask: np.ndarray) -> SitePoints:
        return SitePoints(self.point_id[mask], self.kind[mask], self.plane[mask], self.xyz_m[mask])


def site_from_wgs84(
    lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: np.ndarray, anchor: Mapping[str, float]
) -> np.ndarray:
    """WGS84 → site metres (local east-north-up at ``anchor``: ``lat_deg``, ``lon_deg``, ``alt_m``).

    Returns
    -------
    xyz_m : (N, 3) float64, east, north, up, metres
    """
    try:
        import pymap3d
    except ImportError:  # pragma: no cover - pymap3d is a dependency of the node extra
        raise ThermokitIOError(
            "converting lat/lon needs pymap3d: pip install 'thermokit[node]' (or pymap3d), or "
            "give x_m,y_m,z_m site metres in points.csv"
        ) from None
    try:
        lat0, lon0 = float(anchor["lat_deg"]), float(anchor["lon_deg"])
        alt0 = float(anchor.get("alt_m", 0.0))
    except (KeyError, TypeError, ValueError):
        raise InvalidInputError(
            f"the site anchor needs lat_deg, lon_deg (and alt_m), got {dict(anchor)!r}"
        ) from None
    e, n, u = pymap3d.geodetic2enu(
        np.asarray(lat_deg, float), np.asarray(lon_deg, float), np.asarray(alt_m, float),
        lat0, lon0, alt0,
    )  # fmt: skip
    return np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=-1).reshape(-1, 3)


def wgs84_from_site(xyz_m: np.ndarray, anchor: Mapping[str, float]) -> np.ndarray:
    """Site metres (local ENU at ``anchor``) → (N, 3) ``lat_deg, lon_deg, alt_m``."""
    import pymap3d

    xyz = np.asarray(xyz_m, float).reshape(-1, 3)
    lat, lon, alt = pymap3d.enu2geodetic(
        xyz[:, 0], xyz[:, 1], xyz[:, 2],
        float(anchor["lat_deg"]), float(anchor["lon_deg"]), float(anchor.get("alt_m", 0.0)),
    )  # fmt: skip
    return np.stack([np.asarray(lat), np.asarray(lon), np.asarray(alt)], axis=-1).reshape(-1, 3)


def _column(rows: list[dict[str, str]], name: str, path: Path) -> np.ndarray:
    out = []
    for n, row in enumerate(rows, start=2):
        text = (row.get(name) or "").strip()
        try:
            v = float(text)
        except ValueError:
            raise ThermokitIOError(
                f"{path} line {n}: {name} is {text!r}, not a number: fix or remove the row"
            ) from None
        if not math.isfinite(v):
            raise ThermokitIOError(f"{path} line {n}: {name} is not finite ({text!r})")
        out.append(v)
    return np.array(out, np.float64)


def read_points(path: str | Path, anchor: Mapping[str, float] | None = None) -> SitePoints:
    """Read ``points.csv`` (see the module docstring) into site metres.

    Parameters
    ----------
    path : the CSV file
    anchor : the site anchor (``lat_deg``, ``lon_deg``, ``alt_m``), needed only when the file
        has lat/lon but no ``x_m``/``y_m``

    Raises
    ------
    ThermokitIOError
        Missing file, no usable coordinate columns, a non-number, duplicate ids, unknown kind.
    InvalidInputError
        Lat/lon only and no anchor.
    """
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            header = [h.strip() for h in (reader.fieldnames or [])]
            rows = [{(k or "").strip(): v for k, v in r.items()} for r in reader]
    except FileNotFoundError:
        raise ThermokitIOError(
            f"{path} is missing: give the surveyed points (point_id,kind,plane,x_m,y_m,z_m or "
            "lat_deg,lon_deg) with --points"
        ) from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ThermokitIOError(f"cannot read {path}: {exc}") from exc
    if not rows:
        raise ThermokitIOError(f"{path} has no points (a header and one row per target)")
    n = len(rows)
    ids = np.array(
        [(r.get("point_id") or f"p{k}").strip() for k, r in enumerate(rows)], dtype=object
    )
    if len(set(ids.tolist())) != n:
        dup = sorted({i for i in ids.tolist() if ids.tolist().count(i) > 1})
        raise ThermokitIOError(f"{path}: point_id repeated ({', '.join(dup)}): ids must be unique")
    kind = np.array([(r.get("kind") or "").strip().lower() for r in rows], dtype=object)
    bad = sorted({k for k in kind.tolist() if k and k not in KINDS})
    if bad:
        raise ThermokitIOError(f"{path}: unknown kind {', '.join(bad)} (use bucket or mark)")
    plane = np.array([(r.get("plane") or "").strip() for r in rows], dtype=object)
    if {"x_m", "y_m"} <= set(header):
        x, y = _column(rows, "x_m", path), _column(rows, "y_m", path)
        z = _column(rows, "z_m", path) if "z_m" in header else np.zeros(n)
        xyz = np.c_[x, y, z]
    elif {"lat_deg", "lon_deg"} <= set(header):
        if anchor is None:
            raise InvalidInputError(
                f"{path} gives lat/lon only: the site anchor is needed to convert them (the "
                "survey recording's metadata.site_anchor, or add x_m,y_m,z_m columns)"
            )
        lat, lon = _column(rows, "lat_deg", path), _column(rows, "lon_deg", path)
        alt0 = float(anchor.get("alt_m", 0.0))
        alt = _column(rows, "alt_m", path) if "alt_m" in header else np.full(n, alt0)
        xyz = site_from_wgs84(lat, lon, alt, anchor)
    else:
        raise ThermokitIOError(
            f"{path} has columns {','.join(header)}: it needs x_m,y_m[,z_m] (site metres) or "
            "lat_deg,lon_deg[,alt_m]"
        )
    return SitePoints(ids, kind, plane, xyz)


def _polygon(value: Any, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ThermokitIOError(f"{where} is not a list of [u, v] pixel pairs") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3 or not np.all(np.isfinite(arr)):
        raise ThermokitIOError(
            f"{where} must be ≥ 3 finite [u, v] pixel pairs (the plane's outline in the "
            f"undistorted image), got shape {arr.shape}"
        )
    return arr


def read_planes(path: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """Read ``planes.yaml``: camera id → plane name → (M, 2) float64 undistorted ``uv`` polygon.

    Raises
    ------
    ThermokitIOError
        Missing or malformed file.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ThermokitIOError(
            f"{path} is missing: give the plane outlines per camera (planes.yaml: cameras: "
            "{CAMERA: {PLANE: [[u, v], ...]}}) with --planes"
        ) from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ThermokitIOError(f"cannot read {path}: {exc}") from exc
    cams = doc.get("cameras") if isinstance(doc, dict) else None
    if not isinstance(cams, dict) or not cams:
        raise ThermokitIOError(f"{path} needs a 'cameras' mapping: camera → plane → polygon")
    out: dict[str, dict[str, np.ndarray]] = {}
    for cid, planes in cams.items():
        if not isinstance(planes, dict) or not planes:
            raise ThermokitIOError(f"{path}: camera {cid!r} needs a mapping plane → polygon")
        out[str(cid)] = {
            str(name): _polygon(poly, f"{path}: cameras.{cid}.{name}")
            for name, poly in planes.items()
        }
    return out
