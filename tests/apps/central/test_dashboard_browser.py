"""The operator dashboard in a real browser: Playwright driving Debian's chromium.

One central (a real ``CentralService``: CurveZMQ link, SQLite store, uvicorn) and one
browser per module; real nodes (``NodeLink`` with their own keys) send what the page must
show. ``playwright install`` cannot download browsers here: the tests launch the system's
``chromium`` (the Makefile installs Debian's package) and skip only when it is absent.
"""

from __future__ import annotations

import io
import json
import shutil
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")
pytest.importorskip("playwright.sync_api")
from PIL import Image
from playwright.sync_api import sync_playwright

from thermokit.apps.central import CentralConfig, CentralService
from thermokit.store import Store
from thermokit.transport import (
    Incoming,
    NodeLink,
    Outbox,
    decode_envelope,
    encode_envelope,
    load_keypair,
    new_keypair,
    pb,
)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None:
    pytest.skip(
        "Debian's chromium is not installed: 'make test' installs it when run as root, "
        "or run 'sudo apt-get install chromium'",
        allow_module_level=True,
    )

#: The colour of an unacknowledged event in the list and on the map (common.css --unack).
UNACK_RGB = (255, 102, 0)


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _site_plan(path: Path) -> Path:
    def square(x0: float, y0: float, x1: float, y1: float) -> list:
        return [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]

    plan = {
        "type": "FeatureCollection",
        "thermokit": {"crs": "local", "frame": "site", "name": "test yard"},
        "features": [
            {"type": "Feature", "properties": {"kind": "outline"},
             "geometry": {"type": "Polygon", "coordinates": square(0, 0, 40, 30)}},
            {"type": "Feature", "properties": {"kind": "zone", "name": "gate"},
             "geometry": {"type": "Polygon", "coordinates": square(5, 5, 15, 15)}},
            {"type": "Feature",
             "properties": {"kind": "node", "node_id": "node-a", "heading_deg": 45,
                            "fov_deg": 60, "range_m": 25},
             "geometry": {"type": "Point", "coordinates": [1, 1]}},
        ],
    }  # fmt: skip
    path.write_text(json.dumps(plan))
    return path


#: Events stored before the central starts: a day old, node "node-s", kind count (so that
#: they match none of the filters the tests set), more than a page of the list.
SEEDED = 150


def _seed(url: str) -> None:
    day_ago = time.time_ns() - 86_400 * 10**9
    batch = []
    for seq in range(1, SEEDED + 1):
        b = pb.EventBatch()
        e = b.events.add(kind=pb.EVENT_KIND_COUNT, time_s=float(seq), track_id=-1,
                         rule="hall", frame="site")  # fmt: skip
        e.attributes["count"].int_value = seq
        wall = day_ago + seq * 10**9
        data = encode_envelope(b, node_id="node-s", boot_epoch=1, seq=seq,
                               sensor_time_s=float(seq), wall_time_unix_ns=wall)  # fmt: skip
        batch.append(Incoming("node-s", decode_envelope(data), len(data), wall))
    with Store(url, durable=False) as store:
        store.ingest(batch)


@pytest.fixture(scope="module")
def central(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dashboard")
    keys = tmp / "keys"
    (keys / "nodes").mkdir(parents=True)
    node_keys = {}
    for name in ("node-a", "node-b"):
        node_keys[name] = new_keypair(name, tmp / "nodes")
        shutil.copy(tmp / "nodes" / f"{name}.key", keys / "nodes" / f"{name}.key")
    http = f"127.0.0.1:{_port()}"
    _seed(f"sqlite:///{tmp / 'c.sqlite'}")
    svc = CentralService(
        CentralConfig(
            db=f"sqlite:///{tmp / 'c.sqlite'}",
            bind="tcp://127.0.0.1:0",
            http=http,
            keys=keys,
            site=_site_plan(tmp / "site.geojson"),
        )
    )
    ready = threading.Event()
    thread = threading.Thread(
        target=svc.run, kwargs={"handle_signals": False, "ready": lambda _s: ready.set()},
        daemon=True,
    )  # fmt: skip
    thread.start()
    assert ready.wait(30)
    assert svc.link is not None
    server = load_keypair(keys / "central.key_secret")
    links = {}
    for name, kp in node_keys.items():
        ob = Outbox(tmp / f"{name}.outbox", name, durable=False)
        links[name] = NodeLink(svc.link.endpoint, ob, kp, server.public).start()
    password = (keys / "operator.password").read_text().strip()
    yield {"tmp": tmp, "svc": svc, "base": f"http://{http}", "password": password, "links": links}
    for link in links.values():
        link.close()
        link.outbox.close()
    svc.stop_event.set()
    thread.join(10)


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


def _login(browser, central):
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = ctx.new_page()
    page.goto(central["base"] + "/")
    assert page.url.endswith("/login")
    page.fill("#username", "operator")
    page.fill("#password", central["password"])
    page.click("#login-button")
    page.wait_for_selector("body[data-loaded-ms]")
    page.wait_for_selector("#live-status.status-on")
    return ctx, page


@pytest.fixture(scope="module")
def page(browser, central):
    """One logged-in dashboard for the module (each test leaves its filters cleared)."""
    ctx, pg = _login(browser, central)
    yield pg
    ctx.close()


def _send_event(link: NodeLink, kind, track: int, rule: str, cls, xy=None) -> int:
    b = pb.EventBatch()
    e = b.events.add(kind=kind, time_s=1.0, track_id=track, rule=rule, frame="site",
                     object_class=cls)  # fmt: skip
    if xy is not None:
        e.position.x_m, e.position.y_m = xy
    return link.send(b, 1.0)


def _unack_pixels(png: bytes) -> int:
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return int((np.abs(rgb - np.array(UNACK_RGB)).sum(axis=2) < 40).sum())


def test_nothing_answers_without_a_login(browser, central):
    ctx = browser.new_context()
    page = ctx.new_page()
    page.goto(central["base"] + "/")
    assert page.url.endswith("/login")
    for path in ("/api/events", "/api/dashboard/events", "/api/stream", "/static/dashboard.js"):
        assert ctx.request.get(central["base"] + path).status in (401, 403), path
    page.fill("#username", "operator")
    page.fill("#password", "not the password")
    page.click("#login-button")
    page.wait_for_selector("#login-error:not([hidden])")
    assert page.inner_text("#login-error") == "wrong user name or password"
    assert page.url.endswith("/login")
    ctx.close()


def test_an_event_a_node_sends_appears_within_a_second(page, central):
    the_map = page.locator("#map")
    before = _unack_pixels(the_map.screenshot())
    sent = time.time()
    _send_event(central["links"]["node-a"], pb.EVENT_KIND_ENTER, 777, "gate",
                pb.OBJECT_CLASS_PERSON, (10.0, 10.0))  # fmt: skip
    # The target (issue #20): visible <= 1 s after sending; measured by the page itself.
    row = page.wait_for_selector('#events-body tr[data-track="777"]', timeout=1000)
    assert row is not None
    shown_ms = float(row.get_attribute("data-shown-ms") or "nan")
    assert shown_ms / 1000 - sent < 1.0
    cells = [c.inner_text() for c in row.query_selector_all("td")]
    assert cells[2:7] == ["node-a", "enter", "gate", "person", "777"]
    # The screenshots show it: the unacknowledged colour in its row and a new marker on the
    # map (the seeded events are a day old: not marked).
    page.screenshot(path=str(central["tmp"] / "live-event.png"))
    assert _unack_pixels(row.screenshot()) > 50
    assert _unack_pixels(the_map.screenshot()) > before + 50
    marker = page.locator("#layer-events circle.event-marker").last
    assert _unack_pixels(marker.screenshot()) > 50
    # The marker sits at (10, 10) of the 40 × 30 m plan: left of the centre, below it.
    box, map_box = marker.bounding_box(), the_map.bounding_box()
    assert box is not None and map_box is not None
    cx = (box["x"] + box["width"] / 2 - map_box["x"]) / map_box["width"]
    cy = (box["y"] + box["height"] / 2 - map_box["y"]) / map_box["height"]
    assert 0.2 < cx < 0.45 and 0.5 < cy < 0.8


def test_acknowledgement_persists_across_a_reload(page, central):
    row = page.wait_for_selector('#events-body tr[data-track="777"]')
    t0 = time.time_ns()
    row.query_selector("button.ack-button").click()
    page.wait_for_selector('#events-body tr.acked[data-track="777"]')
    t1 = time.time_ns()
    page.reload()
    page.wait_for_selector("body[data-loaded-ms]")
    row = page.wait_for_selector('#events-body tr[data-track="777"]')
    assert "acked" in (row.get_attribute("class") or "")
    assert "operator" in row.query_selector("td.ack").inner_text()
    assert row.query_selector("button.ack-button") is None
    event_id = int(row.get_attribute("data-id") or 0)
    acks = {a["event_id"]: a for a in central["svc"].store.acknowledgements()}
    assert acks[event_id]["operator"] == "operator"
    assert t0 <= acks[event_id]["acknowledged_unix_ns"] <= t1


def test_filters_show_only_matching_events(page, central):
    links = central["links"]
    sent = [
        ("node-b", pb.EVENT_KIND_CROSS, "cross", 901, "line1", pb.OBJECT_CLASS_CAR, "car"),
        ("node-a", pb.EVENT_KIND_LEAVE, "leave", 902, "gate", pb.OBJECT_CLASS_PERSON, "person"),
        ("node-b", pb.EVENT_KIND_ENTER, "enter", 903, "gate", pb.OBJECT_CLASS_CAR, "car"),
    ]
    for node, kind, _, track, rule, cls, _ in sent:
        _send_event(links[node], kind, track, rule, cls)
    for node in ("node-a", "node-b"):
        assert links[node].wait_drained(15)
    for track in (901, 902, 903):
        page.wait_for_selector(f'#events-body tr[data-track="{track}"]')

    def shown() -> set[int]:
        return {int(t) for t in page.eval_on_selector_all(
            "#events-body tr", "rows => rows.map(r => r.dataset.track)")}  # fmt: skip

    def expect(want: set[int]) -> None:
        page.wait_for_function(
            "want => { const got = [...document.querySelectorAll('#events-body tr')]"
            ".map(r => Number(r.dataset.track)).sort(); return JSON.stringify(got) === "
            "JSON.stringify(want); }",
            arg=sorted(want),
        )
        assert shown() == want

    page.select_option("#f-kind", "cross")
    expect({t for _, _, k, t, *_ in sent if k == "cross"})
    page.select_option("#f-kind", "")
    page.select_option("#f-node", "node-b")
    expect({t for n, _, _, t, *_ in sent if n == "node-b"})
    page.select_option("#f-class", "car")
    page.select_option("#f-zone", "gate")
    expect({t for n, _, _, t, r, _, c in sent if n == "node-b" and c == "car" and r == "gate"})
    page.click("#f-clear")
    page.select_option("#f-ack", "true")
    expect({777})  # acknowledged in the test before
    page.click("#f-clear")


def test_the_list_pages_back_through_older_events(page, central):
    page.reload()
    page.wait_for_selector("body[data-loaded-ms]")
    total = central["svc"].store.count_events()
    assert page.inner_text("#events-total") == f"{total} matching"

    def ids() -> list[int]:
        return [int(i) for i in page.eval_on_selector_all(
            "#events-body tr", "rows => rows.map(r => r.dataset.id)")]  # fmt: skip

    assert len(ids()) == 100  # one page
    page.click("#events-more")
    page.wait_for_function("n => document.querySelectorAll('#events-body tr').length === n",
                           arg=total)  # fmt: skip
    assert page.locator("#events-more").is_hidden()
    stored = [e["id"] for e in central["svc"].store.event_page(limit=1000)]
    assert ids() == stored  # every event once, newest first
    seeded = page.eval_on_selector_all('#events-body tr[data-node="node-s"]', "rows => rows.length")
    assert seeded == SEEDED


def test_node_health_live_objects_and_playback(page, central):
    link = central["links"]["node-a"]
    h = pb.Health(period_s=1.0, uptime_s=5.0, cpu_percent=42.0, queue_depth=4,
                  clock_offset_s=0.25)  # fmt: skip
    h.cameras.add(camera_id="cam0", frames=100, dropped_frames=3, queue_depth=1, running=True)
    link.send(h, 2.0)
    for k, x in enumerate((20.0, 22.0, 24.0)):
        lp = pb.LivePositions(time_s=3.0 + k, frame="site")
        p = lp.positions.add(track_id=55, object_class=pb.OBJECT_CLASS_PERSON)
        p.position.x_m, p.position.y_m = x, 20.0
        link.send_live(lp, 3.0 + k)
        page.wait_for_function(
            "x => [...document.querySelectorAll('#layer-objects circle.object')]"
            ".some(c => c.dataset.track === '55')", arg=x,
        )  # fmt: skip
        time.sleep(0.15)  # the central pushes live positions at most every 0.1 s
    row = page.wait_for_selector('#nodes-body tr[data-node="node-a"] >> text=42 %')
    assert row is not None
    cells = page.eval_on_selector_all(
        '#nodes-body tr[data-node="node-a"] td', "tds => tds.map(t => t.innerText)"
    )
    assert cells[2:6] == ["0.250 s", "4", "3", "42 %"]
    assert page.locator("#layer-tracks polyline.track").count() >= 1
    assert page.locator('#layer-fov path.fov[data-node="node-a"]').count() == 1
    # History: OOIs stored over a few seconds, scrubbed back.
    now = time.time_ns()
    for k in range(3):
        b = pb.OoiBatch(time_s=10.0 + k, frame_index=k, frame="site")
        o = b.oois.add(id=k, object_class=pb.OBJECT_CLASS_PERSON, track_id=66, confidence=0.9)
        o.position.x_m, o.position.y_m = 30.0, 5.0 + 5 * k
        link.send(b, 10.0 + k, wall_time_unix_ns=now + k * 1_000_000_000)
    assert link.wait_drained(15)
    page.fill("#pb-since", time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(now / 1e9 - 5)))
    page.fill("#pb-until", time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(now / 1e9 + 3)))
    page.click("#pb-load")
    page.wait_for_selector("#pb-info >> text=3 objects")
    page.locator("#pb-time").fill("1000")
    assert page.inner_text("#map-mode") == "history"
    page.wait_for_selector('#layer-objects circle.object[data-track="66"]')
    assert page.locator('#layer-objects circle.object[data-track="55"]').count() == 0
    page.click("#pb-live")
    page.wait_for_selector('#layer-objects circle.object[data-track="55"]')


def test_logging_out_ends_the_session(page, central):
    token_cookie = [c for c in page.context.cookies() if c["name"] == "thermokit_session"]
    assert token_cookie
    page.click("#logout")
    page.wait_for_url("**/login")
    assert page.context.request.get(central["base"] + "/api/events").status == 401
    # The old cookie is dead on the server too, not only deleted in this browser.
    ctx = page.context.browser.new_context()
    ctx.add_cookies(token_cookie)
    assert ctx.request.get(central["base"] + "/api/events").status == 401
    ctx.close()
