"""Sensor model: apparent temperature → 14-bit raw counts → 8-bit AGC, with timing.

Per camera (:class:`ThermalSensor`, every random draw from one seeded generator):

- **optics**: vignetting ``T' = T_housing + (T − T_housing) · (1 − v · r²)`` with ``r`` the
  distance to the image centre normalised to 1 at the corners;
- **noise**: fixed column and row pattern offsets (redrawn at each NUC, since a flat-field
  correction leaves a new residual), temporal white noise of standard deviation NETD;
- **radiometry**: linear counts ``(T − offset_c) / gain_c_per_count``, rounded and clipped to
  ``bits`` (14);
- **AGC**: a :class:`thermokit.thermal.Agc` with the camera's own percentiles and smoothing,
  so that neighbouring cameras choose different ranges;
- **timing** (:meth:`ThermalSensor.schedule`): free-running at ``frame_rate_hz`` (≈ 27 Hz)
  with a random start phase, a constant timestamp offset and timestamp jitter;
  NUC (shutter) events every few seconds during which the image is frozen for
  ``nuc_duration_s`` and frames carry ``nuc=True``; optional dropped frames (the frame
  counter advances, the frame never arrives).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.thermal import Agc, LinearRadiometry, ThermalFrame


@dataclass(frozen=True)
class SensorParams:
    """Nominal sensor characteristics (per-camera values are drawn around them).

    Parameters
    ----------
    netd_c : temporal noise σ (NETD), °C (typical 0.05 … 0.1).
    column_fpn_c, row_fpn_c : σ of the fixed column / row offsets, °C.
    vignetting : relative signal loss at the image corners (0 = none).
    housing_c : temperature of the lens housing, °C (what vignetting pulls towards).
    gain_c_per_count, offset_c : linear radiometry (°C = gain · counts + offset).
    bits : raw ADC depth (counts are clipped to 0 … 2^bits − 1).
    frame_rate_hz : nominal frame rate.
    timestamp_offset_s : σ of each camera's constant timestamp offset (latency), seconds.
    jitter_s : σ of the timestamp jitter, seconds.
    nuc_interval_s : (min, max) seconds between NUC events; None = no NUC.
    nuc_duration_s : how long the image stays frozen at a NUC.
    drop_probability : probability that a frame is dropped.
    agc_smoothing : (min, max) of the AGC range smoothing α drawn per camera.
    """

    netd_c: float = 0.07
    column_fpn_c: float = 0.08
    row_fpn_c: float = 0.04
    vignetting: float = 0.05
    housing_c: float = 25.0
    gain_c_per_count: float = 0.01
    offset_c: float = -40.0
    bits: int = 14
    frame_rate_hz: float = 27.0
    timestamp_offset_s: float = 0.002
    jitter_s: float = 0.0005
    nuc_interval_s: tuple[float, float] | None = (4.0, 9.0)
    nuc_duration_s: float = 0.5
    drop_probability: float = 0.0
    agc_smoothing: tuple[float, float] = (0.7, 0.95)

    def __post_init__(self) -> None:
        for name in ("netd_c", "column_fpn_c", "row_fpn_c", "vignetting", "jitter_s",
                     "timestamp_offset_s", "nuc_duration_s"):  # fmt: skip
            v = float(getattr(self, name))
            if not np.isfinite(v) or v < 0:
                raise InvalidInputError(f"sensor {name} must be finite and >= 0, got {v}")
        if not 0 < self.frame_rate_hz <= 1000:
            raise InvalidInputError(f"frame_rate_hz must be in (0, 1000], got {self.frame_rate_hz}")
        if not 0 <= self.drop_probability < 1:
            raise InvalidInputError(
                f"drop_probability must be in [0, 1), got {self.drop_probability}"
            )
        if not 8 <= int(self.bits) <= 16:
            raise InvalidInputError(f"bits must be in 8 … 16, got {self.bits}")
        if self.nuc_interval_s is not None:
            lo, hi = self.nuc_interval_s
            if not 0 < lo <= hi:
                raise InvalidInputError(f"nuc_interval_s must be 0 < min <= max, got {lo, hi}")


@dataclass(frozen=True)
class FrameTiming:
    """When one frame of one camera is exposed and what its header says."""

    frame_index: int
    capture_s: float  # true exposure time, world clock
    timestamp_s: float  # what the camera reports (sensor clock)
    nuc: bool
    dropped: bool


@dataclass(frozen=True)
class SensorOutput:
    """One captured frame: raw counts (a :class:`ThermalFrame`) and the 8-bit AGC image."""

    frame: ThermalFrame
    agc_u8: np.ndarray
    agc_range_counts: tuple[float, float] | None


@dataclass(eq=False)
class ThermalSensor:
    """One simulated thermal camera's electronics (stateful: FPN, NUC freeze, AGC).

    Parameters
    ----------
    camera_id : stable name (``cam0`` …).
    resolution_wh : (width, height) pixels.
    rng : the camera's random generator (its own stream: cameras are independent).
    params : nominal characteristics.
    """

    camera_id: str
    resolution_wh: tuple[int, int]
    rng: np.random.Generator
    params: SensorParams = field(default_factory=SensorParams)

    def __post_init__(self) -> None:
        p = self.params
        rng = self.rng
        w, h = self.resolution_wh
        self.radiometry = LinearRadiometry(p.gain_c_per_count, p.offset_c + rng.normal(0, 0.3))
        self.phase_s = float(rng.uniform(0, 1.0 / p.frame_rate_hz))
        self.timestamp_offset_s = float(rng.normal(0, p.timestamp_offset_s))
        low = float(rng.uniform(0.5, 2.0))
        self.agc = Agc(
            "percentile",
            low_pct=low,
            high_pct=100.0 - float(rng.uniform(0.5, 2.0)),
            smoothing=float(rng.uniform(*p.agc_smoothing)),
        )
        u = (np.arange(w) - (w - 1) / 2) / max((w - 1) / 2, 1.0)
        v = (np.arange(h) - (h - 1) / 2) / max((h - 1) / 2, 1.0)
        r2 = (u[None, :] ** 2 + v[:, None] ** 2) / 2.0
        self._vignette = (1.0 - p.vignetting * r2).astype(np.float32)
        self._draw_fpn()
        self._frozen: np.ndarray | None = None
        self._last: np.ndarray | None = None
        self._in_nuc = False

    def _draw_fpn(self) -> None:
        w, h = self.resolution_wh
        p = self.params
        col = self.rng.normal(0, p.column_fpn_c, w).astype(np.float32)
        row = self.rng.normal(0, p.row_fpn_c, h).astype(np.float32)
        self._fpn = row[:, None] + col[None, :]

    # -- timing --------------------------------------------------------------------------
    def schedule(self, start_s: float, duration_s: float) -> list[FrameTiming]:
        """Frames exposed in ``[start_s, start_s + duration_s)`` (world clock)."""
        p = self.params
        period = 1.0 / p.frame_rate_hz
        n = int(np.floor((duration_s - self.phase_s) / period)) + 1 if duration_s > 0 else 0
        n = max(n, 0)
        capture = start_s + self.phase_s + period * np.arange(n)
        stamps = capture + self.timestamp_offset_s + self.rng.normal(0, p.jitter_s, n)
        nuc = np.zeros(n, bool)
        if p.nuc_interval_s is not None:
            t = start_s + self.rng.uniform(0.25, 1.0) * p.nuc_interval_s[1]
            while t < start_s + duration_s:
                nuc |= (capture >= t) & (capture < t + p.nuc_duration_s)
                t += p.nuc_duration_s + self.rng.uniform(*p.nuc_interval_s)
        dropped = self.rng.random(n) < p.drop_probability
        return [
            FrameTiming(i, float(capture[i]), float(stamps[i]), bool(nuc[i]), bool(dropped[i]))
            for i in range(n)
        ]

    # -- exposure ------------------------------------------------------------------------
    def counts_from_temperature(self, temperature_c: np.ndarray) -> np.ndarray:
        """(H, W) float32 °C apparent → (H, W) uint16 raw counts (noise included)."""
        p = self.params
        w, h = self.resolution_wh
        if np.shape(temperature_c) != (h, w):
            raise InvalidInputError(
                f"camera {self.camera_id!r} renders (H, W) = {(h, w)}, got an image of shape "
                f"{np.shape(temperature_c)}"
            )
        hc = np.float32(p.housing_c)
        t = hc + (temperature_c - hc) * self._vignette + self._fpn
        t += self.rng.normal(0.0, p.netd_c, (h, w)).astype(np.float32)
        counts = np.rint(self.radiometry.counts_from_celsius(t))
        return np.clip(counts, 0, 2 ** int(p.bits) - 1).astype(np.uint16)

    def needs_render(self, timing: FrameTiming) -> bool:
        """False when the frame will be a frozen copy (NUC): the scene need not be rendered."""
        return not (timing.nuc and (self._in_nuc or self._last is not None))

    def capture(self, temperature_c: np.ndarray | None, timing: FrameTiming) -> SensorOutput:
        """Expose one frame and run the AGC.

        Parameters
        ----------
        temperature_c : (H, W) float32 apparent °C, or None when :meth:`needs_render` is False
        timing : the frame's entry of :meth:`schedule`

        During a NUC the image is the last frame before it (frozen); a new fixed-pattern
        residual starts after it.
        """
        if timing.nuc:
            frozen = self._frozen
            if not self._in_nuc or frozen is None:  # (_in_nuc implies a frozen frame)
                frozen = self._last if self._last is not None else self._expose(temperature_c)
                self._frozen = frozen
                self._in_nuc = True
            counts = frozen
        else:
            if self._in_nuc:
                self._draw_fpn()
                self._in_nuc = False
            counts = self._expose(temperature_c)
            self._last = counts
        frame = ThermalFrame(
            counts, self.radiometry, self.camera_id, timing.frame_index, timing.timestamp_s,
            timing.nuc,
        )  # fmt: skip
        u8 = self.agc(counts)
        return SensorOutput(frame, u8, self.agc.last_range)

    def _expose(self, temperature_c: np.ndarray | None) -> np.ndarray:
        if temperature_c is None:
            raise InvalidInputError(
                "this frame needs a rendered image (needs_render() is True): pass temperature_c"
            )
        return self.counts_from_temperature(temperature_c)
