"""Compiled (numba) re-stitching of the profile columns (see :mod:`._radii`).

One pass per column and row: for every present camera that sees the column, the source
position is interpolated between the two bracketing inverse-radius tables, the feather
weight is its distance to the source image border (capped), the frame is sampled
bilinearly at the clamped position, and the weighted mean is written straight into the
panorama — no temporary arrays. The numpy formulation of the same steps is
:meth:`thermokit.pano._radii.RadiusTables._recompose_numpy` (used for rigs whose cameras
differ in size; the tests compare both).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def recompose_columns(
    stack: np.ndarray,
    present: np.ndarray,
    x0: np.ndarray,
    y0: np.ndarray,
    x1: np.ndarray,
    y1: np.ndarray,
    act0: np.ndarray,
    act1: np.ndarray,
    cols: np.ndarray,
    frac: np.ndarray,
    cap: float,
    round_to_int: bool,
    max_value: float,
    out: np.ndarray,
    valid: np.ndarray,
    source: np.ndarray,
    slots: np.ndarray,
) -> None:
    """Write panorama columns ``cols`` of ``out`` (H, W); ``valid`` / ``source`` (H, m).

    ``stack`` (n, h, w) frames; ``x*``, ``y*`` (n, W, H) tables at the lower / upper grid
    radius, ``act*`` (n, W) column activity; ``frac`` per column in [0, 1]; ``slots`` the
    index of each column in ``valid`` / ``source``.
    """
    n, ch, cw = stack.shape
    h = out.shape[0]
    acc = np.empty(h)
    tot = np.empty(h)
    best = np.empty(h)
    for i in range(cols.size):
        c = cols[i]
        a = frac[i]
        s = slots[i]
        acc[:] = 0.0
        tot[:] = 0.0
        best[:] = 0.0
        source[:, s] = -1
        for k in range(n):
            if not present[k] or not (act0[k, c] or act1[k, c]):
                continue
            frame = stack[k]
            xa, xb, ya, yb = x0[k, c], x1[k, c], y0[k, c], y1[k, c]
            for r in range(h):
                x = xa[r] + a * (xb[r] - xa[r])
                y = ya[r] + a * (yb[r] - ya[r])
                d = min(min(x + 0.5, cw - 0.5 - x), min(y + 0.5, ch - 0.5 - y))
                if not d > 0.0:
                    continue
                if d > cap:
                    d = cap
                xc = min(max(x, 0.0), cw - 1.0)
                yc = min(max(y, 0.0), ch - 1.0)
                ix = min(int(xc), cw - 2)
                iy = min(int(yc), ch - 2)
                fx = xc - ix
                fy = yc - iy
                top = frame[iy, ix] * (1.0 - fx) + frame[iy, ix + 1] * fx
                bottom = frame[iy + 1, ix] * (1.0 - fx) + frame[iy + 1, ix + 1] * fx
                acc[r] += d * (top * (1.0 - fy) + bottom * fy)
                tot[r] += d
                if d > best[r]:
                    best[r] = d
                    source[r, s] = k
        for r in range(h):
            if tot[r] > 0.0:
                v = acc[r] / tot[r]
                if round_to_int:
                    v = min(max(np.floor(v + 0.5), 0.0), max_value)
                out[r, c] = v
                valid[r, s] = True
            else:
                out[r, c] = 0
                valid[r, s] = False
