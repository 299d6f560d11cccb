"""``thermokit central export``: the store's tables to Parquet, CSV or GeoJSON files."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.store import Store

FORMATS = ("parquet", "csv", "geojson")
#: Tables exported (GeoJSON: only those with positions).
EXPORT_TABLES = ("events", "oois", "nodes", "data_lost", "live_positions", "messages")
_GEO_TABLES = ("events", "oois", "live_positions")


def _columns(rows: list[dict[str, Any]]) -> dict[str, list[Any]]:
    cols: dict[str, list[Any]] = {}
    for r in rows:
        for k in r:
            cols.setdefault(k, [])
    for r in rows:
        for k, col in cols.items():
            v = r.get(k)
            col.append(json.dumps(v) if isinstance(v, dict | list) else v)
    return cols


def _feature(row: dict[str, Any]) -> dict[str, Any] | None:
    props = {k: v for k, v in row.items() if k not in ("lat_deg", "lon_deg", "alt_m")}
    if row.get("lat_deg") is not None and row.get("lon_deg") is not None:
        coords = [row["lon_deg"], row["lat_deg"]]
        if row.get("alt_m") is not None:
            coords.append(row["alt_m"])
        geometry: dict[str, Any] | None = {"type": "Point", "coordinates": coords}
    else:
        geometry = None  # no geodetic anchor: site metres only (x_m, y_m in the properties)
    return {"type": "Feature", "geometry": geometry, "properties": props}


def export_store(
    db: str,
    out: str | os.PathLike[str],
    fmt: str = "parquet",
    *,
    since_unix_ns: int | None = None,
    until_unix_ns: int | None = None,
) -> dict[str, Path]:
    """Write the store's tables into ``out`` (one file per table); returns table → file.

    Parameters
    ----------
    db : str
        Store URL.
    out : path
        Output folder (created).
    fmt : {"parquet", "csv", "geojson"}
        Parquet and CSV through pyarrow; GeoJSON (RFC 7946, WGS84 lon/lat) for the tables
        with positions — rows without WGS84 get a null geometry and keep ``x_m``/``y_m``.
    since_unix_ns, until_unix_ns : int, optional
        Wall-time range of events and OOIs.
    """
    if fmt not in FORMATS:
        raise InvalidInputError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ThermokitIOError(f"cannot create the output folder {out}: {exc}") from exc
    written: dict[str, Path] = {}
    with Store(db) as store:
        tables: dict[str, list[dict[str, Any]]] = {
            "events": store.events(
                since_unix_ns=since_unix_ns, until_unix_ns=until_unix_ns, limit=None
            ),
            "oois": store.oois(
                since_unix_ns=since_unix_ns, until_unix_ns=until_unix_ns, limit=None
            ),
            "nodes": store.nodes(),
            "data_lost": store.data_lost(),
            "live_positions": store.live_positions(),
            "messages": store.messages(),
        }
    for name, rows in tables.items():
        if fmt == "geojson":
            if name not in _GEO_TABLES:
                continue
            path = out / f"{name}.geojson"
            features = [_feature(r) for r in rows]
            path.write_text(
                json.dumps({"type": "FeatureCollection", "features": features}), encoding="utf-8"
            )
        else:
            import pyarrow as pa

            table = pa.table(_columns(rows)) if rows else pa.table({})
            path = out / f"{name}.{fmt}"
            if fmt == "parquet":
                import pyarrow.parquet as pq

                pq.write_table(table, path)
            else:
                import pyarrow.csv as pcsv

                pcsv.write_csv(table, path)
        written[name] = path
    return written
