"""A small simulated workcell recording shared by the app and CLI tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from thermokit.sim import simulate_workcell


@pytest.fixture(scope="session")
def workcell_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sar") / "workcell"
    simulate_workcell(out, seed=4, duration_s=0.3, rgb_scale=0.1, projector_poses=0)
    return out


def write_config(path: Path, recording: Path, **sections: object) -> Path:
    import yaml

    doc = {
        "recording": str(recording),
        "calibration": {"rig": str(recording / "groundtruth" / "rig.yaml")},
        **sections,
    }
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path
