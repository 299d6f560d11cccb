"""The dashboard's HTTP side without a browser: login limit, CSRF, pages, event pages, site plan."""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

with warnings.catch_warnings():  # starlette's TestClient would like httpx2; httpx works
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from thermokit.apps.central import Sessions, hash_password, make_app
from thermokit.apps.central._dashboard import (
    PUBLIC_ASSETS,
    LoginLimiter,
    SitePlanError,
    load_site_plan,
)
from thermokit.store import Store
from thermokit.transport import Incoming, decode_envelope, encode_envelope, pb

PASSWORD = "correct horse"


def _event(node: str, seq: int, rule: str) -> Incoming:
    b = pb.EventBatch()
    b.events.add(kind=pb.EVENT_KIND_ENTER, time_s=1.0, track_id=seq, rule=rule, frame="site",
                 object_class=pb.OBJECT_CLASS_PERSON)  # fmt: skip
    data = encode_envelope(b, node_id=node, boot_epoch=1, seq=seq, sensor_time_s=1.0)
    return Incoming(node, decode_envelope(data), len(data), time.time_ns())


@pytest.fixture(scope="module")
def app_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("dash") / "c.sqlite"
    store = Store(f"sqlite:///{path}", durable=False)
    store.ingest([_event("a", s, "gate" if s % 2 else "yard") for s in range(1, 8)])
    sessions = Sessions({"alice": hash_password(PASSWORD)})
    app = make_app(store, sessions, limiter=LoginLimiter(max_failures=3, window_s=60))
    yield app, store
    store.close()


def _login(client: TestClient, user: str = "alice", password: str = PASSWORD):
    return client.post("/api/login", json={"username": user, "password": password})


def test_pages_and_assets_need_a_session(app_store):
    app, _ = app_store
    client = TestClient(app)
    r = client.get("/", follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/login"
    assert client.get("/login").status_code == 200
    for name in PUBLIC_ASSETS:
        assert client.get(f"/static/{name}").status_code == 200, name
    for path in ("/static/dashboard.js", "/static/dashboard.css", "/api/stream", "/api/site",
                 "/api/dashboard/events", "/api/oois", "/api/session"):  # fmt: skip
        assert client.get(path).status_code == 401, path
    assert client.get("/static/..%2F_http.py").status_code == 404
    assert "script-src 'self'" in client.get("/login").headers["content-security-policy"]
    assert _login(client).status_code == 200
    r = client.get("/")
    assert r.status_code == 200 and "dashboard.js" in r.text
    assert client.get("/static/dashboard.js").status_code == 200


def test_acknowledging_with_the_cookie_needs_the_csrf_token(app_store):
    app, store = app_store
    client = TestClient(app)
    assert _login(client).status_code == 200
    page = client.get("/api/dashboard/events?limit=2").json()
    ev = page["events"][0]
    assert client.post(f"/api/events/{ev['id']}/ack", json={}).status_code == 403
    r = client.post(f"/api/events/{ev['id']}/ack", headers={"X-CSRF-Token": "forged"})
    assert r.status_code == 403 and "X-CSRF-Token" in r.json()["detail"]
    csrf = client.get("/api/session").json()["csrf_token"]
    r = client.post(f"/api/events/{ev['id']}/ack", json={}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 200 and r.json()["operator"] == "alice"
    assert store.event_page(acknowledged=True)[0]["acknowledged_by"] == "alice"
    r = client.post("/api/events/999999/ack", json={}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 404 and "no event with id 999999" in r.json()["detail"]
    # A bearer token is not sent by a browser on its own: no CSRF token needed.
    token = _login(TestClient(app)).json()["token"]
    bearer = TestClient(app)
    r = bearer.post(f"/api/events/{page['events'][1]['id']}/ack",
                    headers={"Authorization": f"Bearer {token}"})  # fmt: skip
    assert r.status_code == 200


def test_event_pages_are_paged_and_filtered(app_store):
    app, _ = app_store
    client = TestClient(app)
    _login(client)
    first = client.get("/api/dashboard/events?limit=3").json()
    assert first["total"] == 7 and len(first["events"]) == 3
    rest = client.get(f"/api/dashboard/events?limit=10&before_id={first['next_before_id']}")
    seqs = [e["seq"] for e in first["events"] + rest.json()["events"]]
    assert seqs == [7, 6, 5, 4, 3, 2, 1] and rest.json()["next_before_id"] is None
    yard = client.get("/api/dashboard/events?rule=yard").json()
    assert [e["seq"] for e in yard["events"]] == [6, 4, 2] and yard["total"] == 3
    assert client.get("/api/dashboard/events?limit=1001").status_code == 422
    assert client.get("/api/dashboard/facets").json()["rule"] == ["gate", "yard"]


def test_wrong_passwords_are_rate_limited(app_store):
    app, _ = app_store
    client = TestClient(app)
    for _ in range(3):
        r = _login(client, "mallory", "guess")
        assert r.status_code == 401 and r.json()["detail"] == "wrong user name or password"
    r = _login(client, "mallory", "guess")
    assert r.status_code == 429 and "too many wrong passwords" in r.json()["detail"]
    assert 1 <= int(r.headers["retry-after"]) <= 61
    # The address is blocked too, even with the right password, until the window passes.
    assert _login(client).status_code == 429


def test_login_limiter_window():
    lim = LoginLimiter(max_failures=2, window_s=0.2)
    lim.failed("k")
    assert lim.retry_after("k") == 0
    lim.failed("k")
    assert 0 < lim.retry_after("k") <= 0.2
    time.sleep(0.25)
    assert lim.retry_after("k") == 0
    with pytest.raises(ValueError, match="max_failures"):
        LoginLimiter(max_failures=0)


def _plan(tmp_path: Path, raw) -> Path:
    p = tmp_path / "site.geojson"
    p.write_text(raw if isinstance(raw, str) else json.dumps(raw))
    return p


def _square(lon: float, lat: float, d: float) -> list:
    return [[[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d], [lon, lat]]]


def test_site_plan_in_wgs84_becomes_local_metres(tmp_path):
    plan = {
        "type": "FeatureCollection",
        "thermokit": {"frame": "site", "origin": [11.5, 48.1], "name": "yard"},
        "features": [
            {"type": "Feature", "properties": {"kind": "outline"},
             "geometry": {"type": "Polygon", "coordinates": _square(11.5, 48.1, 0.001)}},
            {"type": "Feature", "properties": {"kind": "zone", "name": "gate"},
             "geometry": {"type": "Polygon", "coordinates": _square(11.5, 48.1, 0.0002)}},
            {"type": "Feature",
             "properties": {"kind": "node", "node_id": "n1", "heading_deg": 45, "fov_deg": 60,
                            "range_m": 30},
             "geometry": {"type": "Point", "coordinates": [11.5005, 48.1]}},
        ],
    }  # fmt: skip
    site = load_site_plan(_plan(tmp_path, plan))
    assert site["name"] == "yard" and site["origin"] == {"lon": 11.5, "lat": 48.1}
    # 0.001° of latitude is 111.2 km / 1000; of longitude, that times cos(48.1°).
    x0, y0, x1, y1 = site["bounds"]
    assert (x0, y0) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert y1 == pytest.approx(111.19, abs=0.05)
    assert x1 == pytest.approx(111.19 * 0.66783, abs=0.05)
    node = site["nodes"][0]
    assert node["node_id"] == "n1" and node["x_m"] == pytest.approx(x1 / 2, rel=1e-6)
    assert site["zones"][0]["name"] == "gate"


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ("{not json", "not JSON"),
        ({"type": "Feature"}, "FeatureCollection"),
        ({"type": "FeatureCollection", "features": []}, "no features"),
        ({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"kind": "zone", "name": "z"},
             "geometry": {"type": "Polygon", "coordinates": _square(0, 0, 1)}}]},
         "no feature of kind 'outline'"),
        ({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"kind": "tree"},
             "geometry": {"type": "Point", "coordinates": [0, 0]}}]}, "'outline', 'zone' or"),
        ({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"kind": "outline"},
             "geometry": {"type": "Polygon", "coordinates": _square(500, 0, 10)}}]},
         "crs"),
        ({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"kind": "outline"},
             "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 0]]]}}]},
         "at least 4 positions"),
        ({"type": "FeatureCollection", "thermokit": {"crs": "local"}, "features": [
            {"type": "Feature", "properties": {"kind": "outline"},
             "geometry": {"type": "Polygon", "coordinates": _square(0, 0, 40)}},
            {"type": "Feature", "properties": {"kind": "node", "node_id": "n", "fov_deg": 400},
             "geometry": {"type": "Point", "coordinates": [1, 1]}}]}, "fov_deg"),
    ],
)  # fmt: skip
def test_bad_site_plans_say_what_is_wrong(tmp_path, raw, match):
    with pytest.raises(SitePlanError, match=match):
        load_site_plan(_plan(tmp_path, raw))


def test_a_missing_site_plan_is_refused_by_the_command(tmp_path):
    from thermokit.apps.central import CentralConfig, CentralService

    svc = CentralService(
        CentralConfig(
            db=f"sqlite:///{tmp_path / 'c.sqlite'}",
            bind="tcp://127.0.0.1:0",
            keys=tmp_path / "keys",
            site=tmp_path / "nope.geojson",
        )
    )
    with pytest.raises(SitePlanError, match="cannot read the site plan"):
        svc.start()
    svc.close()


def test_live_hub_tells_a_slow_stream_to_resync_and_then_carries_on():
    import asyncio

    from thermokit.apps.central._dashboard_live import QUEUE_SIZE, LiveHub

    hub = LiveHub()

    async def main() -> list[str]:
        sub = hub.subscribe()
        assert hub.active and hub.subscribers == 1

        def publish() -> None:  # the ingest thread; nobody reads meanwhile
            for i in range(QUEUE_SIZE + 10):
                hub.publish("event", {"i": i})
            hub.close()

        await asyncio.to_thread(publish)
        got = []
        while (msg := await asyncio.wait_for(sub.queue.get(), 5)) is not None:
            got.append(msg)
        hub.unsubscribe(sub)
        return got

    got = asyncio.run(main())
    kinds = [m.split("\n", 1)[0] for m in got]
    # The first QUEUE_SIZE waited; the next one found the queue full: one resync replaced
    # them, followed by that message and the 9 after it, then the end of the stream.
    assert kinds == ["event: resync"] + ["event: event"] * 10
    assert got[1] == f'event: event\ndata: {{"i":{QUEUE_SIZE}}}\n\n'
    assert got[-1] == f'event: event\ndata: {{"i":{QUEUE_SIZE + 9}}}\n\n'
    assert not hub.active
