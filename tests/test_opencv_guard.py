"""Exactly one OpenCV distribution (opencv-contrib-python-headless) with its contrib modules.

``trackeval``, ``supervision`` and ``trackers`` each require ``opencv-python``; installing it
next to the contrib build overwrites cv2's files and contrib modules vanish (CONTRIBUTING.md).
"""

from __future__ import annotations

import importlib
import importlib.metadata


def test_contrib_modules_import() -> None:
    structured_light = importlib.import_module("cv2.structured_light")
    aruco = importlib.import_module("cv2.aruco")
    assert hasattr(structured_light, "GrayCodePattern")
    assert hasattr(aruco, "getPredefinedDictionary")


def test_only_the_contrib_headless_distribution_is_installed() -> None:
    names = {
        (dist.metadata["Name"] or "").lower().replace("_", "-")
        for dist in importlib.metadata.distributions()
    }
    opencv = {n for n in names if n.startswith("opencv")}
    assert opencv == {"opencv-contrib-python-headless"}, (
        f"found {sorted(opencv)}: reinstall with `pip install --no-deps` for packages that "
        "pull opencv-python (trackeval, supervision, trackers)"
    )
