"""Thermal preprocessing for board detection: 16-bit (or float °C) → a chain of 8-bit images.

Thermal boards are low-contrast, the polarity depends on how the board is heated (warm holes
on a cool board, or a cool board in front of a warm wall) and raw counts span 16 bits. Each
detector therefore tries a short chain of 8-bit versions, in this order:

``stretch``
    Percentile stretch (0.1 … 99.9 %) of the raw values to 0 … 255
    (:func:`thermokit.thermal.agc`). The range is deliberately wide: a board's features are
    usually the hottest or coldest things in view but cover well under 1 % of the frame, so
    a display stretch (1 … 99 %) would spend the 8 bits on the room and squeeze the board's
    contrast into a few grey levels.
``stretch-inverted``
    The same, inverted (cold features become bright and vice versa).
``clahe`` / ``clahe-inverted``
    A light Gaussian denoise, the percentile stretch and CLAHE (contrast-limited adaptive
    histogram equalisation), which rescues boards that occupy a small, low-contrast part of
    the frame.

The first version on which a detection passes geometric validation wins; its name is kept
in :attr:`BoardDetection.preprocessing`. CLAHE is left out of the chain when the stretch
already resolves the sensor noise (:func:`stretch_step_noise` ≤ :data:`CLAHE_MIN_STEP_NOISE`):
every feature a few σ out of the noise then spans many grey levels of the plain stretch, and
CLAHE would amplify the noise and the scene's texture by as much as the board.
"""

from __future__ import annotations

from collections.abc import Iterator

import cv2
import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.thermal import agc

PREPROCESSING = ("stretch", "stretch-inverted", "clahe", "clahe-inverted")
POLARITIES = ("auto", "normal", "inverted")
_LOW_PCT, _HIGH_PCT = 0.1, 99.9
_CLAHE_CLIP = 2.0
_CLAHE_TILES = 4
_CLAHE_DENOISE_PX = 0.7
#: A frame whose 0.1–99.9 % range is below this many noise σ shows no board.
_MIN_CONTRAST_NOISE = 8.0
#: CLAHE is tried only when one grey level of the stretch spans more than this many noise σ
#: (a 0.1–99.9 % range of more than 255 × 0.15 ≈ 38 σ). On the simulated recordings, frames
#: with a board in view have ≥ 0.31 σ per grey level, frames of the bare room ≈ 0.11 σ.
CLAHE_MIN_STEP_NOISE = 0.15


def _noise_sigma(image: np.ndarray) -> float:
    """Pixel noise σ from the median absolute difference of horizontal neighbours.

    Integer frames: the median is read from the differences' histogram (the same value as
    ``np.median``, without sorting a frame's worth of floats).
    """
    if image.dtype.kind in "ui":
        diff = np.abs(np.diff(image.astype(np.int64), axis=1)).ravel()
        n = len(diff)
        if n == 0:
            return float("nan")
        cum = np.cumsum(np.bincount(diff))
        lo, hi = np.searchsorted(cum, [(n - 1) // 2, n // 2], side="right")
        return 1.4826 * ((float(lo) + float(hi)) / 2) / np.sqrt(2.0)
    return 1.4826 * float(np.median(np.abs(np.diff(image, axis=1)))) / np.sqrt(2.0)


def frame_problem(image: np.ndarray) -> str | None:
    """Why a frame cannot show a board (``None`` when it might).

    Parameters
    ----------
    image : (H, W) uint8, uint16 or float32/64 (raw counts, grey levels or °C)

    Returns
    -------
    str or None
        A sentence for the user: a constant frame (lens cap, frozen sensor, NUC shutter), a
        frame whose range is within :data:`_MIN_CONTRAST_NOISE` × its pixel noise (σ from the
        median absolute difference of neighbouring pixels), a frame too small to hold a
        board, or non-finite values everywhere.
    """
    return check_frame(image)[0]


def stretch_step_noise(image: np.ndarray) -> float:
    """How many noise σ one grey level of the ``stretch`` preprocessing spans.

    Parameters
    ----------
    image : (H, W) uint8, uint16 or float32/64 (a frame :func:`frame_problem` accepts)

    Returns
    -------
    float
        ``(p99.9 − p0.1) / 255 / σ_noise`` (σ as in :func:`frame_problem`); ``inf`` for a
        noiseless frame, ``nan`` for a frame :func:`frame_problem` rejects before measuring.
    """
    return check_frame(image)[1]


def check_frame(image: np.ndarray) -> tuple[str | None, float]:
    """:func:`frame_problem` and :func:`stretch_step_noise` in one pass over the frame."""
    h, w = image.shape[:2]
    if h < 16 or w < 16:
        return f"frame is only {w}×{h} px: too small to hold a calibration board", float("nan")
    if image.dtype.kind == "f":
        finite = np.isfinite(image)
        if not finite.any():
            return "frame holds no finite value (all NaN / inf)", float("nan")
        values = image[finite]
    else:
        values = image
    lo, hi = float(values.min()), float(values.max())
    if lo == hi:
        return (
            f"constant frame (every pixel = {lo:g}): lens cap, frozen sensor or shutter (NUC) frame"
        ), float("nan")
    img = image if image.dtype.kind in "ui" else np.where(np.isfinite(image), image, lo)
    noise = _noise_sigma(img)
    p_lo, p_hi = np.percentile(values, [_LOW_PCT, _HIGH_PCT])
    if noise > 0 and (p_hi - p_lo) < _MIN_CONTRAST_NOISE * noise:
        return (
            f"no contrast above the sensor noise (range {(p_hi - p_lo) / noise:.1f}× the "
            "noise): lens cap, shutter, or no heated / backlit board in view"
        ), float((p_hi - p_lo) / 255.0 / noise)
    return None, float((p_hi - p_lo) / 255.0 / noise) if noise > 0 else float("inf")


def preprocess(image: np.ndarray, method: str) -> np.ndarray:
    """One 8-bit version of a thermal frame.

    Parameters
    ----------
    image : (H, W) uint8, uint16 or float32/64
    method : one of :data:`PREPROCESSING`

    Returns
    -------
    (H, W) uint8
    """
    if method not in PREPROCESSING:
        raise InvalidInputError(
            f"unknown preprocessing {method!r}: expected one of {', '.join(PREPROCESSING)}"
        )
    base = method.removesuffix("-inverted")
    if base == "stretch":
        out = agc(image, "percentile", low_pct=_LOW_PCT, high_pct=_HIGH_PCT)
    else:  # denoise first: CLAHE would amplify the sensor noise of flat regions into blobs
        smooth = cv2.GaussianBlur(np.asarray(image, dtype=np.float32), (0, 0), _CLAHE_DENOISE_PX)
        out = agc(
            smooth,
            "clahe",
            low_pct=_LOW_PCT,
            high_pct=_HIGH_PCT,
            clip_limit=_CLAHE_CLIP,
            tile_grid=_CLAHE_TILES,
        )
    return 255 - out if method.endswith("-inverted") else out


def preprocessing_chain(
    image: np.ndarray, polarity: str = "auto", *, clahe: bool = True
) -> Iterator[tuple[str, np.ndarray]]:
    """The 8-bit versions of ``image`` to try, in order (computed lazily).

    Parameters
    ----------
    image : (H, W) uint8, uint16 or float32/64
    polarity : ``"auto"`` (both), ``"normal"`` (features as they are) or ``"inverted"``
    clahe : include the ``clahe`` versions (see :data:`CLAHE_MIN_STEP_NOISE`).

    Yields
    ------
    (name, (H, W) uint8)
    """
    if polarity not in POLARITIES:
        raise InvalidInputError(
            f"polarity must be one of {', '.join(POLARITIES)}, got {polarity!r}"
        )
    cache: dict[str, np.ndarray] = {}
    for name in PREPROCESSING:
        inverted = name.endswith("-inverted")
        if (polarity == "normal" and inverted) or (polarity == "inverted" and not inverted):
            continue
        base = name.removesuffix("-inverted")
        if base == "clahe" and not clahe:
            continue
        if base not in cache:
            cache[base] = preprocess(image, base)
        yield name, (255 - cache[base]) if inverted else cache[base]
