"""Ego-motion for PanoTherm: how much the vehicle turned between two frame sets.

When the vehicle turns by Δψ, everything static moves by ``Δψ · W / 2π`` columns in the 360°
panorama (cyclically) and rotates by −Δψ about the vehicle in metres. :class:`EgoMotion`
gives Δψ per frame set from the vehicle's yaw rate (``vehicle.csv``, CAN / IMU,
:class:`thermokit.io.VehicleSignals`) when a source has it, else from the panorama itself
(:class:`PanoramaShift`: its global cyclic horizontal shift, measured on the background with
the people masked out); the pipeline moves the tracker's predictions and the ground filter's
states by it before tracking.
"""

from __future__ import annotations

import math

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.camera import CylindricalCamera
from thermokit.io import VehicleSignals

#: ``ego_motion`` settings: vehicle signals when given, else the panorama (``auto``); only
#: the vehicle signals (``vehicle``); only the panorama (``panorama``); none (``off``).
EGO_MOTION_MODES = ("auto", "vehicle", "panorama", "off")


class PanoramaShift:
    """The global cyclic horizontal shift between consecutive panoramas, in columns.

    Phase correlation along x (the FFT is cyclic, like the panorama) of the horizontal
    temperature gradients in a band of rows from the top of the panorama to a little below
    the horizon (far background: buildings, trees, skyline — their columns move with the
    vehicle's yaw, hardly with its translation), summed over the rows. Pixels outside
    ``mask`` (no camera, the car body, a camera in NUC) and inside the excluded boxes (the
    people, grown by half their width) carry no gradient; gradients are clipped to
    ``clip_c`` so that a warm object nobody detected does not dominate.

    Parameters
    ----------
    camera : the panorama's :class:`~thermokit.camera.CylindricalCamera`.
    rows_below_horizon : the band ends this many rows below the horizon row ``cy``.
    max_shift_px : largest shift searched, columns per frame set (|Δψ| ≤ ``max_shift_px ·
        2π / W``: 24 columns of a 776-column panorama are 11° per frame set, 300°/s at 27 Hz).
    clip_c : gradients are clipped to ± this, °C per column.
    min_peak_ratio : the correlation peak must exceed the largest value farther than 2
        columns from it by this factor; weaker peaks (no texture, a frozen frame) give NaN.
    whitening : 0 = plain cross-correlation of the gradients (default), 1 = phase
        correlation (every frequency weighted alike). Phase correlation locks on what is
        fixed to the rig — fixed-pattern noise, vignetting steps at the seams — and read
        0 columns in turns; the defaults (band down to 40 rows below the horizon, clip 2 °C,
        no whitening) were chosen on a simulated turning drive (seed 4), where the error in
        turns was 0.13 px per frame set (median; p95 0.34 px) against 1.8 px with phase
        correlation.

    Examples
    --------
    A textured panorama shifted by 3 columns:

    >>> import numpy as np
    >>> from thermokit.camera import CylindricalCamera
    >>> cam = CylindricalCamera((400, 60), cy=20.0)
    >>> rng = np.random.default_rng(0)
    >>> img = rng.normal(10, 3, (60, 400)).astype(np.float32)
    >>> est = PanoramaShift(cam)
    >>> est.update(img), round(est.update(np.roll(img, 3, axis=1)), 2)
    (nan, 3.0)
    """

    def __init__(
        self,
        camera: CylindricalCamera,
        *,
        rows_below_horizon: int = 40,
        max_shift_px: float = 24.0,
        clip_c: float = 2.0,
        min_peak_ratio: float = 1.5,
        whitening: float = 0.0,
    ) -> None:
        if not isinstance(camera, CylindricalCamera):
            raise InvalidInputError(
                f"PanoramaShift needs the panorama's CylindricalCamera, got {type(camera).__name__}"
            )
        self.camera = camera
        h = camera.height
        self._r1 = int(np.clip(round(camera.cy) + int(rows_below_horizon), 1, h))
        if not (math.isfinite(max_shift_px) and 0 < max_shift_px < camera.width / 2):
            raise InvalidInputError(
                f"max_shift_px must be in (0, W/2 = {camera.width / 2:g}), got {max_shift_px}"
            )
        self.max_shift_px = float(max_shift_px)
        if not (math.isfinite(clip_c) and clip_c > 0):
            raise InvalidInputError(f"clip_c must be > 0 °C per column, got {clip_c}")
        self.clip_c = float(clip_c)
        if not (math.isfinite(min_peak_ratio) and min_peak_ratio >= 1):
            raise InvalidInputError(f"min_peak_ratio must be ≥ 1, got {min_peak_ratio}")
        self.min_peak_ratio = float(min_peak_ratio)
        if not (math.isfinite(whitening) and 0 <= whitening <= 1):
            raise InvalidInputError(f"whitening must be in [0, 1], got {whitening}")
        self.whitening = float(whitening)
        self._previous: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the previous panorama (the next update returns NaN)."""
        self._previous = None

    def _spectrum(
        self, image: np.ndarray, mask: np.ndarray | None, exclude_xyxy: np.ndarray | None
    ) -> np.ndarray:
        band = np.asarray(image[: self._r1], dtype=np.float32)
        grad = np.roll(band, -1, axis=1) - band
        usable = np.isfinite(grad)
        if mask is not None:
            m = mask[: self._r1]
            usable &= m & np.roll(m, -1, axis=1)
        if exclude_xyxy is not None and len(exclude_xyxy):
            w = self.camera.width
            cols = np.ones(w, bool)
            for x1, _, x2, _ in np.asarray(exclude_xyxy, dtype=np.float64):
                pad = 0.5 * (x2 - x1) + 1.0
                c = np.arange(math.floor(x1 - pad), math.ceil(x2 + pad) + 1) % w
                cols[c] = False
            usable &= cols[None, :]
        grad = np.where(usable, np.clip(grad, -self.clip_c, self.clip_c), 0.0)
        grad -= grad.mean(axis=1, keepdims=True)
        return np.fft.rfft(grad, axis=1)

    def update(
        self,
        image: np.ndarray,
        mask: np.ndarray | None = None,
        exclude_xyxy: np.ndarray | None = None,
    ) -> float:
        """Shift of ``image`` against the previous call's, columns (+ = content moved to +u).

        Parameters
        ----------
        image : (H, W) float panorama (°C or counts).
        mask : (H, W) bool, optional — pixels that show the scene (default: all).
        exclude_xyxy : (N, 4) boxes, optional — moving objects (people) to leave out.

        Returns
        -------
        float — NaN for the first call and when the correlation has no clear peak.
        """
        h, w = self.camera.height, self.camera.width
        if getattr(image, "shape", None) != (h, w):
            raise InvalidInputError(
                f"image must be the ({h}, {w}) panorama, got {getattr(image, 'shape', None)}"
            )
        spec = self._spectrum(image, mask, exclude_xyxy)
        prev, self._previous = self._previous, spec
        if prev is None:
            return math.nan
        cross = (spec * np.conj(prev)).sum(axis=0)
        mag = np.abs(cross)
        if not mag.max(initial=0.0) > 0:
            return math.nan
        corr = np.fft.irfft(cross / (mag + 1e-3 * mag.max()) ** self.whitening, n=w)
        shifts = np.arange(w)
        shifts = np.where(shifts > w // 2, shifts - w, shifts)
        inside = np.abs(shifts) <= self.max_shift_px
        k = int(np.flatnonzero(inside)[np.argmax(corr[inside])])
        peak = corr[k]
        far = inside & (np.abs(((shifts - shifts[k]) + w // 2) % w - w // 2) > 2)
        rest = corr[far].max(initial=0.0)
        if not peak > 0 or (rest > 0 and peak < self.min_peak_ratio * rest):
            return math.nan
        a, b, c = corr[(k - 1) % w], peak, corr[(k + 1) % w]
        den = a - 2 * b + c
        frac = 0.5 * (a - c) / den if den < 0 else 0.0
        return float(shifts[k] + np.clip(frac, -0.5, 0.5))


class EgoMotion:
    """The vehicle's yaw change per frame set: from its yaw rate, else from the panorama.

    Parameters
    ----------
    mode : one of :data:`EGO_MOTION_MODES`.
    camera : the panorama's camera.
    vehicle_from_rig : (4, 4) registration (its z axis decides the sign of the shift).
    signals : the vehicle's yaw rate over time (``vehicle.csv``), optional.

    Raises
    ------
    ThermokitError
        ``mode="vehicle"`` without ``signals``.
    InvalidInputError
        An unknown mode.
    """

    def __init__(
        self,
        mode: str,
        camera: CylindricalCamera,
        vehicle_from_rig: np.ndarray,
        signals: VehicleSignals | None = None,
    ) -> None:
        if mode not in EGO_MOTION_MODES:
            raise InvalidInputError(
                f"unknown ego_motion {mode!r}: choose one of {', '.join(EGO_MOTION_MODES)}"
            )
        if signals is not None and not isinstance(signals, VehicleSignals):
            raise InvalidInputError(
                f"vehicle_signals must be thermokit.io.VehicleSignals (read_vehicle_signals), "
                f"got {type(signals).__name__}"
            )
        if mode == "vehicle" and signals is None:
            raise ThermokitError(
                "ego_motion: vehicle needs the vehicle's yaw rate: put vehicle.csv "
                "(time_s,yaw_rate_rad_s,speed_mps; docs/recording-format.md) in the recording "
                "or pass vehicle_signals=, or use ego_motion: auto / panorama"
            )
        self.mode = mode
        self.camera = camera
        self.signals = signals if mode in ("auto", "vehicle") else None
        # +Δψ (left turn) moves static content to +u when the rig's z axis points up
        self._columns_per_rad = np.sign(vehicle_from_rig[2, 2]) * camera.width / (2 * np.pi)
        self.shift = PanoramaShift(camera) if mode in ("auto", "panorama") else None
        self._time: float | None = None
        #: frame sets whose yaw came from each source
        self.counts = {"vehicle": 0, "panorama": 0, "none": 0}

    def reset(self) -> None:
        self._time = None
        if self.shift is not None:
            self.shift.reset()

    def columns_from_yaw(self, yaw_rad: float) -> float:
        """The panorama shift (columns, + = toward +u) of static content for a yaw change."""
        return float(yaw_rad * self._columns_per_rad)

    def update(
        self,
        time_s: float,
        image: np.ndarray,
        mask: np.ndarray | None = None,
        exclude_xyxy: np.ndarray | None = None,
    ) -> tuple[float, str]:
        """The yaw change since the previous frame set, radians (+ = left), and its source.

        Source ``"vehicle"`` (the yaw rate integrated between the two timestamps),
        ``"panorama"`` (:class:`PanoramaShift`) or ``"none"`` (yaw 0: the first frame set,
        ``off``, or no clear estimate).
        """
        prev, self._time = self._time, float(time_s)
        if self.mode == "off":
            return 0.0, "none"
        use_signals = (
            self.signals is not None
            and prev is not None
            and (self.mode == "vehicle" or self.signals.covers(prev, time_s))
        )
        if self.shift is not None and not use_signals:
            du = self.shift.update(image, mask, exclude_xyxy)
        elif self.shift is not None:
            self.shift.reset()  # a later fall-back must not compare with a stale panorama
            du = math.nan
        else:
            du = math.nan
        if prev is None:
            self.counts["none"] += 1
            return 0.0, "none"
        if use_signals:
            self.counts["vehicle"] += 1
            return self.signals.yaw_change_rad(prev, time_s), "vehicle"  # type: ignore[union-attr]
        if math.isfinite(du):
            self.counts["panorama"] += 1
            return float(du / self._columns_per_rad), "panorama"
        self.counts["none"] += 1
        return 0.0, "none"
