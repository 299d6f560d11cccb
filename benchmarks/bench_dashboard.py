"""Operator dashboard: first load with 10 000 stored events, and live event latency.

Claims (issue #20): the dashboard loads in ≤ 1 s with 10 000 stored events; an event a node
sends is visible ≤ 1 s later. Both measured in a real browser (Playwright driving Debian's
``chromium``) against a real central (``CentralService``: CurveZMQ link, SQLite store,
uvicorn), each side by side with a baseline in the same run:

- **first load**: from ``page.goto("/")`` (logged in) until the dashboard has drawn its
  map, node table and first event page (``body[data-loaded-ms]``; also reported: the
  browser's own time since the navigation began, and the dashboard script's part), vs the naive
  dashboard: fetch the whole table unpaginated (``GET /api/events?limit=100000``, JSON)
  and draw every row with the same row code — that part alone, not counting the page it
  sits in, so the ratio is a lower bound. Plus the two HTTP requests alone. Median of
  ``--runs`` after a warm-up, a new tab each run.
- **live latency**: a node (``NodeLink``, its own keys) sends one event at a time; the
  latency is the page's own clock when the row is in the DOM minus the send time (same
  machine clock), vs a page that polls ``GET /api/events?after_id=…`` every second (the
  "poll the database" design). Both pages are open on the same events.

Run: ``python -m benchmarks.bench_dashboard [--events 10000] [--runs 7] [--live 20]``.
Writes ``benchmarks/results/bench_dashboard.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import socket
import statistics
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

from benchmarks._common import write_result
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

KINDS = [pb.EVENT_KIND_ENTER, pb.EVENT_KIND_LEAVE, pb.EVENT_KIND_CROSS, pb.EVENT_KIND_DWELL]
CLASSES = [pb.OBJECT_CLASS_PERSON, pb.OBJECT_CLASS_CAR]

#: The naive dashboard: every stored event in one unpaginated JSON, every row drawn.
NAIVE_JS = """async () => {
  const t0 = performance.now();
  const rows = await (await fetch('/api/events?limit=100000')).json();
  const body = document.getElementById('events-body');
  body.replaceChildren();
  const frag = document.createDocumentFragment();
  for (const ev of rows) frag.appendChild(eventRow(ev, false));
  body.appendChild(frag);
  document.body.offsetHeight;  // force the layout
  return [performance.now() - t0, rows.length];
}"""

#: The polling baseline: ask for new events every second, note when each track shows up.
POLL_JS = """async (afterId) => {
  window.polled = {};
  let after = afterId;
  setInterval(async () => {
    const rows = await (await fetch('/api/events?limit=1000&after_id=' + after)).json();
    for (const ev of rows) {
      after = Math.max(after, ev.id);
      window.polled[ev.track_id] = performance.timeOrigin + performance.now();
    }
  }, 1000);
}"""


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def seed(url: str, n: int) -> None:
    """Store ``n`` events from 4 nodes over the last hour (one event per message)."""
    now = time.time_ns()
    with Store(url, durable=False) as store:
        batch = []
        for i in range(n):
            node = f"seed-{i % 4}"
            seq = i // 4 + 1
            b = pb.EventBatch()
            e = b.events.add(kind=KINDS[i % 4], time_s=float(seq), track_id=i, frame="site",
                             rule=f"zone-{i % 7}", object_class=CLASSES[i % 2])  # fmt: skip
            e.position.x_m, e.position.y_m = float(i % 40), float(i % 30)
            wall = now - (n - i) * 3_600_000_000_000 // n
            data = encode_envelope(b, node_id=node, boot_epoch=1, seq=seq,
                                   sensor_time_s=float(seq), wall_time_unix_ns=wall)  # fmt: skip
            batch.append(Incoming(node, decode_envelope(data), len(data), wall))
            if len(batch) == 2000:
                store.ingest(batch)
                batch = []
        if batch:
            store.ingest(batch)


def _http_ms(url: str, token: str, runs: int) -> tuple[float, int]:
    def once() -> tuple[float, int]:
        req = urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"})
        t0 = time.perf_counter()
        with urllib.request.urlopen(req, timeout=60) as resp:
            body = resp.read()
        return (time.perf_counter() - t0) * 1000, len(body)

    once()
    times = [once() for _ in range(runs)]
    return statistics.median(t for t, _ in times), times[0][1]


def run(events: int, runs: int, live: int) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("needs Debian's chromium: apt-get install chromium")
    tmp = Path(tempfile.mkdtemp(prefix="bench_dashboard_"))
    db = f"sqlite:///{tmp / 'c.sqlite'}"
    t0 = time.perf_counter()
    seed(db, events)
    print(f"seeded {events} events in {time.perf_counter() - t0:.1f} s")
    keys = tmp / "keys"
    (keys / "nodes").mkdir(parents=True)
    node_kp = new_keypair("node-a", tmp / "node")
    shutil.copy(tmp / "node" / "node-a.key", keys / "nodes" / "node-a.key")
    http = f"127.0.0.1:{_port()}"
    svc = CentralService(CentralConfig(db=db, bind="tcp://127.0.0.1:0", http=http, keys=keys))
    ready = threading.Event()
    thread = threading.Thread(
        target=svc.run, kwargs={"handle_signals": False, "ready": lambda _s: ready.set()},
        daemon=True,
    )  # fmt: skip
    thread.start()
    assert ready.wait(60)
    assert svc.link is not None
    base = f"http://{http}"
    password = (keys / "operator.password").read_text().strip()
    req = urllib.request.Request(
        base + "/api/login", data=json.dumps({"username": "operator", "password": password})
        .encode(), headers={"Content-Type": "application/json"},
    )  # fmt: skip
    with urllib.request.urlopen(req) as resp:
        token = json.loads(resp.read())["token"]
    out: dict[str, Any] = {"events_stored": events}
    page_ms, page_bytes = _http_ms(base + "/api/dashboard/events?limit=100", token, runs)
    full_ms, full_bytes = _http_ms(base + "/api/events?limit=100000", token, runs)
    out["http"] = {
        "page_100_with_total_ms": page_ms, "page_bytes": page_bytes,
        "full_table_ms": full_ms, "full_table_bytes": full_bytes,
        "ratio_full_over_page": full_ms / page_ms,
    }  # fmt: skip
    print(f"HTTP: first page {page_ms:.1f} ms, full table {full_ms:.1f} ms ({full_bytes} B)")

    ob = Outbox(tmp / "ob.sqlite", "node-a", durable=False)
    server = load_keypair(keys / "central.key_secret")
    link = NodeLink(svc.link.endpoint, ob, node_kp, server.public).start()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
        login = ctx.request.post(base + "/api/login", data={"username": "operator",
                                                           "password": password})  # fmt: skip
        assert login.ok
        loads, in_page, navigation, naive = [], [], [], []
        for k in range(runs + 1):
            page = ctx.new_page()  # a new tab each time: nothing left from the run before
            t = time.perf_counter()
            page.goto(base + "/")
            page.wait_for_selector("body[data-loaded-ms]")
            ms = (time.perf_counter() - t) * 1000
            script_ms = float(page.get_attribute("body", "data-loaded-ms") or "nan")
            nav_ms = float(page.get_attribute("body", "data-navigation-ms") or "nan")
            page.wait_for_selector("#live-status.status-on")
            page.close()
            page = ctx.new_page()
            page.goto(base + "/")
            page.wait_for_selector("#live-status.status-on")
            t = time.perf_counter()
            _, n_rows = page.evaluate(NAIVE_JS)
            naive_ms = (time.perf_counter() - t) * 1000
            page.close()
            assert n_rows == events
            if k:  # the first is the warm-up
                loads.append(ms)
                in_page.append(script_ms)
                navigation.append(nav_ms)
                naive.append(naive_ms)
        page = ctx.new_page()
        out["first_load"] = {
            "dashboard_ms": statistics.median(loads),
            "dashboard_runs_ms": loads,
            "dashboard_script_ms": statistics.median(in_page),
            "dashboard_since_navigation_ms": statistics.median(navigation),
            "naive_full_table_ms": statistics.median(naive),
            "naive_runs_ms": naive,
            "ratio_naive_over_dashboard": statistics.median(naive) / statistics.median(loads),
            "target_ms": 1000,
            "meets_target": statistics.median(loads) <= 1000,
        }
        print(f"first load: dashboard {statistics.median(loads):.0f} ms, naive full table "
              f"{statistics.median(naive):.0f} ms")  # fmt: skip

        # Live latency: the dashboard (SSE push) and a polling page, on the same events.
        page.goto(base + "/")
        page.wait_for_selector("#live-status.status-on")
        poll = ctx.new_page()
        poll.goto(base + "/login")
        poll.evaluate(POLL_JS, svc.store.max_event_id() if svc.store else 0)
        pushed, polled = [], []
        for k in range(live):
            track = 1_000_000 + k
            b = pb.EventBatch()
            b.events.add(
                kind=pb.EVENT_KIND_ENTER, time_s=float(k), track_id=track, rule="gate",
                frame="site", object_class=pb.OBJECT_CLASS_PERSON,
            )  # fmt: skip
            sent = time.time()
            link.send(b, float(k))
            row = page.wait_for_selector(f'#events-body tr[data-track="{track}"]', timeout=10_000)
            pushed.append(float(row.get_attribute("data-shown-ms") or "nan") - sent * 1000)
            poll.wait_for_function("t => window.polled[t] !== undefined", arg=track,
                                   timeout=10_000)  # fmt: skip
            polled.append(poll.evaluate("t => window.polled[t]", track) - sent * 1000)
            time.sleep(0.2 + 0.37 * (k % 3))  # de-phase from the poller's 1 s period
        pushed.sort()
        polled.sort()
        out["live_latency"] = {
            "events": live,
            "sse_push_median_ms": statistics.median(pushed),
            "sse_push_max_ms": pushed[-1],
            "poll_1s_median_ms": statistics.median(polled),
            "poll_1s_max_ms": polled[-1],
            "ratio_poll_over_push_median": statistics.median(polled) / statistics.median(pushed),
            "target_ms": 1000,
            "meets_target": pushed[-1] <= 1000,
        }
        print(
            f"live: push median {statistics.median(pushed):.0f} ms (max {pushed[-1]:.0f}), "
            f"1 s polling median {statistics.median(polled):.0f} ms (max {polled[-1]:.0f})"
        )
        browser.close()
    link.close()
    ob.close()
    svc.stop_event.set()
    thread.join(10)
    shutil.rmtree(tmp, ignore_errors=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=int, default=10_000, help="events stored before loading")
    ap.add_argument("--runs", type=int, default=7, help="timed first loads (after a warm-up)")
    ap.add_argument("--live", type=int, default=20, help="live events sent one at a time")
    args = ap.parse_args()
    if args.runs < 5 or args.live < 5 or args.events < 1:
        raise SystemExit("--runs and --live need >= 5, --events >= 1")
    result = run(args.events, args.runs, args.live)
    write_result("bench_dashboard", {"args": vars(args), **result})


if __name__ == "__main__":
    main()
