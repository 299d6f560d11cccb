"""Radiometry: raw sensor counts <-> temperature in °C, each model with its exact inverse.

Every model has the same interface (:class:`Radiometry`):

- ``celsius_from_counts(counts) -> float32 °C``
- ``counts_from_celsius(temperature_c) -> float64 counts`` (the caller rounds / clips to
  uint16 when it wants integer counts)
- ``to_dict()`` for YAML; :func:`radiometry_from_dict` reads it back (``kind`` key).

Both conversions are vectorised: any array shape in, the same shape out. Values outside a
model's domain raise :class:`~thermokit.InvalidInputError` naming the valid range; nothing
is turned into NaN silently. Kelvin appears only inside this module (``_k``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from thermokit._errors import InvalidInputError

ZERO_C_IN_K = 273.15


@runtime_checkable
class Radiometry(Protocol):
    """What every radiometric model provides (see the module docstring)."""

    def celsius_from_counts(self, counts: object) -> np.ndarray: ...

    def counts_from_celsius(self, temperature_c: object) -> np.ndarray: ...

    def to_dict(self) -> dict[str, Any]: ...


def _as_values(value: object, name: str) -> np.ndarray:
    """Any-shape finite real array as float64 (the one check at each public conversion)."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "uif":
        raise InvalidInputError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InvalidInputError(
            f"{name} contains {bad} non-finite value(s) (NaN or inf): mask them before converting"
        )
    return arr


def _check_range(
    values: np.ndarray, name: str, lo: float, hi: float, what: str, *, closed_lo: bool = False
) -> None:
    """Raise if any value lies outside the open interval (lo, hi) (``[lo, hi)`` if closed_lo)."""
    below = values < lo if closed_lo else values <= lo
    bad = below | (values >= hi)
    if np.any(bad):
        n_bad = int(np.count_nonzero(bad))
        worst = values[bad].flat[0]
        left = "[" if closed_lo else "("
        raise InvalidInputError(
            f"{n_bad} {name} value(s) outside the valid range {left}{lo:.6g}, {hi:.6g}) of {what} "
            f"(e.g. {worst:.6g}): check the camera's calibration constants or mask these pixels"
        )


def _finite_param(value: float, name: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise InvalidInputError(f"{name} must be a finite number, got {value!r}")
    return v


def _positive_param(value: float, name: str) -> float:
    v = _finite_param(value, name)
    if v <= 0:
        raise InvalidInputError(f"{name} must be > 0, got {value!r}")
    return v


@dataclass(frozen=True)
class LinearRadiometry:
    """°C = ``gain_c_per_count`` · counts + ``offset_c``.

    Parameters
    ----------
    gain_c_per_count : float
        °C per count, > 0.
    offset_c : float
        °C at zero counts.
    """

    gain_c_per_count: float
    offset_c: float

    kind: ClassVar[str] = "linear"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "gain_c_per_count", _positive_param(self.gain_c_per_count, "gain_c_per_count")
        )
        object.__setattr__(self, "offset_c", _finite_param(self.offset_c, "offset_c"))

    def celsius_from_counts(self, counts: object) -> np.ndarray:
        """Convert ``counts`` : (...) raw counts, any real dtype -> (...) float32 °C."""
        c = _as_values(counts, "counts")
        return (self.gain_c_per_count * c + self.offset_c).astype(np.float32)

    def counts_from_celsius(self, temperature_c: object) -> np.ndarray:
        """Convert ``temperature_c`` : (...) °C -> (...) float64 counts (not rounded)."""
        t_c = _as_values(temperature_c, "temperature_c")
        return (t_c - self.offset_c) / self.gain_c_per_count

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **asdict(self)}


@dataclass(frozen=True)
class LeptonRadiometry:
    """FLIR Lepton radiometric TLinear output: counts are Kelvin / ``resolution_k``.

    T_c = counts · resolution_k − 273.15, i.e. counts / 100 − 273.15 at the default
    high-gain resolution of 0.01 K (centi-Kelvin); 0.1 K for low gain.

    Parameters
    ----------
    resolution_k : float
        Kelvin per count, 0.01 or 0.1.

    Counts must be ≥ 0 (0 K); temperatures ≥ −273.15 °C.
    """

    resolution_k: float = 0.01

    kind: ClassVar[str] = "lepton"
    RESOLUTIONS_K: ClassVar[tuple[float, ...]] = (0.01, 0.1)

    def __post_init__(self) -> None:
        r = _finite_param(self.resolution_k, "resolution_k")
        if not any(math.isclose(r, ok) for ok in self.RESOLUTIONS_K):
            raise InvalidInputError(
                f"resolution_k must be one of {self.RESOLUTIONS_K} (TLinear high / low gain), "
                f"got {self.resolution_k!r}"
            )
        object.__setattr__(self, "resolution_k", r)

    def celsius_from_counts(self, counts: object) -> np.ndarray:
        """Convert ``counts`` : (...) TLinear counts, ≥ 0 -> (...) float32 °C."""
        c = _as_values(counts, "counts")
        _check_range(c, "counts", 0.0, math.inf, "Lepton TLinear counts", closed_lo=True)
        return (c * self.resolution_k - ZERO_C_IN_K).astype(np.float32)

    def counts_from_celsius(self, temperature_c: object) -> np.ndarray:
        """Convert ``temperature_c`` : (...) °C, ≥ −273.15 -> (...) float64 counts (not rounded)."""
        t_c = _as_values(temperature_c, "temperature_c")
        _check_range(t_c, "temperature_c", -ZERO_C_IN_K, math.inf, "°C", closed_lo=True)
        return (t_c + ZERO_C_IN_K) / self.resolution_k

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **asdict(self)}


@dataclass(frozen=True)
class PlanckRadiometry:
    """FLIR's Planck model with the constants stored in FLIR files (ExifTool ``Planck*``).

    With the sensor signal S = counts + O (proportional to radiance) and T in Kelvin::

        counts = R1 / (R2 · (exp(B / T) − F)) − O
        T      = B / ln(R1 / (R2 · (counts + O)) + F)

    This is the sign convention of ExifTool / Thermimage ``raw2temp``, so ``PlanckO`` from
    a file's metadata is passed as ``o`` unchanged (it is negative, e.g. −7340).

    Emissivity ε and the reflected apparent temperature T_refl correct the signal:
    S_object = (S − (1 − ε) · S_refl) / ε, S_refl = R1 / (R2 · (exp(B / T_refl) − F)).
    The atmosphere and windows are not modelled (transmission 1).

    Parameters
    ----------
    r1, r2, b : float
        ``PlanckR1``, ``PlanckR2``, ``PlanckB``; all > 0.
    f : float
        ``PlanckF``, ≥ 0 (usually 1).
    o : float
        ``PlanckO``, counts (usually negative).
    emissivity : float
        ε in (0, 1]; 1 = black body (no reflection correction).
    reflected_temperature_c : float
        Apparent reflected temperature, °C (only used when ε < 1).

    Domain: counts in :attr:`valid_counts` (the object signal must be > 0, and the log
    argument > 1 when F < 1); temperatures > −273.15 °C.
    """

    r1: float
    r2: float
    b: float
    f: float
    o: float
    emissivity: float = 1.0
    reflected_temperature_c: float = 20.0

    kind: ClassVar[str] = "planck"

    def __post_init__(self) -> None:
        for name in ("r1", "r2", "b"):
            object.__setattr__(self, name, _positive_param(getattr(self, name), name))
        f = _finite_param(self.f, "f")
        if f < 0:
            raise InvalidInputError(f"f (PlanckF) must be >= 0, got {self.f!r}")
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "o", _finite_param(self.o, "o"))
        e = _finite_param(self.emissivity, "emissivity")
        if not 0.0 < e <= 1.0:
            raise InvalidInputError(f"emissivity must be in (0, 1], got {self.emissivity!r}")
        object.__setattr__(self, "emissivity", e)
        t_refl_c = _finite_param(self.reflected_temperature_c, "reflected_temperature_c")
        if t_refl_c <= -ZERO_C_IN_K:
            raise InvalidInputError(
                "reflected_temperature_c must be > -273.15 °C, "
                f"got {self.reflected_temperature_c!r}"
            )
        object.__setattr__(self, "reflected_temperature_c", t_refl_c)
        if e < 1.0 and not self._signal_from_k(t_refl_c + ZERO_C_IN_K) > 0:
            raise InvalidInputError(
                f"reflected_temperature_c {t_refl_c} °C gives no positive signal with these "
                "constants: check f (PlanckF) and b (PlanckB)"
            )

    def _signal_from_k(self, temperature_k: float | np.ndarray) -> float | np.ndarray:
        # exp overflows to inf for T << B / 709 K: the signal is then 0, which is correct.
        with np.errstate(over="ignore"):
            return self.r1 / (self.r2 * (np.exp(self.b / temperature_k) - self.f))

    @property
    def _reflected_signal(self) -> float:
        if self.emissivity == 1.0:
            return 0.0
        return float(self._signal_from_k(self.reflected_temperature_c + ZERO_C_IN_K))

    @property
    def valid_counts(self) -> tuple[float, float]:
        """Open interval (lo, hi) of counts this model converts; hi = inf when F ≥ 1."""
        e = self.emissivity
        background = (1.0 - e) * self._reflected_signal
        lo = background - self.o
        hi = math.inf if self.f >= 1.0 else e * self.r1 / (self.r2 * (1.0 - self.f)) + lo
        return lo, hi

    @property
    def valid_temperature_c(self) -> tuple[float, float]:
        """Open interval of °C this model converts (exp(B/T) must exceed F)."""
        if self.f <= 1.0:
            return -ZERO_C_IN_K, math.inf
        return -ZERO_C_IN_K, self.b / math.log(self.f) - ZERO_C_IN_K

    def celsius_from_counts(self, counts: object) -> np.ndarray:
        """Convert ``counts`` : (...) raw counts in :attr:`valid_counts` -> (...) float32 °C."""
        c = _as_values(counts, "counts")
        lo, hi = self.valid_counts
        _check_range(c, "counts", lo, hi, "this Planck model's counts")
        e = self.emissivity
        signal_object = (c + self.o - (1.0 - e) * self._reflected_signal) / e
        temperature_k = self.b / np.log(self.r1 / (self.r2 * signal_object) + self.f)
        return (temperature_k - ZERO_C_IN_K).astype(np.float32)

    def counts_from_celsius(self, temperature_c: object) -> np.ndarray:
        """Convert ``temperature_c`` : (...) °C -> (...) float64 counts.

        ``temperature_c`` must lie in :attr:`valid_temperature_c`.
        """
        t_c = _as_values(temperature_c, "temperature_c")
        lo, hi = self.valid_temperature_c
        _check_range(t_c, "temperature_c", lo, hi, "°C for this Planck model")
        e = self.emissivity
        signal = e * self._signal_from_k(t_c + ZERO_C_IN_K) + (1.0 - e) * self._reflected_signal
        return np.asarray(signal - self.o, dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **asdict(self)}


_KINDS: dict[str, type[LinearRadiometry | LeptonRadiometry | PlanckRadiometry]] = {
    cls.kind: cls for cls in (LinearRadiometry, LeptonRadiometry, PlanckRadiometry)
}


def radiometry_from_dict(
    d: dict[str, Any],
) -> LinearRadiometry | LeptonRadiometry | PlanckRadiometry:
    """Build a radiometry from its ``to_dict()`` form (e.g. a YAML mapping with a ``kind``)."""
    if not isinstance(d, dict) or "kind" not in d:
        raise InvalidInputError(
            f"a radiometry mapping needs a 'kind' key (one of {sorted(_KINDS)}), got {d!r}"
        )
    params = dict(d)
    kind = params.pop("kind")
    if kind not in _KINDS:
        raise InvalidInputError(
            f"unknown radiometry kind {kind!r}: expected one of {sorted(_KINDS)}"
        )
    cls = _KINDS[kind]
    try:
        return cls(**params)
    except TypeError as exc:
        expected = [fld.name for fld in fields(cls)]
        raise InvalidInputError(
            f"bad parameters for {kind!r} radiometry {sorted(params)}: expected {expected} ({exc})"
        ) from exc
