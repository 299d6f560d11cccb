"""What the calibration benchmarks share.

The board kinds, the cached simulated recordings, result file names and merging.

``bench_calib_intrinsics``, ``bench_calib_rig`` and ``bench_calib_detect`` import it; it
imports none of them (no import circle between the benchmarks).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from benchmarks._common import RESULTS
from thermokit.io import Recording
from thermokit.sim import DEFAULT_BOARD, RENDER_MODEL_VERSION, simulate

#: Views per camera of the simulated calibration recordings.
VIEWS = 25
#: One board per kind, sized for the PanoTherm camera at the scenario's 0.5 … 2 m.
BOARDS = {
    "acircles": DEFAULT_BOARD,
    "circles": "circles:5x6:50mm",
    "chess": "chess:9x6:30mm",
    "chess_large": "chess:5x4:50mm",  # squares resolved in the rig's overlaps (docstring)
    "mask": "mask:6x4:40mm",
}


def result_name(name: str, placement: str) -> str:
    """The results file of a benchmark run on ``placement`` views (the default keeps ``name``)."""
    return name if placement == "edges" else f"{name}_{placement}"


def simulated_recording(
    cache: Path, seed: int, board: str = DEFAULT_BOARD, placement: str = "edges"
) -> Recording:
    """The calibration recording of ``seed``, simulated into ``cache`` unless present.

    The folder name carries the renderer's model version, so an older render is not reused.
    """
    name = f"calibration_{board.replace(':', '_')}_v{VIEWS}_{placement}"
    folder = cache / f"{name}_r{RENDER_MODEL_VERSION}_s{seed}"
    if not (folder / "frames.csv").is_file() or not (folder / "groundtruth").is_dir():
        t0 = time.perf_counter()
        simulate("calibration", folder, seed=seed, board=board, views=VIEWS,
                 placement=placement, overwrite=True)  # fmt: skip
        print(f"  simulated seed {seed} in {time.perf_counter() - t0:.0f} s -> {folder}")
    return Recording.open(folder)


def merged_boards(name: str, results: dict[str, Any]) -> dict[str, Any]:
    """Merge this run's boards into those already in ``results/<name>.json``.

    A run with ``--boards chess`` updates the chess entry and keeps the others.
    """
    path = RESULTS / f"{name}.json"
    try:
        old = json.loads(path.read_text()).get("boards", {})
    except (OSError, ValueError):
        old = {}
    return {**(old if isinstance(old, dict) else {}), **results}
