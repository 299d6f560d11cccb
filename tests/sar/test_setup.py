"""SarSetup / load_setup from calibration files."""

from __future__ import annotations

import numpy as np
import pytest

from tests.sar import _scene
from thermokit import InvalidInputError, ThermokitIOError
from thermokit.camera import Rig, save, save_transform
from thermokit.sar import SarSetup, load_setup


def test_load_setup_from_rig_and_files(tmp_path) -> None:
    s = _scene.small_setup()
    rig = Rig({"depth": s.depth, "thermal": s.thermal, "projector": s.projector},
              {"depth": np.eye(4), "thermal": np.linalg.inv(s.thermal_from_depth),
               "projector": np.linalg.inv(s.projector_from_depth)})  # fmt: skip
    save(rig, tmp_path / "rig.yaml")
    a = load_setup(rig=tmp_path / "rig.yaml")
    assert a.depth == s.depth and a.projector == s.projector
    assert np.allclose(a.thermal_from_depth, s.thermal_from_depth, atol=1e-12)
    save(s.projector, tmp_path / "projector.yaml")
    save(s.depth, tmp_path / "depth.yaml")
    save(s.thermal, tmp_path / "thermal.yaml")
    save_transform(tmp_path / "t.yaml", "thermal_from_depth", s.thermal_from_depth)
    save_transform(tmp_path / "p.yaml", "projector_from_depth", s.projector_from_depth)
    b = load_setup(depth=tmp_path / "depth.yaml", thermal=tmp_path / "thermal.yaml",
                   projector=tmp_path / "projector.yaml", thermal_from_depth=tmp_path / "t.yaml",
                   projector_from_depth=tmp_path / "p.yaml")  # fmt: skip
    assert b.thermal == s.thermal
    assert np.allclose(b.projector_from_depth, s.projector_from_depth, atol=1e-12)
    with pytest.raises(ThermokitIOError, match="lacks thermal_from_depth"):
        load_setup(depth=tmp_path / "depth.yaml", thermal=tmp_path / "thermal.yaml",
                   projector=tmp_path / "projector.yaml",
                   projector_from_depth=tmp_path / "p.yaml")  # fmt: skip
    with pytest.raises(ThermokitIOError, match="not a rig"):
        load_setup(rig=tmp_path / "depth.yaml")
    with pytest.raises(InvalidInputError, match="no camera 'kinect'"):
        load_setup(rig=tmp_path / "rig.yaml", ids=("kinect", "thermal", "projector"))
    with pytest.raises(InvalidInputError, match="PinholeCamera"):
        SarSetup(s.depth, "thermal.yaml", s.projector, s.thermal_from_depth,  # type: ignore[arg-type]
                 s.projector_from_depth)  # fmt: skip
