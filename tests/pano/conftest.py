"""Shared, module-expensive objects of the panorama tests (built once per session)."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit.pano import Stitcher
from thermokit.sim import panotherm_rig


@pytest.fixture(scope="session")
def rig():
    """The PanoTherm rig with seeded mounting errors (ground truth)."""
    return panotherm_rig(np.random.default_rng(20261212))


@pytest.fixture(scope="session")
def stitcher(rig):
    return Stitcher(rig)
