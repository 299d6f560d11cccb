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

:class:`SeamRadiusProfile` turns tracked people — panorama column and horizontal distance —
into such a per-column profile, smoothed in time.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from thermokit._check import check_positive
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
        pts = _cylinder_points(self.camera, self.camera.pixel_grid(), radius)
        n = len(self.names)
        xs = np.empty((n, w, h), np.float32)
        ys = np.empty((n, w, h), np.float32)
        active = np.zeros((n, w), bool)
        for k, name in enumerate(self.names):
            uv, ok = _source_pixels(self.rig, name, pts, radius)
            uv = np.where(np.isfinite(uv), uv, _NO_PIXEL)
            xs[k] = uv[:, 0].reshape(h, w).T
            ys[k] = uv[:, 1].reshape(h, w).T
            active[k] = ok.reshape(h, w).any(axis=0)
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


class SeamRadiusProfile:
    """Per-column projection radius from tracked people, smoothed in time.

    In the columns a person covers (their angular width, ``person_width_m`` at their
    distance) the radius is their horizontal distance from the rig axis; it returns to the
    stitcher's radius over ``ramp_px`` columns on either side (linearly in 1/R, so the image
    is stretched smoothly, never cut). Where people overlap the nearest wins (it occludes
    the others). With ``overlaps_only`` (default) only people whose columns reach an overlap
    strip change the profile: elsewhere a single camera sees them and the geometry stays the
    stitcher's. The profile (in 1/R) follows the per-frame target with an exponential
    smoothing of time constant ``time_constant_s`` (timestamps from :meth:`update`), so a
    distance that jumps between frames does not make the seam flicker.

    Parameters
    ----------
    stitcher : the :class:`~thermokit.pano.Stitcher` whose panorama the profile is for.
    person_width_m : width of the plateau at the person's distance, metres (default 0.8: a
        person's shoulders plus margin for box jitter).
    ramp_px : columns over which the radius returns to the stitcher's.
    time_constant_s : smoothing time constant, seconds (0 = no smoothing).
    overlaps_only : ignore people whose columns do not reach an overlap strip.

    Examples
    --------
    A person 2 m away at the centre of the first overlap strip:

    >>> import numpy as np
    >>> from thermokit.pano import SeamRadiusProfile, Stitcher
    >>> from thermokit.sim import panotherm_rig
    >>> stitcher = Stitcher(panotherm_rig())
    >>> profile = SeamRadiusProfile(stitcher)
    >>> u = float(np.mean(stitcher.overlap_columns()[0]))
    >>> radius = profile.update([u], [2.0], timestamp_s=0.0)
    >>> radius.shape, float(radius[int(u)]), float(radius[int(u) + 200])
    ((776,), 2.0, 5.0)
    >>> pano = stitcher.compose(
    ...     {n: np.full((240, 320), 20.0, np.float32) for n in stitcher.names},
    ...     radius_by_column=radius,
    ... )
    """

    def __init__(
        self,
        stitcher: object,
        *,
        person_width_m: float = 0.8,
        ramp_px: float = 16.0,
        time_constant_s: float = 0.1,
        overlaps_only: bool = True,
    ) -> None:
        from thermokit.pano._stitcher import Stitcher

        if not isinstance(stitcher, Stitcher):
            raise InvalidInputError(
                f"SeamRadiusProfile needs a thermokit.pano.Stitcher, got {type(stitcher).__name__}"
            )
        self.camera = stitcher.camera
        r0 = stitcher.projection_radius_m
        self.default_radius_m = math.inf if r0 is None else float(r0)
        self.min_radius_m = stitcher.min_radius_m
        self.person_width_m = check_positive(person_width_m, "person_width_m")
        if not (math.isfinite(ramp_px) and ramp_px >= 0):
            raise InvalidInputError(f"ramp_px must be a finite number ≥ 0, got {ramp_px}")
        self.ramp_px = float(ramp_px)
        if not (math.isfinite(time_constant_s) and time_constant_s >= 0):
            raise InvalidInputError(
                f"time_constant_s must be a finite number ≥ 0, got {time_constant_s}"
            )
        self.time_constant_s = float(time_constant_s)
        w = self.camera.width
        self._overlap = np.zeros(w, bool)
        for c0, c1 in stitcher.overlap_columns():
            self._overlap[c0:c1] = True
        self.overlaps_only = bool(overlaps_only)
        self._base = 1.0 / self.default_radius_m
        self._inverse = np.full(w, self._base)
        self._t: float | None = None

    @property
    def radius_by_column(self) -> np.ndarray:
        """The current profile, (W,) float64 metres (inf = infinity)."""
        with np.errstate(divide="ignore"):
            return 1.0 / self._inverse

    def reset(self) -> None:
        """Forget the history (a new recording): the next update is taken as is."""
        self._inverse[:] = self._base
        self._t = None

    def target(self, columns: object, distances_m: object) -> np.ndarray:
        """The unsmoothed profile for people at ``columns`` and ``distances_m``: (W,) 1/m.

        Parameters
        ----------
        columns : (N,) panorama columns of the people (box centre; any value, cyclic).
        distances_m : (N,) horizontal distances from the rig axis, metres (> 0; clipped to
            the stitcher's ``min_radius_m``). NaN entries (distance unknown) are skipped.

        Raises
        ------
        InvalidInputError
            Lengths differ, a non-finite column, or a distance ≤ 0.
        """
        u = np.atleast_1d(np.asarray(columns, dtype=np.float64))
        d = np.atleast_1d(np.asarray(distances_m, dtype=np.float64))
        if u.ndim != 1 or u.shape != d.shape:
            raise InvalidInputError(
                f"columns and distances_m must be two (N,) arrays of the same length, got "
                f"{u.shape} and {d.shape}"
            )
        if not np.isfinite(u).all():
            raise InvalidInputError("columns must be finite panorama columns")
        known = ~np.isnan(d)
        if (d[known] <= 0).any():
            raise InvalidInputError(
                f"distances_m must be > 0 m (NaN = unknown), got {d[known].min():g}"
            )
        u, d = u[known], np.maximum(d[known], self.min_radius_m)
        w = self.camera.width
        cols = np.arange(w, dtype=np.float64)
        best_w = np.zeros(w)
        best_inv = np.full(w, self._base)
        for ui, di in sorted(zip(u, d, strict=True), key=lambda p: -p[1]):  # nearest last
            half = 0.5 * self.person_width_m / di * self.camera.focal_px
            off = np.abs(self.camera.cyclic_du(np.full(w, ui), cols))
            if self.ramp_px > 0:
                wt = np.clip(1.0 - (off - half) / self.ramp_px, 0.0, 1.0)
            else:
                wt = (off <= half).astype(np.float64)
            reach = wt > 0
            if self.overlaps_only and not (reach & self._overlap).any():
                continue
            take = wt >= best_w  # ties: the nearer person (processed later) wins
            best_w = np.where(take, wt, best_w)
            best_inv = np.where(take, self._base + wt * (1.0 / di - self._base), best_inv)
        return best_inv

    def update(self, columns: object, distances_m: object, timestamp_s: float) -> np.ndarray:
        """Fold one frame set's people into the profile; returns :attr:`radius_by_column`.

        Parameters
        ----------
        columns, distances_m : as :meth:`target` (empty arrays: nobody; the profile relaxes
            to the stitcher's radius).
        timestamp_s : the frame set's time, seconds. The first update, or one earlier than
            the previous, takes the target as is.

        Returns
        -------
        (W,) float64 radii, metres — pass as ``Stitcher.compose(..., radius_by_column=…)``
        and ``Stitcher.rays(..., radius_by_column=…)``.
        """
        t = float(timestamp_s)
        if not math.isfinite(t):
            raise InvalidInputError(f"timestamp_s must be finite, got {timestamp_s}")
        target = self.target(columns, distances_m)
        if self._t is None or t < self._t or self.time_constant_s == 0:
            self._inverse = target
        else:
            a = 1.0 - math.exp(-(t - self._t) / self.time_constant_s)
            self._inverse = self._inverse + a * (target - self._inverse)
        self._t = t
        return self.radius_by_column


class ProfileRayModel:
    """A ray model (``camera`` + ``rays(uv)``) that follows the latest profiled panorama.

    Give it to :class:`thermokit.localize.Localizer` as ``ray_model`` and call :meth:`use`
    with each panorama's profile before localising its boxes, so the rays are those the
    panorama was stitched with (:meth:`Stitcher.rays` with ``radius_by_column`` and the
    panorama's ``source_camera``). Until :meth:`use` is called it is the stitcher's rays.

    Parameters
    ----------
    stitcher : the :class:`~thermokit.pano.Stitcher` composing the panoramas.
    """

    def __init__(self, stitcher: object) -> None:
        from thermokit.pano._stitcher import Stitcher

        if not isinstance(stitcher, Stitcher):
            raise InvalidInputError(
                f"ProfileRayModel needs a thermokit.pano.Stitcher, got {type(stitcher).__name__}"
            )
        self.stitcher = stitcher
        self.camera = stitcher.camera
        self.radius_by_column: np.ndarray | None = None
        self.source_camera: np.ndarray | None = None

    def use(self, radius_by_column: object, source_camera: object = None) -> None:
        """Rays from now on follow this profile (None: the stitcher's radius).

        ``source_camera``: the profiled panorama's ``source_camera`` (default the
        stitcher's).

        Raises
        ------
        InvalidInputError
            A bad profile (see ``Stitcher.compose``) or source map.
        """
        if radius_by_column is not None:
            check_radius_profile(radius_by_column, self.camera.width, self.stitcher.min_radius_m)
            radius_by_column = np.asarray(radius_by_column, dtype=np.float64)
        self.stitcher.rays(np.zeros((1, 2)), radius_by_column, source_camera)  # validates
        self.radius_by_column = radius_by_column
        self.source_camera = None if source_camera is None else np.asarray(source_camera)

    def rays(self, uv: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`Stitcher.rays` with the current profile."""
        return self.stitcher.rays(uv, self.radius_by_column, self.source_camera)
