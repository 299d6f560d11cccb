"""Thermal images as users have them: grey, grey stored as RGB, or false-colour exports.

Many thermal cameras and apps save palette-coloured PNG / JPEG. Averaging the channels of
such an image scrambles the temperature order (an ironbow's purple and orange have nearly the
same channel mean), so :func:`read_thermal_image` works out what the file holds:

``grey8`` / ``grey16``
    A single-channel 8- / 16-bit image, returned as stored.
``grey-as-rgb``
    Three (nearly) equal channels — grey saved as colour: the mean of the channels.
``palette:<name>``
    The colours lie on one of the palettes in :data:`KNOWN_PALETTES`: each pixel becomes the
    index of its nearest palette entry (0 = the palette's cold end, uint8). The median and
    90th percentile colour distance of the pixels (edges left out) to the palette's curve
    must be at most :data:`PALETTE_MAX_MEDIAN_ERROR` and :data:`PALETTE_MAX_P90_ERROR`.
``false-colour:luma``
    Any other colour image: ITU-R BT.601 luma ``0.299 R + 0.587 G + 0.114 B`` (uint8).
``flir-rjpeg``
    A FLIR radiometric JPEG: the raw thermal data converted to °C (float32) with the file's
    own Planck constants and measurement parameters (:func:`read_flir_rjpeg`, needs the
    ``flir`` extra); the palette picture is not used. ``ImageInfo.flir`` holds the metadata.

A palette's colours do not say which end is hot: a reversed palette (``ironbow`` with white
as cold) is the same set of colours, and is read in the palette's own direction (index 0 =
its first colour). Detectors that try both polarities (board detection does) do not mind;
``white-hot`` is preferred to ``black-hot`` when both fit.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import cKDTree

from thermokit._errors import ThermokitIOError
from thermokit.io._flir import FlirMetadata, has_flir_segment, read_flir_rjpeg
from thermokit.io._image import _decode
from thermokit.thermal import PALETTES, palette_lut

#: Palettes recognised in colour images, tried in this order (the first wins a tie): the
#: built-in ones of :mod:`thermokit.thermal` and matplotlib maps common in thermal apps.
KNOWN_PALETTES: tuple[str, ...] = (*PALETTES, "inferno", "magma", "plasma", "hot", "jet", "turbo")
#: Largest median RGB distance (0–255 units) of the pixels (away from edges) to a palette's
#: curve for the image to count as that palette. Chosen on generated images (measured by
#: benchmarks/bench_palette_detection.py): the 10 known palettes on a ramp, a smooth
#: random scene and a blurred chessboard, PNG and JPEG quality 95 / 90 / 75, have medians
#: ≤ 6.5 (chessboards at quality 75); a colour photo (matplotlib's grace_hopper.jpg),
#: smooth random colour fields, drawn colour shapes and uniform noise have ≥ 39, except
#: pictures on a flat white / black background (median 0), which the 90th percentile catches.
PALETTE_MAX_MEDIAN_ERROR = 8.0
#: Largest 90th percentile of those distances: palette images above have ≤ 27.7 (jet on a
#: two-level chessboard, JPEG: saturated colours lose most to chroma subsampling), the
#: non-palette images ≥ 72 (the photo; logos on white 77–182).
PALETTE_MAX_P90_ERROR = 32.0
#: Largest per-pixel channel spread (max − min, 99th percentile) of a grey image saved as
#: colour (JPEG chroma noise stays within a few levels).
GREY_MAX_CHANNEL_SPREAD = 6
_SAMPLE = 8_000
_LUMA = np.array([0.299, 0.587, 0.114])


@dataclass(frozen=True)
class ImageInfo:
    """How :func:`read_thermal_image` turned a file into grey.

    Attributes
    ----------
    kind : str
        ``grey8``, ``grey16``, ``grey-as-rgb``, ``palette:<name>``, ``false-colour:luma`` or
        ``flir-rjpeg``.
    palette_error : float or None
        Median RGB distance (0–255 units) of the pixels to the best palette's curve; None
        for grey images (single-channel or grey-as-rgb).
    palette_candidate : str or None
        The best-fitting known palette, also when it fitted too poorly to be used.
    dropped_alpha : bool
        The file had an (opaque) alpha channel that was dropped.
    flir : FlirMetadata or None
        Camera and measurement parameters of a FLIR R-JPEG (kind ``flir-rjpeg``).
    """

    kind: str
    palette_error: float | None = None
    palette_candidate: str | None = None
    dropped_alpha: bool = False
    flir: FlirMetadata | None = None

    @property
    def palette(self) -> str | None:
        """The palette inverted, or None."""
        return self.kind.removeprefix("palette:") if self.kind.startswith("palette:") else None


def _tree(name: str) -> cKDTree:
    return _TREES.setdefault(name, cKDTree(palette_lut(name).astype(np.float64)))


_TREES: dict[str, cKDTree] = {}


def _flat_sample(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) float pixels of a subsample, away from edges.

    JPEG stores colour at half resolution, so colours bleed across every sharp edge (a
    chessboard's squares) into mixtures that lie on no palette; pixels whose luma gradient is
    above the sample's median are left out of the fit.
    """
    luma = (rgb.astype(np.float32) @ _LUMA.astype(np.float32)).astype(np.float32)
    grad = np.abs(cv2.Sobel(luma, cv2.CV_32F, 1, 0)) + np.abs(cv2.Sobel(luma, cv2.CV_32F, 0, 1))
    pixels = rgb.reshape(-1, 3)
    step = max(1, pixels.shape[0] // _SAMPLE)
    g = grad.reshape(-1)[::step]
    sample = pixels[::step][g <= np.median(g)]
    return sample.astype(np.float64)


def _best_palette(rgb: np.ndarray) -> tuple[str, float, float]:
    """The known palette nearest the pixels, with the median and 90th percentile distance."""
    sample = _flat_sample(rgb)
    best, best_med, best_p90 = KNOWN_PALETTES[0], np.inf, np.inf
    for name in KNOWN_PALETTES:
        dist, _ = _tree(name).query(sample)
        med, p90 = (float(v) for v in np.percentile(dist, [50, 90]))
        if (p90, med) < (best_p90 - 1e-9, np.inf):
            best, best_med, best_p90 = name, med, p90
    return best, best_med, best_p90


def _palette_fit(rgb: np.ndarray, name: str) -> tuple[float, float]:
    """Median and 90th percentile distance of the (flat) pixels to one palette's curve."""
    dist, _ = _tree(name).query(_flat_sample(rgb))
    med, p90 = (float(v) for v in np.percentile(dist, [50, 90]))
    return med, p90


def _palette_index(pixels: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    """(H, W) uint8 index of each pixel's nearest entry of palette ``name``."""
    packed = (pixels[:, 0].astype(np.int32) << 16) | (pixels[:, 1].astype(np.int32) << 8)
    colours, inverse = np.unique(packed | pixels[:, 2], return_inverse=True)
    unique_rgb = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], axis=1)
    _, index = _tree(name).query(unique_rgb.astype(np.float64))
    return np.asarray(index, np.uint8)[inverse.reshape(-1)].reshape(shape[:2])


def grey_from_rgb(rgb: np.ndarray, palette_hint: str | None = None) -> tuple[np.ndarray, ImageInfo]:
    """Grey levels of an (H, W, 3) uint8 RGB image, and how they were obtained.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 RGB
    palette_hint : str, optional
        A palette of :data:`KNOWN_PALETTES` found in earlier frames of the same sequence
        (a video): when the image fits it within the thresholds, it is inverted with it
        without trying the other palettes or the grey test (about 3x faster); otherwise the
        full analysis runs.

    Returns
    -------
    grey : (H, W) uint8
        Channel mean (grey-as-rgb), palette index (0 = cold end) or BT.601 luma.
    info : ImageInfo
    """
    pixels = rgb.reshape(-1, 3)
    if palette_hint is not None:
        err, p90 = _palette_fit(rgb, palette_hint)
        if err <= PALETTE_MAX_MEDIAN_ERROR and p90 <= PALETTE_MAX_P90_ERROR:
            grey = _palette_index(pixels, rgb.shape, palette_hint)
            info = ImageInfo(f"palette:{palette_hint}", err, palette_candidate=palette_hint)
            return grey, info
    spread = pixels.max(axis=1).astype(np.int16) - pixels.min(axis=1)
    if np.percentile(spread, 99) <= GREY_MAX_CHANNEL_SPREAD:
        grey = np.rint(rgb.mean(axis=2)).astype(np.uint8)
        return grey, ImageInfo("grey-as-rgb")
    name, err, p90 = _best_palette(rgb)
    if err <= PALETTE_MAX_MEDIAN_ERROR and p90 <= PALETTE_MAX_P90_ERROR:
        grey = _palette_index(pixels, rgb.shape, name)
        return grey, ImageInfo(f"palette:{name}", palette_error=err, palette_candidate=name)
    luma = np.clip(np.rint(rgb.astype(np.float64) @ _LUMA), 0, 255).astype(np.uint8)
    return luma, ImageInfo("false-colour:luma", palette_error=err, palette_candidate=name)


def read_thermal_image(
    path: str | Path, palette_hint: str | None = None
) -> tuple[np.ndarray, ImageInfo]:
    """Read a thermal image file as single-channel grey, saying how it was converted.

    Parameters
    ----------
    path : str or Path
        An 8- or 16-bit grey image, grey saved as RGB, a false-colour PNG / JPEG / TIFF
        (an opaque alpha channel is dropped), or a FLIR radiometric JPEG.
    palette_hint : str, optional
        The palette of the previous images of a sequence (see :func:`grey_from_rgb`).

    Returns
    -------
    image : (H, W) uint8, uint16 or float32
        Grey images as stored (16-bit raw counts stay uint16); colour images as uint8: the
        palette index (0–255, 0 = the palette's cold end) for a known palette, BT.601 luma
        otherwise (see the module docstring); FLIR R-JPEGs as float32 °C.
    info : ImageInfo
        What was done (``info.kind``) and the palette fit.

    Raises
    ------
    ThermokitIOError
        Missing, corrupt or truncated file; float, 16-bit colour or translucent images; a
        FLIR JPEG whose FLIR segments hold no readable thermal data.
    ThermokitError
        A FLIR R-JPEG while ``flyr`` is not installed (``pip install 'thermokit[flir]'``).
    """
    path = Path(path)
    if has_flir_segment(path):
        celsius, meta = read_flir_rjpeg(path)
        return celsius, ImageInfo("flir-rjpeg", flir=meta)
    image = _decode(path)
    if image.ndim == 2:
        return image, ImageInfo("grey8" if image.dtype == np.uint8 else "grey16")
    channels = image.shape[2] if image.ndim == 3 else 0
    if image.dtype != np.uint8 or channels not in (3, 4):
        layout = f"{channels} channels" if channels else f"shape {image.shape}"
        raise ThermokitIOError(
            f"{path} has {layout} of {image.dtype}, not supported: expected single-channel "
            "8/16-bit grey or 8-bit RGB; convert it to grey first"
        )
    dropped = False
    if channels == 4:
        if np.any(image[:, :, 3] != 255):
            raise ThermokitIOError(
                f"{path} has a translucent alpha channel: the colours do not stand for "
                "temperatures alone; export it without transparency (or flatten it) first"
            )
        image, dropped = image[:, :, :3], True
    grey, info = grey_from_rgb(np.ascontiguousarray(image[:, :, ::-1]), palette_hint)
    if dropped:
        info = ImageInfo(info.kind, info.palette_error, info.palette_candidate, dropped_alpha=True)
    return grey, info


def describe_conversions(infos: Iterable[ImageInfo]) -> str | None:
    """One line saying which conversions were done, or None when every image was grey.

    Parameters
    ----------
    infos : iterable of ImageInfo

    Returns
    -------
    str or None
        E.g. ``"false-colour input: inverted the ironbow palette (median error 2.1/255) on
        69 images"``; kinds are joined with ``"; "``.
    """
    groups: dict[str, list[ImageInfo]] = {}
    for info in infos:
        groups.setdefault(info.kind, []).append(info)
    parts = []
    for kind, group in groups.items():
        n = f"{len(group)} image{'s' if len(group) != 1 else ''}"
        errors = [i.palette_error for i in group if i.palette_error is not None]
        err = float(np.median(errors)) if errors else float("nan")
        if kind.startswith("palette:"):
            parts.append(
                f"false-colour input: inverted the {kind[8:]} palette "
                f"(median error {err:.1f}/255) on {n}"
            )
        elif kind == "false-colour:luma":
            nearest = Counter(i.palette_candidate for i in group).most_common(1)[0][0]
            parts.append(
                f"false-colour input in no known palette (nearest {nearest}, median error "
                f"{err:.1f}/255): converted to grey by luma on {n}; board contrast may suffer"
            )
        elif kind == "grey-as-rgb":
            parts.append(f"grey saved as colour: channel mean on {n}")
        elif kind == "flir-rjpeg":
            first = group[0].flir
            about = f" ({first.summary()})" if first is not None else ""
            parts.append(
                f"FLIR radiometric JPEG: °C from the raw data and the file's Planck constants "
                f"and measurement parameters{about} on {n}"
            )
    alpha = sum(len([i for i in g if i.dropped_alpha]) for g in groups.values())
    if alpha:
        parts.append(f"dropped an opaque alpha channel on {alpha} image{'s' if alpha != 1 else ''}")
    return "; ".join(parts) or None
