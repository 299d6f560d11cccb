"""The ``Examples:`` sections of the main public entry points run as tests.

Each listed module's docstrings are collected with :mod:`doctest` and run as one test case,
so ``pytest -n 2`` spreads them like any other test and ``testpaths = ["tests"]`` stays as it
is. A module listed here must keep at least one example: an Examples section that silently
disappears (renamed function, a docstring rewritten without it) fails the test.

To add one: write an ``Examples`` section (numpy docstring style, ``>>>`` lines) that runs in
a few seconds and prints only deterministic values (rounded floats, shapes, booleans), then
add the module below. See ``CONTRIBUTING.md``, "Docstrings".
"""

from __future__ import annotations

import doctest
import importlib
import io

import pytest

#: Modules whose docstrings hold runnable examples (the entry points a new user meets first).
MODULES = (
    "thermokit.camera._io",  # load / save
    "thermokit.camera._pinhole",  # PinholeCamera.project / unproject
    "thermokit.calib._intrinsics",  # calibrate_intrinsics on drawn board views
    "thermokit.calib._dejitter",  # dejitter_timestamps: the convex-hull line
    "thermokit.calib._ground_detect",  # find_targets: a hot disc
    "thermokit.pano._stitcher",  # Stitcher
    "thermokit.detect._hotspot",  # HotSpotDetector
    "thermokit.track._bytetrack",  # ByteTrack across the panorama seam
    "thermokit.io._recording",  # Recording: write, read, frame sets
    "thermokit.rules._monitor",  # ZoneMonitor: enter / leave events
    "thermokit.apps.panotherm.demo._evaluate",  # score_zone_alerts
    "thermokit.mapping._poses",  # interpolate_poses (spline on SE(3))
)

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    tests = [t for t in doctest.DocTestFinder().find(module) if t.examples]
    assert tests, f"{name} lists no docstring examples any more: restore them or drop it here"
    out = io.StringIO()
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    for test in tests:
        runner.run(test, out=out.write)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, out.getvalue()
