"""Export of the store to Parquet, CSV and GeoJSON."""

from __future__ import annotations

import json
import time

import pytest

pa = pytest.importorskip("pyarrow")

from thermokit import InvalidInputError  # noqa: E402
from thermokit.apps.central import export_store  # noqa: E402
from thermokit.store import Store  # noqa: E402
from thermokit.transport import Incoming, decode_envelope, encode_envelope, pb  # noqa: E402


@pytest.fixture
def db(tmp_path):
    url = f"sqlite:///{tmp_path / 'c.sqlite'}"
    batch = []
    for s in range(1, 6):
        b = pb.EventBatch()
        e = b.events.add(kind=pb.EVENT_KIND_DWELL, time_s=float(s), track_id=s, rule="z",
                         frame="site")  # fmt: skip
        e.position.x_m = float(s)
        if s % 2:
            e.wgs84.lat_deg, e.wgs84.lon_deg = 48.0 + s / 100, 11.0
        e.attributes["dwell_s"].double_value = 2.5
        data = encode_envelope(b, node_id="a", boot_epoch=1, seq=s, sensor_time_s=float(s))
        batch.append(Incoming("a", decode_envelope(data), len(data), time.time_ns()))
    with Store(url) as store:
        store.ingest(batch)
    return url


def test_parquet_and_csv(db, tmp_path):
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    files = export_store(db, tmp_path / "pq", "parquet")
    events = pq.read_table(files["events"])
    assert events.num_rows == 5
    assert events.column("track_id").to_pylist() == [1, 2, 3, 4, 5]
    assert json.loads(events.column("attributes")[0].as_py()) == {"dwell_s": 2.5}
    assert pq.read_table(files["nodes"]).num_rows == 1
    assert pq.read_table(files["oois"]).num_rows == 0
    files = export_store(db, tmp_path / "csv", "csv")
    assert pcsv.read_csv(files["events"]).num_rows == 5


def test_geojson(db, tmp_path):
    files = export_store(db, tmp_path / "gj", "geojson")
    doc = json.loads(files["events"].read_text())
    assert doc["type"] == "FeatureCollection" and len(doc["features"]) == 5
    points = [f for f in doc["features"] if f["geometry"] is not None]
    assert [p["geometry"]["coordinates"][1] for p in points] == pytest.approx([48.01, 48.03, 48.05])
    assert all(f["properties"]["x_m"] is not None for f in doc["features"])
    assert "nodes" not in files


def test_bad_format(db, tmp_path):
    with pytest.raises(InvalidInputError, match="--format must be one of"):
        export_store(db, tmp_path, "xlsx")
