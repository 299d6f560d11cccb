"""A node run with a ``central:`` section: OOIs, events and health go through the outbox."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

pytest.importorskip("zmq")

from tests.node.test_runtime import TinyChain, TinyFrames, TinyFusion, read_jsonl
from tests.transport.test_link_node import FakeCentral
from thermokit.transport import Outbox, new_keypair


def test_the_node_hands_its_output_to_the_central_link(tmp_path: Path) -> None:
    import zmq

    new_keypair("central", tmp_path / "central")
    new_keypair("n1", tmp_path / "keys")
    (tmp_path / "allow").mkdir()
    (tmp_path / "allow" / "n1.key").write_bytes((tmp_path / "keys" / "n1.key").read_bytes())
    probe = zmq.Context.instance().socket(zmq.REP)
    port = probe.bind_to_random_port("tcp://127.0.0.1")
    probe.close(0)
    central = FakeCentral(f"tcp://127.0.0.1:{port}", tmp_path)
    central.start()
    cfg = tmp_path / "node.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "node": {"id": "n1"},
                "runtime": {"publish": "none", "heartbeat_s": 0.2, "health_period_s": 0.3},
                "central": {
                    "endpoint": f"tcp://127.0.0.1:{port}",
                    "key": "keys/n1.key_secret",
                    "server_key": "central/central.key",
                },
            }
        )
    )
    from thermokit.node._runtime import run_node

    out = tmp_path / "out"
    (tmp_path / "pids").mkdir()
    try:
        summary = run_node(
            cfg, out=out, sources={"a": TinyFrames("a", 30, str(tmp_path / "clock"))},
            chains={"a": TinyChain("a", str(tmp_path / "pids"))}, fusion=TinyFusion(),
            duration_s=60,
        )  # fmt: skip
    finally:
        central.halt()
    kinds = [k for _, _, k in central.stored]
    sets = summary.fusion["frame_sets"]
    assert sets > 0 and kinds.count("ooi_batch") == sets  # one OOI batch per fused frame set
    events = read_jsonl(out / "events.jsonl")
    assert events and kinds.count("event_batch") == len({e["t"] for e in events})
    assert kinds.count("health") >= 1
    assert len({(e, s) for e, s, _ in central.stored}) == len(central.stored)  # no duplicates
    assert central.live  # live positions went too (latest-only)
    with Outbox(out / "outbox.sqlite", "n1") as box:  # everything was acknowledged
        assert len(box) == 0
