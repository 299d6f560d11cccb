"""The node on the simulator's parking test bed: survey → ground calibration → three chains.

Slow (renders the three cameras); the same behaviour is covered at small size by
``test_replay.py`` (synthetic camera) and ``tests/cli/test_node_replay.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from thermokit.node import NodeConfig, replay

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "node-parking.yaml"


@pytest.mark.slow
def test_replay_of_a_short_parking_recording(tmp_path: Path) -> None:
    from thermokit.sim import simulate

    rec = tmp_path / "R"
    simulate("parking", rec, seed=4, duration_s=1.5, color_scale=0.125)
    summary = replay(rec, NodeConfig.load(EXAMPLE), tmp_path / "out")
    assert set(summary.cameras) == {"thermal", "hdr", "color"}
    assert all(s["skipped"] == 0 and s["frames"] == 15 for s in summary.cameras.values())
    oois = [json.loads(s) for s in (tmp_path / "out" / "oois.jsonl").read_text().splitlines()]
    truth = (rec / "groundtruth" / "tracks.csv").read_text().splitlines()[1:]
    header = (rec / "groundtruth" / "tracks.csv").read_text().splitlines()[0].split(",")
    ix, iy, it, ic = (header.index(k) for k in ("x_m", "y_m", "time_s", "class"))
    last_t = max(o["t"] for o in oois)
    people = [r.split(",") for r in truth]
    people = [(float(r[ix]), float(r[iy])) for r in people
              if r[ic] == "person" and abs(float(r[it]) - last_t) < 0.02]  # fmt: skip
    seen = [(o["x_m"], o["y_m"]) for o in oois if o["t"] == last_t and o["class"] == "person"]
    assert people and seen
    # every person the node reports is within 1 m of a true one (site metres)
    d = [min(np.hypot(x - px, y - py) for px, py in people) for x, y in seen]
    assert max(d) < 1.0, d
