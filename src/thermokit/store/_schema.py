"""The central store's tables (SQLAlchemy Core), schema version 2; ``docs/central.md``."""

from __future__ import annotations

from sqlalchemy import (
    BigInteger,
    Boolean,
    Column,
    Float,
    Index,
    Integer,
    MetaData,
    String,
    Table,
    Text,
    UniqueConstraint,
)

metadata = MetaData()

#: One row: the schema version the database is at (migrations: ``_migrations.py``).
schema_version = Table(
    "schema_version",
    metadata,
    Column("version", Integer, nullable=False),
    Column("migrated_unix_ns", BigInteger, nullable=False),
)

#: Node registry and health: one row per node id that ever sent a stored message.
nodes = Table(
    "nodes",
    metadata,
    Column("node_id", String(64), primary_key=True),
    Column("first_seen_unix_ns", BigInteger, nullable=False),
    Column("last_seen_unix_ns", BigInteger, nullable=False),
    Column("boot_epoch", BigInteger, nullable=False),
    Column("messages", BigInteger, nullable=False, default=0),
    Column("health_unix_ns", BigInteger),
    Column("uptime_s", Float),
    Column("cpu_percent", Float),
    Column("queue_depth", Integer),
    Column("dropped_frames", BigInteger),
    Column("outbox_messages", BigInteger),
    Column("outbox_bytes", BigInteger),
    Column("disk_free_bytes", BigInteger),
    Column("clock_offset_s", Float),
    Column("cameras_json", Text),
)

#: Every stored reliable-stream message: the de-duplication key and the latency record.
messages = Table(
    "messages",
    metadata,
    Column("node_id", String(64), primary_key=True),
    Column("boot_epoch", BigInteger, primary_key=True),
    Column("seq", BigInteger, primary_key=True),
    Column("kind", String(16), nullable=False),
    Column("sensor_time_s", Float, nullable=False),
    Column("wall_time_unix_ns", BigInteger, nullable=False),
    Column("received_unix_ns", BigInteger, nullable=False),
    Column("stored_unix_ns", BigInteger, nullable=False),
    Column("nbytes", Integer, nullable=False),
)

#: Per node and boot epoch: the cumulative ack (every seq up to it stored or declared lost).
streams = Table(
    "streams",
    metadata,
    Column("node_id", String(64), primary_key=True),
    Column("boot_epoch", BigInteger, primary_key=True),
    Column("acked_seq", BigInteger, nullable=False),
)

#: One row per rule event (and one per DataLost report, kind ``data_lost``).
events = Table(
    "events",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("node_id", String(64), nullable=False),
    Column("boot_epoch", BigInteger, nullable=False),
    Column("seq", BigInteger, nullable=False),
    Column("event_index", Integer, nullable=False),
    Column("kind", String(16), nullable=False),
    Column("time_s", Float, nullable=False),
    Column("wall_time_unix_ns", BigInteger, nullable=False),
    Column("received_unix_ns", BigInteger, nullable=False),
    Column("track_id", BigInteger, nullable=False),
    Column("rule", String(128), nullable=False),
    Column("frame", String(128), nullable=False),
    Column("object_class", String(16), nullable=False),
    Column("x_m", Float),
    Column("y_m", Float),
    Column("z_m", Float),
    Column("lat_deg", Float),
    Column("lon_deg", Float),
    Column("alt_m", Float),
    Column("attributes_json", Text, nullable=False),
    Column("has_thumbnail", Boolean, nullable=False),
    UniqueConstraint("node_id", "boot_epoch", "seq", "event_index", name="events_identity"),
    Index("events_time", "wall_time_unix_ns"),
    Index("events_node_time", "node_id", "wall_time_unix_ns"),
    Index("events_kind_time", "kind", "wall_time_unix_ns"),
)

#: One row per object of interest of a stored OOI batch.
oois = Table(
    "oois",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("node_id", String(64), nullable=False),
    Column("boot_epoch", BigInteger, nullable=False),
    Column("seq", BigInteger, nullable=False),
    Column("ooi_index", Integer, nullable=False),
    Column("frame_index", BigInteger, nullable=False),
    Column("time_s", Float, nullable=False),
    Column("wall_time_unix_ns", BigInteger, nullable=False),
    Column("frame", String(128), nullable=False),
    Column("ooi_id", BigInteger, nullable=False),
    Column("object_class", String(16), nullable=False),
    Column("track_id", BigInteger, nullable=False),
    Column("confidence", Float, nullable=False),
    Column("x_m", Float, nullable=False),
    Column("y_m", Float, nullable=False),
    Column("z_m", Float, nullable=False),
    Column("lat_deg", Float),
    Column("lon_deg", Float),
    Column("alt_m", Float),
    Column("vx_m_per_s", Float),
    Column("vy_m_per_s", Float),
    Column("area_m2", Float),
    Column("temperature_mean_c", Float),
    Column("temperature_min_c", Float),
    Column("temperature_max_c", Float),
    Column("boxes", Integer, nullable=False),
    UniqueConstraint("node_id", "boot_epoch", "seq", "ooi_index", name="oois_identity"),
    Index("oois_node_time", "node_id", "wall_time_unix_ns"),
    Index("oois_time", "wall_time_unix_ns"),
)

#: Latest-only: the newest position of each live track of each node.
live_positions = Table(
    "live_positions",
    metadata,
    Column("node_id", String(64), primary_key=True),
    Column("track_id", BigInteger, primary_key=True),
    Column("boot_epoch", BigInteger, nullable=False),
    Column("live_seq", BigInteger, nullable=False),
    Column("time_s", Float, nullable=False),
    Column("received_unix_ns", BigInteger, nullable=False),
    Column("frame", String(128), nullable=False),
    Column("object_class", String(16), nullable=False),
    Column("x_m", Float, nullable=False),
    Column("y_m", Float, nullable=False),
    Column("z_m", Float, nullable=False),
    Column("lat_deg", Float),
    Column("lon_deg", Float),
    Column("vx_m_per_s", Float),
    Column("vy_m_per_s", Float),
)

#: One row per DataLost report: which seqs a node dropped and why.
data_lost = Table(
    "data_lost",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("node_id", String(64), nullable=False),
    Column("report_boot_epoch", BigInteger, nullable=False),
    Column("report_seq", BigInteger, nullable=False),
    Column("boot_epoch", BigInteger, nullable=False),
    Column("reason", String(16), nullable=False),
    Column("ooi_batches", BigInteger, nullable=False),
    Column("oois", BigInteger, nullable=False),
    Column("events", BigInteger, nullable=False),
    Column("other_messages", BigInteger, nullable=False),
    Column("bytes", BigInteger, nullable=False),
    Column("first_sensor_time_s", Float, nullable=False),
    Column("last_sensor_time_s", Float, nullable=False),
    Column("seq_ranges_json", Text, nullable=False),
    UniqueConstraint("node_id", "report_boot_epoch", "report_seq", name="data_lost_identity"),
)

#: Version 2: the operator's acknowledgement of an event (at most one per event: the first).
acknowledgements = Table(
    "acknowledgements",
    metadata,
    Column("event_id", BigInteger, primary_key=True),
    Column("operator", String(128), nullable=False),
    Column("acknowledged_unix_ns", BigInteger, nullable=False),
    Column("note", Text, nullable=False),
)
