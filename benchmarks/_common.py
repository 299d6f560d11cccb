"""Shared benchmark plumbing: timing (warm-up, ≥ 5 runs, median), machine facts, JSON output."""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> dict[str, Any]:
    """What the figures were measured on (ratios matter; absolute times are noisy here)."""
    import cv2
    import numpy

    return {
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "opencv": cv2.__version__,
    }


def median_time_s(
    fn: Callable[[], object], *, runs: int = 7, warmup: int = 2, inner: int = 1
) -> float:
    """Median wall time of one call of ``fn`` over ``runs`` runs of ``inner`` calls each."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(runs, 5)):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times)


def write_result(name: str, payload: dict[str, Any]) -> Path:
    """Write ``benchmarks/results/<name>.json`` with the machine facts added; return the path."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / f"{name}.json"
    doc = {"benchmark": name, "machine": machine(), **payload}
    out.write_text(json.dumps(doc, indent=2, default=float) + "\n")
    print(f"wrote {out.relative_to(RESULTS.parent.parent)} (cores: {doc['machine']['cores']})")
    return out
