"""One small simulated projector-calibration session, written once per test process."""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

from thermokit.sim import Workcell
from thermokit.sim._workcell_calibration import write_projector_calibration

#: colour camera at 25 % (320 × 256), 4 board poses: small enough for the default suite
SEED, RGB_SCALE, POSES = 11, 0.25, 4


@functools.cache
def session_root(seed: int = SEED, rgb_scale: float = RGB_SCALE, poses: int = POSES) -> Path:
    """A folder holding ``projector_calibration/`` (as ``thermokit sim workcell`` writes it).

    Its ``groundtruth/`` also holds the workcell's calibration truth (cameras, rig).
    """
    root = Path(tempfile.mkdtemp(prefix="tk_projector_"))
    atexit.register(shutil.rmtree, root, True)
    cell = Workcell(seed, rgb_scale)
    write_projector_calibration(cell, root / "projector_calibration", poses)
    return root


def workcell(seed: int = SEED, rgb_scale: float = RGB_SCALE) -> Workcell:
    return Workcell(seed, rgb_scale)
