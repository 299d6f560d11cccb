"""The central unit: receives what the sensor nodes send, stores it, serves it.

- :class:`CentralService` / :class:`CentralConfig` — ``thermokit central serve``: the
  CurveZMQ link (``thermokit.transport.CentralLink``) → the store (``thermokit.store``) in
  batched transactions, Acks only after the commit; the HTTP API (FastAPI + uvicorn,
  :func:`make_app`) with operator login (:class:`Sessions`, :func:`add_user`) and the
  operator dashboard (static pages in ``static/``, live updates over Server-Sent Events
  pushed after each commit, a GeoJSON site plan: ``--site``).
- :func:`export_store` — ``thermokit central export``: Parquet / CSV / GeoJSON.
- :func:`run_loadtest` — ``thermokit central loadtest``: simulated nodes against a real
  central process that is killed and restarted.
- :class:`Gateway` / :class:`IngestWorker` — ``thermokit central gateway`` / ``worker``: past
  one machine, node link → NATS JetStream → N stateless ingest workers → the store
  (``docs/central-scaleout.md``).

Needs the ``central`` extra. See ``docs/central.md``.
"""

from thermokit.apps.central._auth import Sessions, add_user, hash_password, read_users
from thermokit.apps.central._bus import (
    BusError,
    Gateway,
    GatewayConfig,
    IngestWorker,
    WorkerConfig,
)
from thermokit.apps.central._export import FORMATS, export_store
from thermokit.apps.central._http import make_app
from thermokit.apps.central._loadtest import LoadtestError, run_loadtest
from thermokit.apps.central._service import CentralConfig, CentralService, prepare_keys

__all__ = [
    "FORMATS",
    "BusError",
    "CentralConfig",
    "CentralService",
    "Gateway",
    "GatewayConfig",
    "IngestWorker",
    "LoadtestError",
    "Sessions",
    "WorkerConfig",
    "add_user",
    "export_store",
    "hash_password",
    "make_app",
    "prepare_keys",
    "read_users",
    "run_loadtest",
]
