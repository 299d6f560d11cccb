"""Seam radius profiles from tracked people, and a ray model that follows them.

:class:`SeamRadiusProfile` turns tracked people — panorama column and horizontal distance —
into a per-column projection radius (:mod:`._radii`), smoothed in time;
:class:`ProfileRayModel` gives a localiser the rays of the panorama stitched with it.
"""

from __future__ import annotations

import math

import numpy as np

from thermokit._check import check_positive
from thermokit._errors import InvalidInputError
from thermokit.pano._radii import _SAME_INVERSE, check_radius_profile
from thermokit.pano._stitcher import Stitcher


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

    A localiser that caches rays (:class:`thermokit.localize.Localizer` does, on the
    half-pixel lattice) may cache those of :attr:`fixed` (the stitcher) and must ask
    :meth:`rays` for the columns in :attr:`varying_columns`: only there do the rays differ
    from the stitcher's.

    Parameters
    ----------
    stitcher : the :class:`~thermokit.pano.Stitcher` composing the panoramas.
    """

    def __init__(self, stitcher: object) -> None:
        if not isinstance(stitcher, Stitcher):
            raise InvalidInputError(
                f"ProfileRayModel needs a thermokit.pano.Stitcher, got {type(stitcher).__name__}"
            )
        self.stitcher = stitcher
        self.camera = stitcher.camera
        #: The ray model whose rays never change (cacheable): the stitcher's own.
        self.fixed = stitcher
        self.radius_by_column: np.ndarray | None = None
        self.source_camera: np.ndarray | None = None
        #: (W,) bool: columns whose rays differ from :attr:`fixed`'s now, or None (none do).
        self.varying_columns: np.ndarray | None = None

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
        if source_camera is not None:
            h, w = self.camera.height, self.camera.width
            src = np.asarray(source_camera)
            if src.shape != (h, w) or src.dtype != np.int8:
                raise InvalidInputError(
                    f"source_camera must be the ({h}, {w}) int8 source_camera of a panorama "
                    f"of this stitcher, got {src.shape} {src.dtype}"
                )
        self.radius_by_column = radius_by_column
        self.source_camera = None if source_camera is None else np.asarray(source_camera)
        varying = np.zeros(self.camera.width, bool)
        if radius_by_column is not None:
            r0 = self.stitcher.projection_radius_m
            base = 0.0 if r0 is None else 1.0 / r0
            with np.errstate(divide="ignore"):
                varying |= np.abs(1.0 / radius_by_column - base) > _SAME_INVERSE
        if self.source_camera is not None:
            varying |= (self.source_camera != self.stitcher.source_camera).any(axis=0)
        self.varying_columns = varying if varying.any() else None

    def rays(self, uv: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`Stitcher.rays` with the current profile."""
        return self.stitcher.rays(uv, self.radius_by_column, self.source_camera)
