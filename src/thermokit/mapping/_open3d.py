"""Open3D, imported on first use (``import thermokit`` stays light) and typed loosely.

Open3D's bundled stubs reject numpy arrays in ``core.Tensor(...)`` and ``str`` paths in its
writers, both of which work; the module is therefore handed out as ``Any``.
"""

from __future__ import annotations

import importlib
from typing import Any


def open3d() -> Any:
    """The ``open3d`` module."""
    return importlib.import_module("open3d")
