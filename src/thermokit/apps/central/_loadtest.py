"""``thermokit central loadtest``: N simulated nodes against a real central process, with faults.

What it does:

1. Makes a key folder for the central and one key pair per node (allow-listed).
2. Starts ``thermokit central serve`` as a child process and waits until it is ready.
3. Runs ``nodes`` node threads, each a real :class:`~thermokit.transport.NodeLink` with its
   own on-disk :class:`~thermokit.transport.Outbox`: OOI batches at ``rate_hz`` (3 OOIs
   each), single-event ``EventBatch``es at ``events_hz``, a ``Health`` report per second and
   live positions with every batch.
4. SIGKILLs the central ``kill_central`` times (evenly spread over the run) and restarts it
   after ``down_s``; cuts node 0's link (closes its socket) for ``cut_s`` from 20 % of the run.
5. Stops the nodes' producers, waits until every outbox is empty (``backlog_drained``),
   stops the central with SIGTERM and checks the store against what the nodes sent.

Latency is node → stored: the store's ``stored_unix_ns`` (when the central began storing
the batch that held the message) minus the envelope's ``wall_time_unix_ns`` (when the node
made it), both on this machine's clock. ``p99_ms`` leaves out the messages an outage
caught: those made from 1 s before a kill (or the cut) to 2 s after the central was ready
again (or the link back) — a message made 1 s before a kill is stored long before it when
the link meets its 100 ms target, so only messages in flight at the kill are left out.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.apps.central._service import prepare_keys
from thermokit.store import Store
from thermokit.transport import NodeLink, Outbox, load_keypair, new_keypair, pb

_RECOVER_S = 2.0
_CAUGHT_BEFORE_S = 1.0


class LoadtestError(ThermokitError):
    """The load test could not run (the central did not start, …)."""


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Central:
    """The central child process: start, wait for ready, SIGKILL, SIGTERM."""

    def __init__(self, db: str, bind: str, keys: Path, log: Path) -> None:
        config = {"db": db, "bind": bind, "keys": str(keys),
                  "ready_file": str(log.with_suffix(".ready"))}  # fmt: skip
        self.cmd = [
            sys.executable, "-c",
            # SIGUSR1 dumps the child's stacks into its log (a hung central can be inspected).
            "import sys, faulthandler, signal; faulthandler.register(signal.SIGUSR1); "
            "from thermokit.apps.central._service import serve_json; "
            "serve_json(sys.argv[1])",
            json.dumps(config),
        ]  # fmt: skip
        self.log = log
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self, timeout_s: float = 60.0) -> float:
        ready_file = self.log.with_suffix(".ready")
        ready_file.unlink(missing_ok=True)
        with self.log.open("ab") as log:
            self.proc = subprocess.Popen(self.cmd, stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout_s
        while not ready_file.exists():
            if self.proc.poll() is not None:
                raise LoadtestError(
                    f"the central exited with code {self.proc.returncode} before it was "
                    f"ready; its log: {self.log}"
                )
            if time.monotonic() > deadline:
                self.proc.kill()
                raise LoadtestError(f"the central was not ready in {timeout_s} s; log {self.log}")
            time.sleep(0.02)
        return time.time()

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def terminate(self, timeout_s: float = 30.0) -> int:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return -9


@dataclass
class _Node:
    node_id: str
    link: NodeLink
    outbox: Outbox
    sent: list[tuple[int, int, str]] = field(default_factory=list)  # (epoch, seq, kind)
    events: int = 0


def _ooi_batch(rng: np.random.Generator, t: float, frame_index: int) -> pb.OoiBatch:
    batch = pb.OoiBatch(time_s=t, frame_index=frame_index, frame="site")
    for k in range(3):
        o = batch.oois.add(
            id=frame_index * 3 + k, object_class=pb.OBJECT_CLASS_PERSON, track_id=k,
            confidence=float(rng.uniform(0.5, 1.0)),
        )  # fmt: skip
        o.position.x_m, o.position.y_m = (float(v) for v in rng.uniform(-20, 20, 2))
        o.velocity.vx_m_per_s, o.velocity.vy_m_per_s = (float(v) for v in rng.normal(0, 1, 2))
        o.temperature.min_c, o.temperature.mean_c, o.temperature.max_c = 30.0, 33.0, 36.0
    return batch


def _event(t: float, track_id: int, rng: np.random.Generator) -> pb.EventBatch:
    batch = pb.EventBatch()
    ev = batch.events.add(
        kind=pb.EVENT_KIND_ENTER, time_s=t, track_id=track_id, rule="gate", frame="site",
        object_class=pb.OBJECT_CLASS_PERSON,
    )  # fmt: skip
    ev.position.x_m, ev.position.y_m = (float(v) for v in rng.uniform(-20, 20, 2))
    return batch


def _produce(
    node: _Node, rate_hz: float, events_hz: float, stop: threading.Event, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    t0 = time.monotonic()
    k, next_event, next_health, track = 0, 0.0, 0.0, 0
    while not stop.is_set():
        t = k / rate_hz
        wait = t0 + t - time.monotonic()
        if wait > 0 and stop.wait(wait):
            break
        seq = node.link.send(_ooi_batch(rng, t, k), t)
        node.sent.append((node.outbox.boot_epoch, seq, "ooi_batch"))
        live = pb.LivePositions(time_s=t, frame="site")
        p = live.positions.add(track_id=0, object_class=pb.OBJECT_CLASS_PERSON)
        p.position.x_m = float(k)
        node.link.send_live(live, t)
        if t >= next_event:
            track += 1
            seq = node.link.send(_event(t, track, rng), t)
            node.sent.append((node.outbox.boot_epoch, seq, "event_batch"))
            node.events += 1
            next_event += float(rng.exponential(1.0 / events_hz))
        if t >= next_health:
            st = node.link.stats()
            h = pb.Health(
                period_s=1.0, uptime_s=t, cpu_percent=10.0, outbox_messages=st.outbox_messages,
                outbox_bytes=st.outbox_bytes, disk_free_bytes=1 << 30,
            )  # fmt: skip
            if st.clock_offset_s is not None:
                h.clock_offset_s = st.clock_offset_s
            seq = node.link.send(h, t)
            node.sent.append((node.outbox.boot_epoch, seq, "health"))
            next_health += 1.0
        k += 1


def run_loadtest(
    *,
    db: str | None = None,
    nodes: int = 16,
    rate_hz: float = 30.0,
    duration_s: float = 60.0,
    kill_central: int = 3,
    down_s: float = 1.0,
    cut_s: float | None = None,
    events_hz: float = 2.0,
    drain_timeout_s: float = 120.0,
    work_dir: str | os.PathLike[str] | None = None,
    compression: str = "zlib",
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the fault load test (module docstring) and return its figures.

    Parameters
    ----------
    db : str, optional
        Store URL the central writes (it is left there); default a new SQLite file in the
        work folder. It should be empty: the check counts every row of it.
    nodes, rate_hz, duration_s : int, float, float
        Simulated nodes, OOI batches per second each, seconds of sending.
    kill_central : int
        Times the central is SIGKILLed (and restarted after ``down_s``).
    cut_s : float, optional
        How long node 0's link is cut; default ``duration_s / 5`` (0 = no cut).
    events_hz : float
        Mean events per second per node (Poisson), one per ``EventBatch``.
    drain_timeout_s : float
        How long to wait for the outboxes to empty after the run.
    work_dir : path, optional
        Keys, outboxes and the central's log; default a temporary folder (removed).
    compression : str
        The links' codec.

    Returns
    -------
    dict
        ``events_sent``, ``events_stored``, ``lost``, ``duplicates``, ``messages_sent``,
        ``messages_stored``, ``messages_lost``, ``p99_ms``, ``p50_ms``, ``backlog_drained``,
        ``drain_s``, ``central_kills``, ``cut_node``, ``cut_s``, ``resends``,
        ``outages_s`` (kill and ready times, seconds into the run), ``restart_s``,
        ``central_exit_code``, ``db``.
    """
    for name, value in (("nodes", nodes), ("kill_central", kill_central)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise InvalidInputError(f"--{name.replace('_', '-')} must be an int >= 0, got {value}")
    if nodes < 1 or not rate_hz > 0 or not duration_s > 0 or not events_hz > 0:
        raise InvalidInputError("--nodes must be >= 1 and --rate, --duration, events_hz > 0")
    say = progress or (lambda _msg: None)
    cut_s = duration_s / 5 if cut_s is None else cut_s
    own_dir = work_dir is None
    root = Path(tempfile.mkdtemp(prefix="thermokit-loadtest-") if own_dir else work_dir)  # type: ignore[arg-type]
    root.mkdir(parents=True, exist_ok=True)
    db = db or f"sqlite:///{root / 'central.sqlite'}"
    keys = root / "central-keys"
    prepare_keys(keys)
    server = load_keypair(keys / "central.key_secret")
    bind = f"tcp://127.0.0.1:{_free_port()}"
    central = _Central(db, bind, keys, root / "central.log")
    outages: list[tuple[float, float]] = []  # (start, end) wall time, all nodes
    cut_window: tuple[float, float] | None = None
    node_list: list[_Node] = []
    stop = threading.Event()
    threads: list[threading.Thread] = []
    try:
        for i in range(nodes):
            node_id = f"node-{i:02d}"
            pair = new_keypair(node_id, root / "node-keys", overwrite=True)
            shutil.copy(root / "node-keys" / f"{node_id}.key", keys / "nodes" / f"{node_id}.key")
            ob = Outbox(root / "outboxes" / f"{node_id}.sqlite", node_id, durable=False)
            link = NodeLink(bind, ob, pair, server.public, compression=compression)
            node_list.append(_Node(node_id, link, ob))
        say(f"starting the central ({db})")
        central.start()  # after the nodes' keys are in its allow-list
        for n in node_list:
            n.link.start()
        t_start = time.time()
        for i, n in enumerate(node_list):
            th = threading.Thread(
                target=_produce, args=(n, rate_hz, events_hz, stop, i), daemon=True
            )
            th.start()
            threads.append(th)
        kills = [duration_s * (j + 1) / (kill_central + 1) for j in range(kill_central)]
        cut_at = 0.2 * duration_s if cut_s > 0 else None
        schedule = sorted([(t, "kill") for t in kills] + ([(cut_at, "cut")] if cut_at else []))
        if cut_at is not None:
            schedule.append((cut_at + cut_s, "uncut"))
            schedule.sort()
        for at, what in schedule:
            wait = t_start + at - time.time()
            if wait > 0:
                time.sleep(wait)
            if what == "kill":
                say(f"t={time.time() - t_start:5.1f} s: SIGKILL the central")
                t_kill = time.time()
                central.kill()
                time.sleep(down_s)
                t_ready = central.start()
                outages.append((t_kill, t_ready + _RECOVER_S))
            elif what == "cut":
                say(f"t={time.time() - t_start:5.1f} s: cut {node_list[0].node_id}'s link")
                cut_start = time.time()
                node_list[0].link.disconnect()
            else:
                say(f"t={time.time() - t_start:5.1f} s: restore {node_list[0].node_id}'s link")
                node_list[0].link.connect()
                cut_window = (cut_start, time.time() + _RECOVER_S)
        left = t_start + duration_s - time.time()
        if left > 0:
            time.sleep(left)
        stop.set()
        for th in threads:
            th.join()
        say("draining the outboxes")
        t_drain = time.time()
        drained = all(n.link.wait_drained(max(0.0, drain_timeout_s - (time.time() - t_drain)))
                      for n in node_list)  # fmt: skip
        drain_s = time.time() - t_drain
        resends = sum(n.link.stats().resends for n in node_list)
        exit_code = central.terminate()
    finally:
        stop.set()
        for n in node_list:
            n.link.close()
            n.outbox.close()
        if central.proc is not None and central.proc.poll() is None:
            central.proc.kill()
    result = _check(db, node_list, outages, cut_window)
    result.update(
        outages_s=[[round(a - t_start, 2), round(b - _RECOVER_S - t_start, 2)] for a, b in outages],
        restart_s=[round(b - _RECOVER_S - a, 2) for a, b in outages],
    )
    result.update(
        backlog_drained=bool(drained), drain_s=round(drain_s, 3), central_kills=kill_central,
        cut_node=node_list[0].node_id if cut_window else None, cut_s=cut_s, resends=resends,
        central_exit_code=exit_code, nodes=nodes, rate_hz=rate_hz, duration_s=duration_s,
        db=Store(db).safe_url,
    )  # fmt: skip
    if own_dir:
        shutil.rmtree(root, ignore_errors=True)
    else:
        (root / "loadtest.json").write_text(json.dumps(result, indent=2), encoding="utf-8")
    return result


def _check(
    db: str,
    node_list: list[_Node],
    outages: list[tuple[float, float]],
    cut_window: tuple[float, float] | None,
) -> dict[str, Any]:
    from sqlalchemy import func, select

    from thermokit.store import tables

    with Store(db) as store, store.engine.connect() as conn:
        ev = tables.tables["events"]
        m = tables.tables["messages"]
        stored_msgs = {
            (r.node_id, r.boot_epoch, r.seq): (r.kind, r.wall_time_unix_ns, r.stored_unix_ns)
            for r in conn.execute(select(m))
        }
        ev_rows = conn.execute(
            select(ev.c.node_id, ev.c.boot_epoch, ev.c.seq, ev.c.event_index,
                   ev.c.track_id, ev.c.time_s).where(ev.c.kind != "data_lost")
        ).all()  # fmt: skip
        n_lost_reports = conn.execute(
            select(func.count()).select_from(tables.tables["data_lost"])
        ).scalar_one()
    sent_msgs = {(n.node_id, e, s): k for n in node_list for e, s, k in n.sent}
    sent_events = {key for key, k in sent_msgs.items() if k == "event_batch"}
    stored_event_keys = [(r.node_id, r.boot_epoch, r.seq) for r in ev_rows]
    content_keys = [(r.node_id, r.track_id, r.time_s) for r in ev_rows]
    lost_events = len(sent_events - set(stored_event_keys))
    duplicates = (len(stored_event_keys) - len(set(stored_event_keys))) + (
        len(content_keys) - len(set(content_keys))
    )
    unexpected = len(set(stored_event_keys) - sent_events)
    cut_node = node_list[0].node_id
    lat = []
    for key, (_kind, wall_ns, stored_ns) in stored_msgs.items():
        t = wall_ns / 1e9
        if any(a - _CAUGHT_BEFORE_S <= t <= b for a, b in outages):
            continue
        if (
            cut_window
            and key[0] == cut_node
            and cut_window[0] - _CAUGHT_BEFORE_S <= t <= cut_window[1]
        ):
            continue
        lat.append((stored_ns - wall_ns) / 1e6)
    lat_a = np.asarray(lat) if lat else np.asarray([np.nan])
    return {
        "events_sent": len(sent_events),
        "events_stored": len(stored_event_keys),
        "lost": lost_events,
        "duplicates": duplicates,
        "unexpected": unexpected,
        "messages_sent": len(sent_msgs),
        "messages_stored": len(stored_msgs),
        "messages_lost": len(set(sent_msgs) - set(stored_msgs)),
        "data_lost_reports": int(n_lost_reports),
        "p50_ms": round(float(np.nanpercentile(lat_a, 50)), 2),
        "p99_ms": round(float(np.nanpercentile(lat_a, 99)), 2),
        "latency_samples": len(lat),
    }
