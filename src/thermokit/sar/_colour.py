"""The colour scale of the projection: blue (cold) … cyan, green, yellow … red (warm)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thermokit._errors import InvalidInputError

#: The scale's stops from the low to the high limit (RGB).
STOPS_RGB = np.array(
    [[0, 0, 255], [0, 255, 255], [0, 255, 0], [255, 255, 0], [255, 0, 0]], dtype=np.float64
)
#: Entries of the look-up table (4 · 64 + 1: every stop is an entry).
LUT_SIZE = 257


def _lut() -> np.ndarray:
    pos = np.linspace(0.0, len(STOPS_RGB) - 1, LUT_SIZE)
    out = np.empty((LUT_SIZE, 3))
    for ch in range(3):
        out[:, ch] = np.interp(pos, np.arange(len(STOPS_RGB)), STOPS_RGB[:, ch])
    return np.rint(out).astype(np.uint8)


@dataclass(frozen=True)
class ColourScale:
    """Temperatures → RGB between user limits (clipped outside them).

    Parameters
    ----------
    low_c, high_c : °C mapped to pure blue and pure red (``low_c < high_c``), e.g. 10 and 40.

    Examples
    --------
    >>> import numpy as np
    >>> from thermokit.sar import ColourScale
    >>> scale = ColourScale(10.0, 40.0)
    >>> scale(np.array([5.0, 10.0, 25.0, 40.0, 90.0, np.nan])).tolist()
    [[0, 0, 255], [0, 0, 255], [0, 255, 0], [255, 0, 0], [255, 0, 0], [0, 0, 0]]
    """

    low_c: float = 10.0
    high_c: float = 40.0
    lut: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lo, hi = float(self.low_c), float(self.high_c)
        if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < hi:
            raise InvalidInputError(
                f"the colour scale needs finite limits low_c < high_c (°C), got {self.low_c!r} "
                f"… {self.high_c!r}: e.g. colour: {{low_c: 10, high_c: 40}}"
            )
        object.__setattr__(self, "low_c", lo)
        object.__setattr__(self, "high_c", hi)
        lut = _lut()
        lut.flags.writeable = False
        object.__setattr__(self, "lut", lut)

    def index(self, temperature_c: np.ndarray) -> np.ndarray:
        """(…) int16 LUT index 0 … LUT_SIZE − 1 of each temperature, −1 for NaN."""
        t = np.asarray(temperature_c, dtype=np.float64)
        scaled = (t - self.low_c) * ((LUT_SIZE - 1) / (self.high_c - self.low_c))
        with np.errstate(invalid="ignore"):  # round half up, as the compiled kernel does
            idx = np.floor(np.clip(scaled, 0, LUT_SIZE - 1) + 0.5)
        return np.where(np.isnan(t), -1, idx).astype(np.int16)

    def __call__(self, temperature_c: np.ndarray) -> np.ndarray:
        """(…, 3) uint8 RGB of (…) °C; NaN (no temperature) is black."""
        idx = self.index(temperature_c)
        out = self.lut[np.maximum(idx, 0)]
        out[idx < 0] = 0
        return out

    def temperature_from_rgb(self, rgb: np.ndarray) -> np.ndarray:
        """(…) float32 °C of the nearest scale colour of (…, 3) uint8 RGB; NaN for black.

        Inside the limits this undoes :meth:`__call__` to within one LUT step
        (``(high_c − low_c) / (LUT_SIZE − 1)``); clipped temperatures read back as the limit.
        """
        rgb = np.asarray(rgb)
        if rgb.ndim < 1 or rgb.shape[-1] != 3:
            raise InvalidInputError(f"rgb must be (…, 3) RGB, got shape {rgb.shape}")
        flat = rgb.reshape(-1, 3).astype(np.int32)
        lut = self.lut.astype(np.int32)
        # the scale's colours are a 1-D curve: nearest entry by squared distance, in chunks
        best = np.empty(len(flat), np.int64)
        for s in range(0, len(flat), 65536):
            d = ((flat[s : s + 65536, None, :] - lut[None, :, :]) ** 2).sum(-1)
            best[s : s + 65536] = d.argmin(1)
        step = (self.high_c - self.low_c) / (LUT_SIZE - 1)
        temp = (self.low_c + best * step).astype(np.float32)
        temp[~flat.any(1)] = np.nan
        return temp.reshape(rgb.shape[:-1])
