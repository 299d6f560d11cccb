"""Parallax-aware seams: a projection radius per panorama column.

A rig camera sits a few centimetres off the rig axis, so an object at horizontal distance
``d`` is stitched without parallax only where the projection cylinder has radius ``R = d``
(elsewhere the two cameras of an overlap place it ≈ ``b·|1/d − 1/R|·f`` px apart; 4.5 px for a
person at 2 m with the default 5 m). :class:`RadiusTables` tabulates every camera's source
pixel for every panorama pixel at a grid of *inverse* radii (0 = infinity … ``1 /
min_radius_m``, step 0.1 m⁻¹; a source position is smooth in ``1/R`` and linear
interpolation on this grid is within 0.03 px of the exact projection on the PanoTherm rig);
tables are built lazily, per grid radius, the first time a profile needs them.
:meth:`RadiusTables.recompose` re-stitches only the columns whose radius differs from the
stitcher's: per column the source positions are interpolated between the two bracketing
tables, each present camera is remapped (float maps) and the feather weights (distance to
the source image border, as in the fixed tables) are renormalised over the cameras present.

:class:`thermokit.pano.SeamRadiusProfile` (in :mod:`._seams`) turns tracked people — panorama
column and horizontal distance — into such a per-column profile, smoothed in time.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import CylindricalCamera, Rig
from thermokit.pano._panorama import _cylinder_points, _source_pixels

#: Step of the inverse-radius grid, 1/m.
INVERSE_RADIUS_STEP = 0.1
#: Smallest projection radius a profile may ask for, metres (default).
MIN_RADIUS_M = 0.5
_Table = tuple[np.ndarray, np.ndarray, np.ndarray]  # x, y (n, W, H) float32; active (n, W)
_NO_PIXEL = -1e4  # a source "pixel" far outside every image (the ray does not project)
_SAME_INVERSE = 1e-4  # 1/m: columns this close to the stitcher's radius keep the fast path
_COARSE = 4  # table builds: every 4th row and column first finds the columns a camera sees


def check_radius_profile(radius_by_column: object, width: int, min_radius_m: float) -> np.ndarray:
    """Validated per-column radii (W,) → inverse radii (W,) float64 (0 = infinity).

    Raises
    ------
    InvalidInputError
        Not a (W,) array of numbers, NaN, a radius ≤ 0 or below ``min_radius_m``.
    """
    try:
        r = np.asarray(radius_by_column, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(
            "radius_by_column must be a (W,) array of radii in metres, got "
            f"{type(radius_by_column).__name__}"
        ) from None
    if r.shape != (width,):
        raise InvalidInputError(
            f"radius_by_column must have one radius per panorama column, shape ({width},), "
            f"got {r.shape}: build it with SeamRadiusProfile(stitcher) or "
            "np.full(stitcher.camera.width, radius_m)"
        )
    if np.isnan(r).any():
        bad = np.nonzero(np.isnan(r))[0]
        raise InvalidInputError(
            f"radius_by_column is NaN at {len(bad)} column(s) (first {bad[0]}): use "
            "stitcher.projection_radius_m (or np.inf) where no distance is known"
        )
    if (r <= 0).any():
        bad = np.nonzero(r <= 0)[0]
        raise InvalidInputError(
            f"radius_by_column must be > 0 m; column {bad[0]} has {r[bad[0]]:g} "
            f"({len(bad)} column(s) ≤ 0)"
        )
    if (r < min_radius_m).any():
        bad = np.nonzero(r < min_radius_m)[0]
        raise InvalidInputError(
            f"radius_by_column must be ≥ {min_radius_m:g} m (the smallest tabulated radius); "
            f"column {bad[0]} has {r[bad[0]]:g} m: clip the distances, or build the "
            "Stitcher with a smaller min_radius_m"
        )
    return 1.0 / r  # inf → 0


class RadiusTables:
    """Per-camera source pixels of the whole panorama at a grid of inverse radii (lazy).

    Parameters
    ----------
    rig, names, camera : the stitcher's rig, camera order and panorama.
    cap : feather cap in source pixels (None: no cap).
    min_radius_m : smallest radius a profile may ask for.
    """

    def __init__(
        self,
        rig: Rig,
        names: tuple[str, ...],
        camera: CylindricalCamera,
        cap: float | None,
        min_radius_m: float,
    ) -> None:
        self.rig, self.names, self.camera, self.cap = rig, names, camera, cap
        self.min_radius_m = min_radius_m
        n_steps = math.ceil(1.0 / min_radius_m / INVERSE_RADIUS_STEP - 1e-9)
        self.inverse_grid = np.arange(n_steps + 1) * INVERSE_RADIUS_STEP
        # per grid index: x, y (n, W, H) float32 raw source pixels, column-major so that a
        # set of columns is a contiguous gather (_NO_PIXEL where the ray does not project),
        # and the (n, W) columns each camera sees at that radius
        self._tables: dict[int, _Table] = {}
        self._stacks: dict[tuple[np.dtype, int, int], np.ndarray] = {}

    def table(self, j: int) -> _Table:
        """Source pixels x, y (n, W, H) float32 and column activity (n, W) at grid radius j."""
        cached = self._tables.get(j)
        if cached is not None:
            return cached
        inv = float(self.inverse_grid[j])
        radius = None if inv == 0 else 1.0 / inv
        w, h = self.camera.resolution_wh
        grid = self.camera.pixel_grid().reshape(h, w, 2)
        coarse = grid[::_COARSE, ::_COARSE].reshape(-1, 2)
        coarse_pts = _cylinder_points(self.camera, coarse, radius)
        n = len(self.names)
        xs = np.full((n, w, h), _NO_PIXEL, np.float32)
        ys = np.full((n, w, h), _NO_PIXEL, np.float32)
        active = np.zeros((n, w), bool)
        for k, name in enumerate(self.names):
            # a coarse pass finds the columns this camera may see; only those are projected
            _, ok = _source_pixels(self.rig, name, coarse_pts, radius)
            seen = ok.reshape(-1, len(range(0, w, _COARSE))).any(axis=0)
            cols = np.zeros(w, bool)
            for c in np.flatnonzero(seen) * _COARSE:
                cols[np.arange(c - _COARSE, c + _COARSE + 1) % w] = True
            cols = np.flatnonzero(cols)
            uv, ok = _source_pixels(
                self.rig, name, _cylinder_points(self.camera, grid[:, cols].reshape(-1, 2), radius),
                radius,
            )  # fmt: skip
            uv = np.where(np.isfinite(uv), uv, _NO_PIXEL)
            xs[k, cols] = uv[:, 0].reshape(h, len(cols)).T
            ys[k, cols] = uv[:, 1].reshape(h, len(cols)).T
            active[k, cols] = ok.reshape(h, len(cols)).any(axis=0)
        self._tables[j] = (xs, ys, active)
        return xs, ys, active

    def _bracket(
        self, inverse_by_column: np.ndarray, columns: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray, _Table, _Table]]:
        """Columns grouped by their bracketing pair of grid tables: (slots, frac, lo, hi)."""
        pos = inverse_by_column[columns] / INVERSE_RADIUS_STEP
        j0 = np.clip(np.floor(pos).astype(np.int64), 0, len(self.inverse_grid) - 2)
        frac = pos - j0
        groups = []
        for j in np.unique(j0):
            slots = np.nonzero(j0 == j)[0]
            groups.append((slots, frac[slots], self.table(int(j)), self.table(int(j) + 1)))
        return groups

    def recompose(
        self,
        images: list[np.ndarray | None],
        out: np.ndarray,
        inverse_by_column: np.ndarray,
        columns: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Re-stitch ``columns`` of ``out`` in place at their inverse radii.

        ``images`` in rig order (None = missing); ``inverse_by_column`` (W,) 1/m. Compiled
        (:func:`._kernels.recompose_columns`) when the present frames share one size, else
        :meth:`_recompose_numpy`.

        Returns
        -------
        valid : (H, m) bool, some present camera sees the pixel at its column's radius
        source : (H, m) int8, the camera with the largest weight there (−1: none)
        """
        from thermokit.pano._kernels import recompose_columns  # numba: only when profiled

        here = [img for img in images if img is not None]
        if len({img.shape for img in here}) != 1:
            return self._recompose_numpy(images, out, inverse_by_column, columns)
        ch, cw = here[0].shape
        key = (here[0].dtype, ch, cw)
        stack = self._stacks.get(key)
        if stack is None:
            stack = self._stacks[key] = np.zeros((len(images), ch, cw), here[0].dtype)
        present = np.zeros(len(images), bool)
        for k, img in enumerate(images):
            if img is not None:
                stack[k] = img
                present[k] = True
        m, h = len(columns), out.shape[0]
        valid = np.empty((h, m), bool)
        source = np.empty((h, m), np.int8)
        integer = out.dtype.kind in "ui"
        top = float(np.iinfo(out.dtype).max) if integer else 0.0
        cap = np.inf if self.cap is None else float(self.cap)
        for slots, frac, (x0, y0, a0), (x1, y1, a1) in self._bracket(inverse_by_column, columns):
            recompose_columns(
                stack, present, x0, y0, x1, y1, a0, a1, columns[slots], frac, cap,
                integer, top, out, valid, source, slots,
            )  # fmt: skip
        return valid, source

    def _recompose_numpy(
        self,
        images: list[np.ndarray | None],
        out: np.ndarray,
        inverse_by_column: np.ndarray,
        columns: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`recompose`, in numpy and ``cv2.remap`` (any mix of frame sizes).

        Works on the columns transposed ((m, H): each column a contiguous row) and writes
        back once.

        Returns
        -------
        valid : (H, m) bool, some present camera sees the pixel at its column's radius
        source : (H, m) int8, the camera with the largest weight there (−1: none)
        """
        inv = inverse_by_column[columns]
        pos = inv / INVERSE_RADIUS_STEP
        j0 = np.clip(np.floor(pos).astype(np.int64), 0, len(self.inverse_grid) - 2)
        frac = (pos - j0).astype(np.float32)[:, None]
        m, h = len(columns), out.shape[0]
        groups: list[tuple[slice | np.ndarray, np.ndarray, _Table, _Table]] = []
        for j in np.unique(j0):
            sel = np.nonzero(j0 == j)[0] if len(groups) or j0[0] != j0[-1] else slice(None)
            groups.append((sel, columns[sel], self.table(int(j)), self.table(int(j) + 1)))
        acc = np.zeros((m, h), np.float32)
        total = np.zeros((m, h), np.float32)
        best = np.zeros((m, h), np.float32)
        source = np.full((m, h), -1, np.int8)
        x = np.empty((m, h), np.float32)
        y = np.empty((m, h), np.float32)
        for k, img in enumerate(images):
            if img is None or not any(
                t0[2][k, cols].any() or t1[2][k, cols].any() for _, cols, t0, t1 in groups
            ):
                continue
            for sel, cols, (x0, y0, _), (x1, y1, _) in groups:
                a = frac[sel]
                x[sel] = x0[k, cols] + a * (x1[k, cols] - x0[k, cols])
                y[sel] = y0[k, cols] + a * (y1[k, cols] - y0[k, cols])
            ch, cw = img.shape
            # feather weight: distance to the source image border (0 outside)
            d = np.minimum(np.minimum(x, cw - 1.0 - x), np.minimum(y, ch - 1.0 - y))
            d += 0.5
            np.maximum(d, 0.0, out=d)
            if self.cap is not None:
                np.minimum(d, self.cap, out=d)
            np.clip(x, 0.0, cw - 1.0, out=x)
            np.clip(y, 0.0, ch - 1.0, out=y)
            src = img if img.dtype != np.uint16 else img.astype(np.float32)
            sample = cv2.remap(src, x, y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            acc += d * sample
            total += d
            better = d > best
            source[better] = k
            np.maximum(best, d, out=best)
        with np.errstate(divide="ignore", invalid="ignore"):
            val = np.where(total > 0, acc / total, 0.0)
        if out.dtype.kind in "ui":
            val = np.clip(np.rint(val), 0, np.iinfo(out.dtype).max)
        out[:, columns] = val.T.astype(out.dtype)
        return (total > 0).T, source.T
