"""NodeConfig: the example loads, bad keys and values give clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from thermokit import ThermokitError
from thermokit.node import ConfigError, NodeConfig

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "node-parking.yaml"
GOOD = {"cameras": {"thermal": {"chain": ["undistort", "foreground", "blobs"]}}}


def test_example_config_loads() -> None:
    cfg = NodeConfig.load(EXAMPLE)
    assert list(cfg.cameras) == ["thermal", "hdr", "color"]
    assert cfg.ground == {"survey": "survey"} and cfg.output["thumbnails"] is False
    assert {z["name"] for z in cfg.rules["zones"]} >= {"lot"}


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ({**GOOD, "camras": {}}, "unknown key.*'camras'"),
        ({"cameras": {}}, "cameras is empty"),
        ({"cameras": {"thermal": {"chain": []}}}, "non-empty list of steps"),
        ({"cameras": {"thermal": {"chain": ["undistort"], "scale": 2}}}, "scale must be in"),
        ({"cameras": {"thermal": {"chain": ["undistort"], "calib": "x"}}}, "unknown key.*'calib'"),
        ({**GOOD, "ground": {"survey": "s", "file": "g"}}, "exactly one source"),
        ({**GOOD, "site": {"anchor": {"lat_deg": "north"}}}, "lat_deg"),
        ({**GOOD, "fusion": {"gate": 2}}, "unknown key.*'gate'"),
        ({**GOOD, "fusion": {"gate_m": -1}}, "gate_m must be > 0"),
        ({**GOOD, "rules": {"zones": [{"name": "a", "polygon": [[0, 0], [1, 0]]}]}}, "polygon"),
        ({**GOOD, "rules": {"positions": [{"name": "p", "x_m": 1, "y_m": 2}]}}, "radius_m"),
        ({**GOOD, "rules": {"enter_frames": 0}}, "enter_frames must be an int"),
        ({**GOOD, "output": {"thumbnails": "yes"}}, "thumbnails must be true or false"),
        ({**GOOD, "output": {"thumbnail_px": 1000}}, "thumbnail_px"),
    ],
)
def test_bad_config_raises_a_clear_error(doc: dict, match: str) -> None:
    with pytest.raises(ThermokitError, match=match):
        NodeConfig.from_dict(doc)


def test_missing_or_broken_file(tmp_path: Path) -> None:
    with pytest.raises(ThermokitError, match="not found: pass --config"):
        NodeConfig.load(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("cameras: [unclosed\n")
    with pytest.raises(ThermokitError, match="not valid YAML"):
        NodeConfig.load(bad)
    assert issubclass(ConfigError, ThermokitError)


def test_example_zones_equal_the_simulators() -> None:
    """The parking rule set's zones are the ones ``groundtruth/zones.yaml`` is written from."""
    import numpy as np

    from thermokit.sim._parking_scene import ZONES

    cfg = NodeConfig.load(EXAMPLE)
    mine = {z["name"]: np.asarray(z["polygon"], float) for z in cfg.rules["zones"]}
    assert sorted(mine) == sorted(ZONES)
    for name, poly in ZONES.items():
        np.testing.assert_array_equal(mine[name], np.asarray(poly, float))
