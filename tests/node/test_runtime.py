"""The node runtime with real processes and real sockets: small, quick runs.

The chain here is a small real one (hot blobs above a threshold on tiny synthetic frames,
localised by a fixed pixel → metre scale), so that the runtime is tested independently of
the parking pipeline; the ground truth is the generator's blob position.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("zmq")
pytest.importorskip("google.protobuf")

from thermokit.io import ImageFrame
from thermokit.node._runtime_chain import DropOldestQueue
from thermokit.node._runtime_config import RuntimeOptions
from thermokit.node._types import Observation, Ooi
from thermokit.rules import Event

ROOT = Path(__file__).resolve().parents[2]
SIZE_WH = (64, 48)
#: metres per pixel of the tiny chain's "homography" (ground = image plane, scaled)
M_PER_PX = 0.1
BLOB = 6  # px
#: the synthetic frames' rows carry this byte pattern, so a leak of image bytes is findable
SIGNATURE_C = 21.123


def blob_uv(i: int, camera: str) -> tuple[int, int]:
    """Top-left pixel of the hot blob in frame ``i`` (moves right 1 px per frame, wraps)."""
    off = 0 if camera == "a" else 2
    return (4 + (i + off) % (SIZE_WH[0] - BLOB - 8), 20)


def tiny_frame(camera: str, i: int, fps: float) -> ImageFrame:
    w, h = SIZE_WH
    img = np.full((h, w), SIGNATURE_C, np.float32)
    u, v = blob_uv(i, camera)
    img[v : v + BLOB, u : u + BLOB] = 36.0
    return ImageFrame(camera, i, i / fps, False, img, "thermal")


@dataclass(frozen=True)
class TinyFrames:
    """A live camera: frame ``i`` of ``n`` is due at ``origin + i / fps``.

    The origin is the first start of any camera of the run (kept in ``clock_file``), so a
    restarted chain gets the camera's current frame, as from a real camera; ``stall_at``
    stops delivering from that frame on.
    """

    camera: str
    n: int
    clock_file: str
    fps: float = 20.0

    def __call__(self, start_monotonic_s: float):  # a live camera: its own clock
        path = Path(self.clock_file)
        try:
            origin = float(path.read_text())
        except (OSError, ValueError):
            origin = time.monotonic()
            path.write_text(repr(origin))

        def gen():
            for i in range(self.n):
                due = origin + i / self.fps
                delay = due - time.monotonic()
                if delay < -0.5 / self.fps:
                    continue  # passed while the chain was down: a live camera does not keep it
                if delay > 0:
                    time.sleep(delay)
                yield tiny_frame(self.camera, i, self.fps), due

        return gen()


@dataclass(frozen=True)
class TinyChain:
    """Threshold blobs → Observations; ``delay_s`` per frame makes it slow; writes its pid.

    With ``hang_at``, the first process to reach that frame hangs (forever) in ``process``.
    """

    camera: str
    pid_dir: str
    delay_s: float = 0.0
    threshold_c: float = 30.0
    hang_at: int | None = None

    def process(self, frame: ImageFrame) -> list[Observation]:
        import cv2

        if self.delay_s:
            time.sleep(self.delay_s)
        marker = Path(self.pid_dir, f"{self.camera}-hung")
        if self.hang_at is not None and frame.frame_index >= self.hang_at and not marker.exists():
            marker.touch()
            time.sleep(3600)
        if frame.image.shape != (SIZE_WH[1], SIZE_WH[0]):
            raise ValueError(f"frame of size {frame.image.shape}, want {SIZE_WH[::-1]}")
        mask = (frame.image > self.threshold_c).astype(np.uint8)
        n, _, stats, _ = cv2.connectedComponentsWithStats(mask)
        out = []
        for x, y, w, h, _area in stats[1:n]:
            ref = (x + (w - 1) / 2, float(y + h - 1))
            temps = frame.image[y : y + h, x : x + w]
            out.append(
                Observation(
                    camera=self.camera,
                    frame_index=frame.frame_index,
                    t=frame.timestamp_s,
                    box_px=(float(x), float(y), float(x + w - 1), float(y + h - 1)),
                    ref_px=ref,
                    xyz_m=(ref[0] * M_PER_PX, ref[1] * M_PER_PX, 0.0),
                    plane="lot",
                    sigma_m=0.05,
                    temp_mean_c=float(temps.mean()),
                    temp_max_c=float(temps.max()),
                    temp_min_c=float(temps.min()),
                )
            )
        return out

    def __call__(self) -> TinyChain:  # the factory, called in the chain process
        Path(self.pid_dir, f"{self.camera}-{os.getpid()}").touch()
        return self


class TinyFusionStage:
    def __init__(self, x_event_m: float) -> None:
        self.x_event_m = x_event_m
        self.inside = False

    def update(self, t: float, obs: dict[str, list[Observation]]) -> tuple[list[Ooi], list[Event]]:
        seen = [o for os_ in obs.values() for o in os_]
        if not seen:
            return [], []
        xyz = np.mean([o.xyz_m for o in seen], axis=0)
        ooi = Ooi(
            id=1, t=t, cls="person", xyz_m=tuple(float(v) for v in xyz), velocity_mps=(0.0, 0.0),
            sigma_m=0.05, lat_deg=48.0 + xyz[1] * 1e-5, lon_deg=11.0 + xyz[0] * 1e-5, alt_m=500.0,
            boxes_px={o.camera: o.box_px for o in seen},
        )  # fmt: skip
        events = []
        inside = xyz[0] > self.x_event_m
        if inside != self.inside:  # as thermokit.fusion.RuleSet writes them
            pos = (float(xyz[0]), float(xyz[1]))
            attrs = {"type": "arrive" if inside else "leave", "class": "person",
                     "lat": ooi.lat_deg, "lon": ooi.lon_deg}  # fmt: skip
            events.append(Event("enter" if inside else "leave", t, 1, "right", pos, "site", attrs))
            self.inside = inside
        return [ooi], events


@dataclass(frozen=True)
class TinyFusion:
    x_event_m: float = 3.0

    def __call__(self) -> TinyFusionStage:
        return TinyFusionStage(self.x_event_m)


def write_config(path: Path, **runtime: object) -> Path:
    import yaml

    opts = {"heartbeat_s": 0.2, "restart_backoff_s": 0.2, "stop_timeout_s": 3.0, **runtime}
    path.write_text(yaml.safe_dump({"node": {"id": "test-node"}, "runtime": opts}))
    return path


def read_jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


# -- in-process parts --------------------------------------------------------------------------


def test_drop_oldest_queue_keeps_the_newest_and_counts() -> None:
    q: DropOldestQueue[int] = DropOldestQueue(2)
    for i in range(5):
        q.put(i)
    assert q.dropped == 3
    assert [q.get(0), q.get(0), q.get(0)] == [3, 4, None]
    q.close()
    assert q.get(10.0) is None  # closed: returns at once


def test_runtime_options_refuse_bad_values(tmp_path: Path) -> None:
    from thermokit import InvalidInputError
    from thermokit.node._runtime_config import load_runtime_config

    with pytest.raises(InvalidInputError, match="queue_frames must be an integer"):
        RuntimeOptions(queue_frames=0)
    with pytest.raises(InvalidInputError, match="fusion_wait_s must be a number > 0"):
        RuntimeOptions(fusion_wait_s=float("nan"))
    with pytest.raises(InvalidInputError, match="publish must be a tcp:// or ipc://"):
        RuntimeOptions(publish="udp://x")
    cfg = write_config(tmp_path / "n.yaml", queue_frame=3)
    with pytest.raises(InvalidInputError, match="unknown keys in runtime: queue_frame"):
        load_runtime_config(cfg)
    (tmp_path / "s.yaml").write_text("sources: {kind: recording}\n")
    with pytest.raises(InvalidInputError, match=r"needs sources\.recording"):
        load_runtime_config(tmp_path / "s.yaml")
    (tmp_path / "c.yaml").write_text("central: {endpoint: 'tcp://h:1'}\n")
    with pytest.raises(InvalidInputError, match="central needs key, server_key"):
        load_runtime_config(tmp_path / "c.yaml")


def test_run_node_without_sources_says_what_to_add(tmp_path: Path) -> None:
    from thermokit import InvalidInputError
    from thermokit.node._runtime import run_node

    cfg = write_config(tmp_path / "n.yaml")
    with pytest.raises(InvalidInputError, match=r"no `sources:` section.*--recording"):
        run_node(cfg, out=tmp_path / "out")


def test_collector_fuses_in_order_when_every_camera_moved_past() -> None:
    from thermokit.node._ipc import CameraObservations
    from thermokit.node._runtime_fusion import FrameSetCollector

    def msg(cam: str, k: int) -> CameraObservations:
        return CameraObservations(cam, k, k * 0.1, 0.0, 0.0, 0, ())

    c = FrameSetCollector(("a", "b"), wait_s=10.0, max_sets=3, stale_s=100.0, t0=0.0)
    c.add(msg("a", 0), 0.0)
    assert c.ready(0.0) == []  # b has not delivered frame 0 yet
    c.add(msg("b", 1), 0.0)  # b skipped frame 0 (its queue dropped it): 0 is complete
    assert [k for k, _ in c.ready(0.0)] == [0]
    c.add(msg("b", 0), 0.0)  # too late
    assert c.late == 1
    for k in (2, 3, 4, 5):
        c.add(msg("a", k), 0.0)  # b lags: sets 1 (b only) … 5 pile up beyond max_sets
    assert sorted(c.pending) == [1, 2, 3, 4, 5]
    assert [k for k, _ in c.ready(5.0)] == [1, 2]  # the oldest two wait no more
    assert c.ready(5.0) == []  # 3 … 5: b may still come within wait_s
    assert [k for k, _ in c.ready(20.0)] == [3, 4, 5]  # waited long enough: fused partial
    assert c.partial == 6 and c.pending == {} and c.dropped == 0  # 0 (b skipped it), 1 … 5
    c.down = {"b"}  # the supervisor reports b down: a alone completes a set at once
    c.add(msg("a", 6), 20.0)
    assert [k for k, _ in c.ready(20.0)] == [6]
    for k in range(7, 17):  # ten complete sets before the fusion looks: it fell behind
        c.add(msg("a", k), 21.0)
    assert [k for k, _ in c.ready(21.0)] == [14, 15, 16]  # the newest max_sets, in order
    assert c.dropped == 7 and c.done_until == 16


# -- real processes ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_kill_slow(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """One run: camera a (SIGKILLed once), b (slower than its source), c (hangs once)."""
    import zmq

    from thermokit.node._runtime import run_node
    from thermokit.transport import decode_envelope

    tmp = tmp_path_factory.mktemp("node-run")
    pid_dir = tmp / "pids"
    pid_dir.mkdir()
    port_sock = zmq.Context.instance().socket(zmq.PUB)
    port = port_sock.bind_to_random_port("tcp://127.0.0.1")
    port_sock.close()
    endpoint = f"tcp://127.0.0.1:{port}"
    cfg = write_config(
        tmp / "node.yaml", publish=endpoint, queue_frames=1, health_period_s=0.5,
        hang_timeout_s=1.0,
    )  # fmt: skip
    n = 60
    clock = str(tmp / "camera-clock")
    received: list[bytes] = []
    done = threading.Event()

    def listen() -> None:
        sub = zmq.Context.instance().socket(zmq.SUB)
        sub.setsockopt(zmq.SUBSCRIBE, b"")
        sub.connect(endpoint)
        while not done.is_set():
            if sub.poll(50):
                received.append(sub.recv())
        sub.close(0)

    killed: dict[str, float] = {}

    def killer() -> None:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            pids = sorted(pid_dir.glob("a-*"))
            if pids:
                time.sleep(0.8)  # let it run a little
                pid = int(pids[0].name.split("-")[1])
                os.kill(pid, signal.SIGKILL)
                killed["pid"] = pid
                return
            time.sleep(0.05)

    listener = threading.Thread(target=listen, daemon=True)
    listener.start()
    threading.Thread(target=killer, daemon=True).start()
    summary = run_node(
        cfg,
        out=tmp / "out",
        sources={c: TinyFrames(c, n, clock) for c in "abc"},
        chains={
            "a": TinyChain("a", str(pid_dir)),
            "b": TinyChain("b", str(pid_dir), 0.12),
            "c": TinyChain("c", str(pid_dir), hang_at=10),
        },
        fusion=TinyFusion(),
        duration_s=60,
    )
    time.sleep(0.2)
    done.set()
    listener.join(2)
    envelopes = [decode_envelope(m) for m in received]
    return {
        "summary": summary, "out": tmp / "out", "killed": killed, "n": n,
        "received": received, "envelopes": envelopes, "pids": sorted(pid_dir.iterdir()),
    }  # fmt: skip


def test_a_chain_killed_with_sigkill_is_restarted_and_the_node_goes_on(run_kill_slow) -> None:
    s = run_kill_slow["summary"]
    assert "pid" in run_kill_slow["killed"]
    a = s.chain("a")
    assert a.restarts == 1 and a.starts == 2 and a.hangs == 0
    assert -signal.SIGKILL in a.exit_codes and a.exit_codes[-1] == 0
    assert len([p for p in run_kill_slow["pids"] if p.name.startswith("a-")]) == 2
    assert s.chain("b").restarts == 0
    assert s.stop_reason == "sources ended"
    assert s.fusion["frame_sets"] > 0  # the node went on
    oois = read_jsonl(run_kill_slow["out"] / "oois.jsonl")
    # camera a's boxes appear again after the restart, at the generator's blob position
    late_a = [o for o in oois if "a" in o["boxes"] and o["t"] > 2.0]
    assert late_a
    for o in late_a[-3:]:
        i = round(o["t"] * 20)
        u, v = blob_uv(i, "a")
        assert o["boxes"]["a"] == [u, v, u + BLOB - 1, v + BLOB - 1]


def test_a_hung_chain_is_killed_and_restarted(run_kill_slow) -> None:
    c = run_kill_slow["summary"].chain("c")
    assert c.hangs == 1 and c.restarts == 1 and c.starts == 2
    assert -signal.SIGKILL in c.exit_codes
    # it hung at frame 10 (0.5 s), was killed after 1 s of silence: it processes again after
    oois = read_jsonl(run_kill_slow["out"] / "oois.jsonl")
    assert any("c" in o["boxes"] for o in oois if o["t"] > 1.6)
    assert Path(run_kill_slow["pids"][0].parent, "c-hung").exists()


def test_a_slow_chain_drops_the_oldest_frames_and_counts_them(run_kill_slow) -> None:
    s = run_kill_slow["summary"]
    b = s.chain("b").counters
    n = run_kill_slow["n"]
    # b needs 0.12 s per frame at 20 Hz: it can process about 0.05 / 0.12 of the frames
    assert b["frames_read"] >= n - 2  # (the first may pass during the start)
    assert b["frames_dropped"] > n / 3
    assert b["frames_processed"] + b["frames_dropped"] + b["frames_bad"] == b["frames_read"]
    a = s.chain("a").counters
    assert a["frames_dropped"] <= 3  # the fast chain keeps up
    assert s.fusion["frame_sets"] > 0 and s.fusion["partial_sets"] > 0
    assert s.fusion["latency_p99_s"] > 0


def test_no_image_bytes_on_the_pub_socket_by_default(run_kill_slow) -> None:
    received, envelopes = run_kill_slow["received"], run_kill_slow["envelopes"]
    kinds = {e.WhichOneof("payload") for e in envelopes}
    assert {"ooi_batch", "event_batch", "health"} <= kinds
    # no thumbnails, and no run of the frames' pixel bytes (float32 °C or any 8/16-bit form)
    for e in envelopes:
        if e.HasField("event_batch"):
            assert not any(ev.HasField("thumbnail") for ev in e.event_batch.events)
    row = np.full(8, SIGNATURE_C, np.float32).tobytes()
    row16 = np.full(8, int(SIGNATURE_C * 100), np.uint16).tobytes()
    blob8 = bytes([36] * 8)
    for m in received:
        assert row not in m and row16 not in m and blob8 not in m
    assert max(len(m) for m in received) < 2048
    seqs = [e.seq for e in envelopes]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)


def test_events_and_oois_are_written_as_json_lines(run_kill_slow) -> None:
    out = run_kill_slow["out"]
    events = read_jsonl(out / "events.jsonl")
    assert events and {e["type"] for e in events} <= {"arrive", "leave"}
    for e in events:
        assert {"t", "type", "class", "zone", "id", "lat", "lon"} <= set(e)
        assert e["zone"] == "right" and e["class"] == "person"
    oois = read_jsonl(out / "oois.jsonl")
    assert all({"t", "id", "class", "x_m", "y_m", "lat", "lon"} <= set(o) for o in oois)
    assert [o["t"] for o in oois] == sorted(o["t"] for o in oois)


@dataclass(frozen=True)
class BrokenChain:
    """A chain whose construction fails (a config error): restarting cannot help."""

    def __call__(self) -> TinyChain:
        raise FileNotFoundError("calibration/a.yaml is missing")


def test_a_chain_that_cannot_start_is_given_up_and_the_node_says_why(tmp_path: Path) -> None:
    from thermokit.node._runtime import NodeRunError, run_node

    cfg = write_config(tmp_path / "node.yaml", publish="none", max_startup_failures=2)
    with pytest.raises(NodeRunError, match=r"every chain failed.*calibration/a\.yaml"):
        run_node(
            cfg, out=tmp_path / "out", sources={"a": TinyFrames("a", 5, str(tmp_path / "c"))},
            chains={"a": BrokenChain()}, fusion=TinyFusion(), duration_s=60,
        )  # fmt: skip


_SIGTERM_SCRIPT = """
import sys, time
sys.path[:0] = {paths!r}
from tests.node.test_runtime import TinyFrames, TinyChain, TinyFusion
from thermokit.node._runtime import run_node
s = run_node({cfg!r}, out={out!r}, sources={{"a": TinyFrames("a", 100000, {clock!r})}},
             chains={{"a": TinyChain("a", {pids!r})}}, fusion=TinyFusion())
print("STOP", s.stop_reason, s.fusion["frame_sets"], flush=True)
"""


def test_sigterm_stops_every_process_cleanly_with_outputs_flushed(tmp_path: Path) -> None:
    cfg = write_config(tmp_path / "node.yaml", publish="none")
    out = tmp_path / "out"
    pids = tmp_path / "pids"
    pids.mkdir()
    script = _SIGTERM_SCRIPT.format(
        paths=[str(ROOT), str(ROOT / "src")],
        cfg=str(cfg),
        out=str(out),
        pids=str(pids),
        clock=str(tmp_path / "clock"),
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if (out / "oois.jsonl").is_file() and (out / "oois.jsonl").stat().st_size > 500:
                break
            time.sleep(0.1)
        else:
            pytest.fail("the node wrote no OOIs within 30 s")
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert "STOP signal SIGTERM" in stdout
    sets = int(stdout.split()[-1])
    lines = (out / "oois.jsonl").read_text().splitlines()
    assert len(lines) == sets  # every fused set is in the file, each line complete
    json.loads(lines[-1])
    child = int(next(pids.iterdir()).name.split("-")[1])
    with pytest.raises(ProcessLookupError):
        os.kill(child, 0)  # the chain process is gone
